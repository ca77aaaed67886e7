"""Dense check of one trajectory against the mission's hard constraints (the exported figures)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .aging import AgingAssessment
from .flatness import vehicle_state
from .problem import MissionProblem, wrap_angle
from .trajectory import Trajectory


@dataclass(frozen=True)
class Certificate:
    """What a dense sampling of the trajectory shows. All limits inclusive; ``ok`` when every one holds.

    min_clearance_m: smallest exact obstacle distance minus the safety radius (>= 0 required).
    max_speed_mps: per-axis max |v|; rotor torques min/max in N m; boundary errors at t0 and tf.
    max_sample_spacing_m: largest distance between consecutive samples.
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
    boundary_yaw_error_rad: float = 0.0
    """Heading error at t0 (on the circle) and the net turn's error at tf: the yaw must arrive at the goal's
    heading by the turn the mission asks for (``MissionProblem.yaw_turns``), not merely at the same angle."""
    min_geofence_clearance_m: float = float("inf")
    """Smallest distance of the vehicle's centre to the geofence's boundaries (polygon, floor, ceiling, exclusion
    zones) minus the safety radius (>= 0 required): the safety sphere stays inside the fence; inf without one."""

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["aging"] = None if self.aging is None else self.aging.to_dict()
        return out


def certify(traj: Trajectory, problem: MissionProblem, *, dt_s: float = 1e-3, max_spacing_m: float = 0.05,
            rest_to_rest: bool | None = None, position_tol_m: float = 1e-3, velocity_tol_mps: float = 1e-3,
            yaw_tol_rad: float = 1e-3, chunk: int = 20000) -> Certificate:
    """Sample ``traj`` every ``dt_s`` (finer if needed for ``max_spacing_m``) and check every hard limit.

    rest_to_rest: require zero velocity and acceleration at both ends (default: the time law's own claim).
    """
    af = problem.airframe
    rest = traj.time_law.rest_to_rest if rest_to_rest is None else rest_to_rest
    n = int(np.ceil(traj.t_f / dt_s)) + 1
    t = np.linspace(0.0, traj.t_f, n)
    min_clear, vmax, tmin, tmax, bex, spacing, sep = np.inf, np.zeros(3), np.inf, -np.inf, 0.0, 0.0, np.inf
    fence, fence_clear, fence_part = problem.world.geofence, np.inf, ""
    last = None
    energy, p_last = 0.0, None
    thrusts = []
    for i0 in range(0, n, chunk):
        tt = t[i0:i0 + chunk]
        flat = traj.flat_outputs(tt)
        st = vehicle_state(flat, af)
        pos = flat.pos if last is None else np.vstack([last, flat.pos])
        spacing = max(spacing, float(np.max(np.linalg.norm(np.diff(pos, axis=0), axis=1), initial=0.0)))
        last = flat.pos[-1:]
        if problem.world.obstacles:
            min_clear = min(min_clear, float(problem.world.clearance(flat.pos).min()) - problem.safety_radius_m)
        vmax = np.maximum(vmax, np.abs(flat.vel).max(axis=0))
        power = st.rotor_power_w.sum(axis=-1)
        pw = power if p_last is None else np.concatenate([[p_last], power])
        energy += float(np.sum(0.5 * (pw[1:] + pw[:-1])) * (t[1] - t[0])) if pw.size > 1 else 0.0
        p_last = float(power[-1])
        thrusts.append(st.rotor_thrusts_n.T)
        tmin = min(tmin, float(st.rotor_torques_nm.min()))
        tmax = max(tmax, float(st.rotor_torques_nm.max()))
        bex = max(bex, float(problem.world.bounds_excess(flat.pos).max()))
        if fence is not None:
            part, d = fence.binding(flat.pos)
            if d - problem.safety_radius_m < fence_clear:
                fence_clear, fence_part = d - problem.safety_radius_m, part
        for mo in problem.moving_obstacles:
            d = np.linalg.norm(flat.pos - mo.positions(tt), axis=-1) - mo.separation_m
            sep = min(sep, float(d.min()))
    if spacing > max_spacing_m:  # too coarse for the speed flown: resample finer
        return certify(traj, problem, dt_s=dt_s * max_spacing_m / spacing / 1.01, max_spacing_m=max_spacing_m,
                       rest_to_rest=rest_to_rest, position_tol_m=position_tol_m,
                       velocity_tol_mps=velocity_tol_mps, yaw_tol_rad=yaw_tol_rad, chunk=chunk)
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
    if min_clear < 0:
        reasons.append(f"clearance {min_clear:.4f} m below the safety radius {problem.safety_radius_m} m")
    for ax, v, lim in zip("xyz", vmax, problem.v_max_mps, strict=True):
        if v > lim:
            reasons.append(f"speed along {ax} {v:.4f} m/s above the limit {lim} m/s")
    if tmin < 0 or tmax > af.tau_max_nm:
        reasons.append(f"rotor torque range [{tmin:.5f}, {tmax:.5f}] N m outside [0, {af.tau_max_nm}] N m")
    if bex > 0:
        reasons.append(f"leaves the flight volume by {bex:.4f} m")
    if fence is not None and fence_clear < 0:
        reasons.append(f"geofence clearance {fence_clear:.4f} m below the safety radius {problem.safety_radius_m} m "
                       f"({fence.describe(fence_part)})")
    if pos_err >= position_tol_m:
        reasons.append(f"boundary position error {pos_err:.2e} m (>= {position_tol_m} m)")
    if yaw_err >= yaw_tol_rad:
        reasons.append(f"boundary yaw error {yaw_err:.2e} rad (>= {yaw_tol_rad} rad)")
    if vel_err >= velocity_tol_mps:
        reasons.append(f"boundary velocity {vel_err:.2e} m/s (>= {velocity_tol_mps} m/s)")
    return Certificate(
        ok=not reasons, n_samples=n, dt_s=float(t[1] - t[0]), max_sample_spacing_m=spacing,
        min_clearance_m=min_clear, max_speed_mps=tuple(float(v) for v in vmax),  # type: ignore[arg-type]
        min_rotor_torque_nm=tmin, max_rotor_torque_nm=tmax, max_bounds_excess_m=bex,
        boundary_position_error_m=pos_err, boundary_velocity_error_mps=vel_err,
        boundary_acceleration_error_mps2=acc_err, reasons=tuple(reasons), min_separation_margin_m=sep,
        shaft_energy_j=energy, aging=problem.aging.assess(np.concatenate(thrusts, axis=1), t, af),
        boundary_yaw_error_rad=yaw_err, min_geofence_clearance_m=fence_clear,
    )
