"""uavplan: multi-objective mission planning for electric quadrotors (decomposition PSO + SVR trajectories).

Importing the package has no side effects and loads nothing heavy: each public name is imported from its module
on first use (PEP 562), so ``import uavplan.fleet.cli`` starts the command line at once.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_EXPORTS = {
    "airframe": ("TABLE1", "Airframe"),
    "certificate": ("Certificate", "certify"),
    "checks": ("CheckResult", "StateCheck"),
    "decomposition": ("WorstCaseDecomposition", "subproblem_weights"),
    "errors": ("InfeasibleError", "MissionError", "ParameterError", "PlanningError", "UavplanError"),
    "flatness": ("FlatOutputs", "VehicleState", "vehicle_state"),
    "obstacles": ("Box", "Obstacle", "Sphere", "VerticalCylinder", "World"),
    "planner": ("PlannerSettings", "PlanResult", "Solution", "Status", "minimize"),
    "problem": ("OBJECTIVES", "Constraint", "MissionProblem", "ViolationWeights", "Weighting"),
    "pso": ("DecompositionPSO", "MaxEvaluations", "MaxIterations"),
    "resolution": ("Resolution",),
    "svr": ("SVRTrajectory",),
    "trajectory": ("BSplinePath", "CruiseTimeLaw", "LinearTimeLaw", "SVRPath", "Trajectory"),
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = ["Airframe", "Box", "BSplinePath", "Certificate", "certify", "CheckResult", "Constraint", "CruiseTimeLaw",
    "DecompositionPSO", "FlatOutputs", "InfeasibleError", "LinearTimeLaw", "MaxEvaluations", "MaxIterations",
    "minimize", "MissionError", "MissionProblem", "OBJECTIVES", "Obstacle", "ParameterError", "PlannerSettings",
    "PlanningError", "PlanResult", "Resolution", "Solution", "Sphere", "StateCheck", "Status", "subproblem_weights",
    "SVRPath", "SVRTrajectory", "TABLE1", "Trajectory", "UavplanError", "vehicle_state", "VehicleState",
    "VerticalCylinder", "ViolationWeights", "Weighting", "World", "WorstCaseDecomposition"]

if TYPE_CHECKING:
    from .airframe import TABLE1, Airframe
    from .certificate import Certificate, certify
    from .checks import CheckResult, StateCheck
    from .decomposition import WorstCaseDecomposition, subproblem_weights
    from .errors import InfeasibleError, MissionError, ParameterError, PlanningError, UavplanError
    from .flatness import FlatOutputs, VehicleState, vehicle_state
    from .obstacles import Box, Obstacle, Sphere, VerticalCylinder, World
    from .planner import PlannerSettings, PlanResult, Solution, Status, minimize
    from .problem import OBJECTIVES, Constraint, MissionProblem, ViolationWeights, Weighting
    from .pso import DecompositionPSO, MaxEvaluations, MaxIterations
    from .resolution import Resolution
    from .svr import SVRTrajectory
    from .trajectory import BSplinePath, CruiseTimeLaw, LinearTimeLaw, SVRPath, Trajectory


def __getattr__(name: str) -> Any:
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'uavplan' has no attribute {name!r}")
    value = getattr(import_module(f".{module}", __name__), name)
    globals()[name] = value  # once imported, an ordinary attribute
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])
