"""Dense check of one trajectory against every constraint of its mission (the exported figures).

The certificate samples the trajectory at one :class:`uavplan.resolution.Resolution` into a
:class:`uavplan.problem.DenseTrace` and asks each constraint of the problem (:func:`uavplan.constraints.constraints_of`:
obstacles, speed, rotor torque, flight volume, the ends, separation, energy budget, geofence, and the problem's
own) for its verdict; it holds when every verdict does. Checks of position against the world go through the
problem's pluggable backends (:mod:`uavplan.checks`; OMPL's state-validity-checker idea): the fleet plugs in exact
clearance on the original triangles (FCL), and the planner never knows which backend it uses.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .aging import AgingAssessment
from .angles import wrap_angle
from .checks import CLEARANCE, GEOFENCE, CheckResult, StateCheck, WorldClearance, WorldGeofence
from .constraints import constraints_of
from .flatness import vehicle_state
from .problem import DenseTrace, MissionProblem
from .resolution import Resolution
from .trajectory import Trajectory

Array = NDArray[np.float64]
__all__ = ["CLEARANCE", "GEOFENCE", "Certificate", "CheckResult", "StateCheck", "WorldClearance", "WorldGeofence",
           "certify", "state_checks"]


@dataclass(frozen=True)
class Certificate:
    """What a dense sampling of the trajectory shows. All limits inclusive; ``ok`` when every one holds.

    min_clearance_m: the clearance check's smallest obstacle distance minus the safety radius (>= 0 required).
    max_speed_mps: per-axis max |v|; rotor torques min/max in N m; boundary errors at t0 and tf.
    max_sample_spacing_m: largest distance between consecutive samples.
    checks: every active constraint's verdict (clearance first), by the constraint's name.
    """

    ok: bool
    n_samples: int
    dt_s: float
    max_sample_spacing_m: float
    min_clearance_m: float
    max_speed_mps: tuple[float, float, float]
    min_rotor_torque_nm: float
    max_rotor_torque_nm: float
    max_bounds_excess_m: float
    boundary_position_error_m: float
    boundary_velocity_error_mps: float
    boundary_acceleration_error_mps2: float
    reasons: tuple[str, ...]
    min_separation_margin_m: float = float("inf")
    """Smallest centre distance to a moving obstacle minus the separation it requires (>= 0 required)."""
    shaft_energy_j: float = float("nan")
    """Rotor shaft energy of the whole trajectory (J), by the trapezoid rule on the dense grid."""
    aging: AgingAssessment | None = None
    """Exact aging figures (rainflow on the dense grid): the exported f5 and damage per component."""
    checks: tuple[CheckResult, ...] = field(default=())
    boundary_yaw_error_rad: float = 0.0
    """Heading error at t0 (on the circle) and the net turn's error at tf: the yaw must arrive at the goal's
    heading by the turn the mission asks for (``MissionProblem.yaw_turns``), not merely at the same angle."""

    def exact_objectives(self) -> dict[str, float]:
        """The objectives this certificate computes exactly where the swarm's figure is a surrogate, by name (f5:
        rainflow on the dense grid)."""
        return {} if self.aging is None else {"aging": self.aging.f5}

    def check(self, name: str) -> CheckResult | None:
        """The verdict of the constraint called ``name``, if it ran."""
        return next((c for c in self.checks if c.name == name), None)

    @property
    def clearance(self) -> CheckResult | None:
        return self.check(CLEARANCE)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["aging"] = None if self.aging is None else self.aging.to_dict()
        return out


def state_checks(problem: MissionProblem) -> tuple[StateCheck, ...]:
    """The position backends the problem's certificate uses: its injected checks, with the world's own clearance
    when none of them checks clearance, and the world's geofence when it has one and no injected check judges
    it."""
    checks = tuple(problem.checks)
    if not any(c.name == CLEARANCE for c in checks):
        checks = (WorldClearance(), *checks)
    if problem.world.geofence is not None and not any(c.name == GEOFENCE for c in checks):
        checks = (*checks, WorldGeofence())
    return checks


def certify(traj: Trajectory, problem: MissionProblem, *, resolution: Resolution | None = None,
            rest_to_rest: bool | None = None, position_tol_m: float = 1e-3, velocity_tol_mps: float = 1e-3,
            yaw_tol_rad: float = 1e-3, checks: Sequence[StateCheck] | None = None, chunk: int = 20000) -> Certificate:
    """Sample ``traj`` every ``resolution.dt_s`` (finer if needed for the clearance step) and ask every constraint
    of the problem for its verdict.

    resolution: default ``Resolution()`` (1 ms, 5 cm, a quarter of the safety radius).
    rest_to_rest: require zero velocity and acceleration at both ends (default: the time law's own claim).
    checks: the position backends (default :func:`state_checks` of the problem).
    """
    res = Resolution() if resolution is None else resolution
    checks = state_checks(problem) if checks is None else tuple(checks)
    step = res.clearance_step_m(problem.safety_radius_m)
    af = problem.airframe
    rest = traj.time_law.rest_to_rest if rest_to_rest is None else rest_to_rest
    n = int(np.ceil(traj.t_f / res.dt_s)) + 1
    t = np.linspace(0.0, traj.t_f, n)
    spacing, energy, p_last = 0.0, 0.0, None
    thrusts: list[Array] = []
    positions: list[Array] = []
    velocities: list[Array] = []
    for i0 in range(0, n, chunk):
        tt = t[i0:i0 + chunk]
        flat = traj.flat_outputs(tt)
        st = vehicle_state(flat, af)
        pos = flat.pos if not positions else np.vstack([positions[-1][-1:], flat.pos])
        spacing = max(spacing, float(np.max(np.linalg.norm(np.diff(pos, axis=0), axis=1), initial=0.0)))
        positions.append(flat.pos)
        velocities.append(flat.vel)
        power = st.rotor_power_w.sum(axis=-1)
        pw = power if p_last is None else np.concatenate([[p_last], power])
        energy += float(np.sum(0.5 * (pw[1:] + pw[:-1])) * (t[1] - t[0])) if pw.size > 1 else 0.0
        p_last = float(power[-1])
        thrusts.append(st.rotor_thrusts_n)
    if spacing > step:  # too coarse for the speed flown: resample finer
        finer = Resolution(res.dt_s * step / spacing / 1.01, res.max_spacing_m, res.radius_fraction)
        return certify(traj, problem, resolution=finer, rest_to_rest=rest_to_rest, position_tol_m=position_tol_m,
                       velocity_tol_mps=velocity_tol_mps, yaw_tol_rad=yaw_tol_rad, checks=checks, chunk=chunk)
    all_thrusts = np.concatenate(thrusts)
    trace = DenseTrace(problem, traj, res, t, np.concatenate(positions), np.concatenate(velocities),
                       all_thrusts * af.torque_ratio_m, energy, traj.derivatives([0.0, traj.t_f]), rest,
                       position_tol_m, velocity_tol_mps, yaw_tol_rad, checks, chunk)
    results = tuple(c.check(trace) for c in constraints_of(problem) if c.active(problem))
    by_name = {r.name: r for r in results}
    ends = trace.ends
    target = problem.route_unwrapped
    clear, sep = by_name.get(CLEARANCE), by_name.get("separation")
    return Certificate(
        ok=all(r.ok for r in results), n_samples=n, dt_s=float(t[1] - t[0]), max_sample_spacing_m=spacing,
        min_clearance_m=np.inf if clear is None else clear.margin_m,
        max_speed_mps=tuple(float(v) for v in np.abs(trace.velocities_mps).max(axis=0)),  # type: ignore[arg-type]
        min_rotor_torque_nm=float(trace.rotor_torques_nm.min()),
        max_rotor_torque_nm=float(trace.rotor_torques_nm.max()),
        max_bounds_excess_m=float(problem.world.bounds_excess(trace.positions_m).max()),
        boundary_position_error_m=max(float(np.linalg.norm(ends[0, 0, :3] - problem.start[:3])),
                                      float(np.linalg.norm(ends[0, 1, :3] - problem.goal[:3]))),
        boundary_velocity_error_mps=float(np.max(np.linalg.norm(ends[1, :, :3], axis=-1))) if rest else 0.0,
        boundary_acceleration_error_mps2=float(np.max(np.linalg.norm(ends[2, :, :3], axis=-1))) if rest else 0.0,
        reasons=tuple(r.reason or f"{r.name} check failed" for r in results if not r.ok),
        min_separation_margin_m=np.inf if sep is None else sep.margin_m, shaft_energy_j=energy,
        aging=problem.aging.assess(np.ascontiguousarray(all_thrusts.T), t, af), checks=results,
        boundary_yaw_error_rad=max(abs(float(wrap_angle(ends[0, 0, 3] - target[0, 3]))),
                                   abs(float(ends[0, 1, 3] - target[-1, 3]))),
    )
