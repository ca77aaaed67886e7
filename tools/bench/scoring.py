"""One certification and one scoring for every method's trajectories, and the hypervolume of certified sets.

Certification: :func:`uavplan.certificate.certify` for speed, rotor torques, flight volume and boundary states
(every 5 ms, finer if needed for the clearance step), with FCL (python-fcl) on the original geometry as its
clearance check, at the resolution's clearance step (a quarter of the safety radius, at most 5 cm): the
fleet's certificate.
Scoring: :class:`uavplan.scoring.TrajectoryScorer`, the five objectives of :class:`uavplan.objectives.Evaluator`
(so f5 is whatever aging model the problem carries) on a 1000-sample grid of the trajectory itself.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavplan.certificate import certify
from uavplan.fleet.collision import FCLClearance, FCLWorld
from uavplan.problem import MissionProblem
from uavplan.resolution import Resolution
from uavplan.scoring import TrajectoryScorer  # noqa: F401 - the bench's scorer is the core's

Array = NDArray[np.float64]
RESOLUTION = Resolution(dt_s=5e-3)


def shared_certificate(traj: Any, problem: MissionProblem, fcl_world: FCLWorld) -> dict[str, Any]:
    """Whether ``traj`` (anything with the Trajectory interface) is flyable: every limit on a dense grid, and
    clearance by FCL on the original geometry."""
    cert = certify(traj, replace(problem, checks=(FCLClearance(fcl_world),)), resolution=RESOLUTION)
    return {"ok": cert.ok, "reasons": list(cert.reasons), "min_clearance_m": cert.min_clearance_m,
            "max_speed_mps": list(cert.max_speed_mps), "rotor_torque_nm": [cert.min_rotor_torque_nm,
                                                                           cert.max_rotor_torque_nm],
            "boundary_position_error_m": cert.boundary_position_error_m,
            "boundary_velocity_error_mps": cert.boundary_velocity_error_mps, "shaft_energy_j": cert.shaft_energy_j}


def hypervolume(points: Array, ref: float = 1.1) -> float:
    """Hypervolume of normalised points (n, k) (minimisation, ideal 0, nadir 1) under the reference point
    ``ref`` in every coordinate, as a share of the box [0, ref]^k: in [0, 1]; 0 for no points."""
    from pymoo.indicators.hv import HV

    pts = np.asarray(points, float)
    if pts.size == 0:
        return 0.0
    k = pts.shape[1]
    return float(HV(ref_point=np.full(k, ref))(pts)) / ref**k


def greedy_subset_hypervolume(points: Array, size: int, ref: float = 1.1) -> float:
    """Hypervolume of ``size`` points picked greedily (largest gain first) from ``points``: what a set as
    small as uavplan's (one member per subproblem) could cover with the same members."""
    pts = np.asarray(points, float)
    if pts.shape[0] <= size:
        return hypervolume(pts, ref)
    chosen: list[int] = []
    for _ in range(size):
        rest = [i for i in range(pts.shape[0]) if i not in chosen]
        gains = [hypervolume(pts[chosen + [i]], ref) for i in rest]
        chosen.append(rest[int(np.argmax(gains))])
    return hypervolume(pts[chosen], ref)
