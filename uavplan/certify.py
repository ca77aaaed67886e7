"""Dense check of one trajectory against the mission's hard constraints (the exported figures).

The certificate samples the trajectory at one :class:`uavplan.resolution.Resolution` and judges speed, rotor
torques, flight volume, boundary states, separation from moving obstacles and the energy budget itself. Checks of
position against the world are pluggable (OMPL's state-validity-checker idea): a :class:`StateCheck` sees the
sampled positions and returns a :class:`CheckResult`, and the certificate holds only when every check does. The
default clearance check is the world's own signed distance (:class:`WorldClearance`); the fleet plugs in exact
clearance on the original triangles (FCL) and its geofence, and the planner never knows which backend it uses.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .aging import AgingAssessment
from .angles import wrap_angle
from .flatness import vehicle_state
from .resolution import Resolution
from .trajectory import Trajectory

if TYPE_CHECKING:
    from .problem import MissionProblem

Array = NDArray[np.float64]
CLEARANCE = "clearance"
"""Name of the check that gives the certificate's ``min_clearance_m`` (exactly one per certificate)."""
GEOFENCE = "geofence"
"""Name of the check of the world's geofence (the safety sphere inside it)."""


@dataclass(frozen=True)
class CheckResult:
    """What one state check found over a trajectory's samples.

    margin_m: smallest margin over the samples, m (>= 0 passes; -inf for a sample inside a solid).
    binding: what the margin is measured to (an obstacle's name, the fence part), or None.
    reason: one line saying what failed, or None when the check holds.
    """

    name: str
    ok: bool
    margin_m: float
    binding: str | None = None
    reason: str | None = None
    n_samples: int = 0
    inside: str | None = None
    """For clearance: an obstacle a sample lies inside, if any."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class StateCheck(ABC):
    """A check of the positions a trajectory passes through, against the vehicle's safety radius."""

    name: str

    @abstractmethod
    def check(self, positions_m: Array, problem: MissionProblem, resolution: Resolution) -> CheckResult:
        """Judge positions (N, 3) m (ENU), consecutive samples no further apart than
        ``resolution.clearance_step_m(problem.safety_radius_m)``."""


class WorldClearance(StateCheck):
    """Clearance by the world's own signed distance (exact for primitives, conservative for mesh surrogates)."""

    name = CLEARANCE

    def check(self, positions_m: Array, problem: MissionProblem, resolution: Resolution) -> CheckResult:
        world, r = problem.world, problem.safety_radius_m
        if not world.obstacles:
            return CheckResult(self.name, True, np.inf, n_samples=positions_m.shape[0])
        best, name = np.inf, world.obstacles[0].name
        for i0 in range(0, positions_m.shape[0], 20000):  # (chunk, n_obstacles) at a time
            d = world.signed_distances(positions_m[i0:i0 + 20000])
            j = int(np.argmin(d.min(axis=0)))
            if float(d[:, j].min()) < best:
                best, name = float(d[:, j].min()), world.obstacles[j].name
        margin = best - r
        reason = None if margin >= 0 else f"clearance {margin:.4f} m below the safety radius {r} m"
        return CheckResult(self.name, margin >= 0, margin, name, reason, positions_m.shape[0])


class WorldGeofence(StateCheck):
    """The world's geofence (:class:`uavplan.geofence.Geofence`: polygon, floor, ceiling, exclusion zones) keeps
    the safety sphere in: margin = smallest distance of a sample to a fence boundary minus the safety radius, by
    the fence's exact distances (polygon edges and prism faces)."""

    name = GEOFENCE

    def check(self, positions_m: Array, problem: MissionProblem, resolution: Resolution) -> CheckResult:
        fence, r = problem.world.geofence, problem.safety_radius_m
        if fence is None:
            return CheckResult(self.name, True, np.inf, n_samples=positions_m.shape[0])
        part, d = fence.binding(positions_m)
        margin = d - r
        reason = None if margin >= 0 else (f"geofence clearance {margin:.4f} m below the safety radius {r} m "
                                           f"({fence.describe(part)})")
        return CheckResult(self.name, margin >= 0, margin, part, reason, positions_m.shape[0])


@dataclass(frozen=True)
class Certificate:
    """What a dense sampling of the trajectory shows. All limits inclusive; ``ok`` when every one holds.

    min_clearance_m: the clearance check's smallest obstacle distance minus the safety radius (>= 0 required).
    max_speed_mps: per-axis max |v|; rotor torques min/max in N m; boundary errors at t0 and tf.
    max_sample_spacing_m: largest distance between consecutive samples.
    checks: every state check's result (clearance first).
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

    def check(self, name: str) -> CheckResult | None:
        """The result of the state check called ``name``, if it ran."""
        return next((c for c in self.checks if c.name == name), None)

    @property
    def clearance(self) -> CheckResult | None:
        return self.check(CLEARANCE)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["aging"] = None if self.aging is None else self.aging.to_dict()
        return out


def state_checks(problem: MissionProblem) -> tuple[StateCheck, ...]:
    """The problem's injected checks, with the world's own clearance when none of them checks clearance, and the
    world's geofence when it has one and no injected check judges it."""
    checks = tuple(problem.checks)
    if not any(c.name == CLEARANCE for c in checks):
        checks = (WorldClearance(), *checks)
    if problem.world.geofence is not None and not any(c.name == GEOFENCE for c in checks):
        checks = (*checks, WorldGeofence())
    return checks


def certify(traj: Trajectory, problem: MissionProblem, *, resolution: Resolution | None = None,
            rest_to_rest: bool | None = None, position_tol_m: float = 1e-3, velocity_tol_mps: float = 1e-3,
            yaw_tol_rad: float = 1e-3, checks: Sequence[StateCheck] | None = None, chunk: int = 20000) -> Certificate:
    """Sample ``traj`` every ``resolution.dt_s`` (finer if needed for the clearance step) and check every limit.

    resolution: default ``Resolution()`` (1 ms, 5 cm, a quarter of the safety radius).
    rest_to_rest: require zero velocity and acceleration at both ends (default: the time law's own claim).
    checks: the state checks (default :func:`state_checks` of the problem).
    """
    res = Resolution() if resolution is None else resolution
    checks = state_checks(problem) if checks is None else tuple(checks)
    step = res.clearance_step_m(problem.safety_radius_m)
    af = problem.airframe
    rest = traj.time_law.rest_to_rest if rest_to_rest is None else rest_to_rest
    n = int(np.ceil(traj.t_f / res.dt_s)) + 1
    t = np.linspace(0.0, traj.t_f, n)
    vmax, tmin, tmax, bex, spacing, sep = np.zeros(3), np.inf, -np.inf, 0.0, 0.0, np.inf
    energy, p_last = 0.0, None
    thrusts: list[Array] = []
    positions: list[Array] = []
    for i0 in range(0, n, chunk):
        tt = t[i0:i0 + chunk]
        flat = traj.flat_outputs(tt)
        st = vehicle_state(flat, af)
        pos = flat.pos if not positions else np.vstack([positions[-1][-1:], flat.pos])
        spacing = max(spacing, float(np.max(np.linalg.norm(np.diff(pos, axis=0), axis=1), initial=0.0)))
        positions.append(flat.pos)
        vmax = np.maximum(vmax, np.abs(flat.vel).max(axis=0))
        power = st.rotor_power_w.sum(axis=-1)
        pw = power if p_last is None else np.concatenate([[p_last], power])
        energy += float(np.sum(0.5 * (pw[1:] + pw[:-1])) * (t[1] - t[0])) if pw.size > 1 else 0.0
        p_last = float(power[-1])
        thrusts.append(st.rotor_thrusts_n.T)
        tmin = min(tmin, float(st.rotor_torques_nm.min()))
        tmax = max(tmax, float(st.rotor_torques_nm.max()))
        bex = max(bex, float(problem.world.bounds_excess(flat.pos).max()))
        for mo in problem.moving_obstacles:
            d = np.linalg.norm(flat.pos - mo.positions(tt), axis=-1) - mo.separation_m
            sep = min(sep, float(d.min()))
    if spacing > step:  # too coarse for the speed flown: resample finer
        finer = Resolution(res.dt_s * step / spacing / 1.01, res.max_spacing_m, res.radius_fraction)
        return certify(traj, problem, resolution=finer, rest_to_rest=rest_to_rest, position_tol_m=position_tol_m,
                       velocity_tol_mps=velocity_tol_mps, yaw_tol_rad=yaw_tol_rad, checks=checks, chunk=chunk)
    all_pos = np.concatenate(positions)
    results = tuple(c.check(all_pos, problem, res) for c in checks)
    clear = next(r for r in results if r.name == CLEARANCE) if any(r.name == CLEARANCE for r in results) else None
    ends = traj.derivatives([0.0, traj.t_f])
    pos_err = max(float(np.linalg.norm(ends[0, 0, :3] - problem.start[:3])),
                  float(np.linalg.norm(ends[0, 1, :3] - problem.goal[:3])))
    vel_err = float(np.max(np.linalg.norm(ends[1, :, :3], axis=-1))) if rest else 0.0
    acc_err = float(np.max(np.linalg.norm(ends[2, :, :3], axis=-1))) if rest else 0.0
    target = problem.route_unwrapped
    yaw_err = max(abs(float(wrap_angle(ends[0, 0, 3] - target[0, 3]))), abs(float(ends[0, 1, 3] - target[-1, 3])))
    for mo in problem.moving_obstacles:  # the others' approach to this vehicle hovering at its goal
        after = float(mo.suffix_min_distance(problem.goal[:3], [traj.t_f])[0]) - mo.separation_m
        sep = min(sep, after)
    reasons = []
    if sep < 0:
        reasons.append(f"separation from another vehicle {sep:.4f} m short of the required distance")
    if problem.energy_budget_j is not None and energy > problem.energy_budget_j:
        reasons.append(f"shaft energy {energy:.1f} J above the budget {problem.energy_budget_j:g} J")
    reasons.extend(r.reason or f"{r.name} check failed" for r in results if not r.ok)
    for ax, v, lim in zip("xyz", vmax, problem.v_max_mps, strict=True):
        if v > lim:
            reasons.append(f"speed along {ax} {v:.4f} m/s above the limit {lim} m/s")
    if tmin < 0 or tmax > af.tau_max_nm:
        reasons.append(f"rotor torque range [{tmin:.5f}, {tmax:.5f}] N m outside [0, {af.tau_max_nm}] N m")
    if bex > 0:
        reasons.append(f"leaves the flight volume by {bex:.4f} m")
    if pos_err >= position_tol_m:
        reasons.append(f"boundary position error {pos_err:.2e} m (>= {position_tol_m} m)")
    if yaw_err >= yaw_tol_rad:
        reasons.append(f"boundary yaw error {yaw_err:.2e} rad (>= {yaw_tol_rad} rad)")
    if vel_err >= velocity_tol_mps:
        reasons.append(f"boundary velocity {vel_err:.2e} m/s (>= {velocity_tol_mps} m/s)")
    return Certificate(
        ok=not reasons, n_samples=n, dt_s=float(t[1] - t[0]), max_sample_spacing_m=spacing,
        min_clearance_m=np.inf if clear is None else clear.margin_m,
        max_speed_mps=tuple(float(v) for v in vmax),  # type: ignore[arg-type]
        min_rotor_torque_nm=tmin, max_rotor_torque_nm=tmax, max_bounds_excess_m=bex,
        boundary_position_error_m=pos_err, boundary_velocity_error_mps=vel_err,
        boundary_acceleration_error_mps2=acc_err, reasons=tuple(reasons), min_separation_margin_m=sep,
        shaft_energy_j=energy, aging=problem.aging.assess(np.concatenate(thrusts, axis=1), t, af), checks=results,
        boundary_yaw_error_rad=yaw_err,
    )
