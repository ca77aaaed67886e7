"""uavplan: multi-objective mission planning for electric quadrotors (decomposition PSO + SVR trajectories)."""

from . import _startup  # noqa: F401 - first: Ctrl-C while the command starts is one line
from .airframe import TABLE1, Airframe
from .certify import Certificate, CheckResult, StateCheck, certify
from .decomposition import WorstCaseDecomposition, subproblem_weights
from .errors import InfeasibleError, MissionError, ParameterError, PlanningError, UavplanError
from .flatness import FlatOutputs, VehicleState, vehicle_state
from .obstacles import Box, Obstacle, Sphere, VerticalCylinder, World
from .planner import PlannerSettings, PlanResult, Solution, Status, minimize
from .problem import OBJECTIVES, MissionProblem, ViolationWeights, Weighting
from .pso import DecompositionPSO, MaxEvaluations, MaxIterations
from .resolution import Resolution
from .svr import SVRTrajectory
from .trajectory import BSplinePath, CruiseTimeLaw, LinearTimeLaw, SVRPath, Trajectory

__version__ = "0.1.0"
__all__ = [
    "TABLE1", "Airframe", "Box", "BSplinePath", "Certificate", "CheckResult", "CruiseTimeLaw", "DecompositionPSO",
    "FlatOutputs", "InfeasibleError", "LinearTimeLaw", "MaxEvaluations", "MaxIterations", "MissionError",
    "MissionProblem", "OBJECTIVES", "Obstacle", "ParameterError", "PlanResult", "PlannerSettings", "PlanningError",
    "Resolution", "SVRPath", "SVRTrajectory", "Solution", "Sphere", "StateCheck", "Status", "Trajectory",
    "UavplanError", "VehicleState", "VerticalCylinder", "ViolationWeights", "Weighting", "World",
    "WorstCaseDecomposition", "certify", "minimize", "subproblem_weights", "vehicle_state",
]
