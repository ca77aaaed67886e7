"""The mission as flown: how a multirotor autopilot (PX4 Mission mode, ArduPilot Auto) flies a waypoint mission,
as a documented kinematic model, and the certificate of that flight against the vehicle's limits and the site's
state checks (the same :class:`uavplan.checks.StateCheck` plugs as the plan's certificate, one resolution).

The model (:class:`AutopilotModel`, name ``uavplan-autopilot/1``), in the site's ENU frame:

- **Launch.** The vehicle stands on the ground (z = ``ground_z_m``) below its start. NAV_TAKEOFF climbs
  vertically to the start altitude at ``takeoff_speed_mps`` (ramps at ``acceleration_mps2``), then NAV_DELAY
  holds it at the start until the mission clock reaches 0 (the plan's t = 0, the fleet's common start).
- **Legs.** Straight lines between consecutive waypoints, each flown at the 3-D speed its DO_CHANGE_SPEED
  commands. Speed changes ramp at ``acceleration_mps2`` and begin when the vehicle passes a waypoint; before a
  stop (a waypoint with a hold time, and the last one) it brakes at the same rate to arrive at rest. Waypoints
  without a hold are passed through: the autopilot turns within ``acceptance_radius_m`` of the corner, so the
  flown path leaves the polyline by at most ``acceptance_radius_m * sin(theta / 2)`` at a turn of angle theta.
- **Landing.** NAV_LAND right after the last waypoint: a vertical descent at ``landing_speed_mps`` to the ground.
- **Allowances.** The vehicle stays within ``mission_tracking_allowance_m`` (plus the corner cut) of that nominal motion
  in space, and within ``timing_allowance_s`` of it in time (start synchronisation, the autopilot's own speed
  planning). The certificate inflates the safety radius by the spatial allowance; the fleet's separation
  certificate compares every pair over every relative time shift within the sum of their timing allowances.

Set the autopilot's parameters to the model's: PX4 ``MPC_ACC_HOR`` / ArduPilot ``WPNAV_ACCEL`` (acceleration),
``MPC_TKO_SPEED`` / ``WPNAV_SPEED_UP`` (take-off), ``MPC_LAND_SPEED`` / ``LAND_SPEED`` (landing); the acceptance
radius is written into every waypoint (PX4 reads it; ArduPilot Copter uses ``WPNAV_RADIUS``: set it no larger).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import Interval, check_params
from .certificate import state_checks
from .checks import CLEARANCE, CheckResult, StateCheck
from .resolution import Resolution

if TYPE_CHECKING:
    from .problem import MissionProblem

Array = NDArray[np.float64]
MODEL_NAME = "uavplan-autopilot/1"


@dataclass(frozen=True)
class AutopilotModel:
    """How an autopilot flies a waypoint mission (see the module docstring); every figure SI.

    Parameters
    ----------
    acceleration_mps2 : float, default 2.0
        Along-track acceleration and braking, m/s^2 (PX4 MPC_ACC_HOR default 3, ArduPilot WPNAV_ACCEL 2.5).
    acceptance_radius_m : float, default 0.5
        Acceptance radius written into every waypoint, m: the autopilot turns within it.
    takeoff_speed_mps, landing_speed_mps : float, default 1.0 and 0.5
        Vertical speeds of NAV_TAKEOFF and NAV_LAND, m/s.
    tracking_allowance_m : float, default 0.15
        How far a vehicle flying its setpoint stream may be from it in space, m (position control error).
    mission_tracking_allowance_m : float, default 0.35
        How far a vehicle flying its waypoint mission may be from this model's nominal flight in space, m, on
        top of the corner cut: the navigator's speed shaping and corners are tracked less tightly than a smooth
        setpoint stream (``uavplan-fleet simulate`` measured up to 0.29 m on the bundled and hard sites).
    timing_allowance_s : float, default 1.0
        How far ahead or behind the nominal motion it may be in time, s (the S-curves of a jerk-limited
        autopilot lag the model's constant-acceleration ramps by about a / (2 j) at every speed change).
    settle_s : float, default 2.0
        Least hover at the start between the end of the climb and the mission start, s.
    ground_z_m : float, default 0.0
        Height of the launch and landing points (ENU z of home), m.
    """

    acceleration_mps2: float = 2.0
    acceptance_radius_m: float = 0.5
    takeoff_speed_mps: float = 1.0
    landing_speed_mps: float = 0.5
    tracking_allowance_m: float = 0.15
    mission_tracking_allowance_m: float = 0.35
    timing_allowance_s: float = 1.0
    settle_s: float = 2.0
    ground_z_m: float = 0.0
    name: ClassVar[str] = MODEL_NAME

    _constraints: ClassVar[dict[str, Interval]] = {
        "acceleration_mps2": Interval(float, 0.0, 20.0, closed="right"),
        "acceptance_radius_m": Interval(float, 0.0, 10.0, closed="right"),
        "takeoff_speed_mps": Interval(float, 0.0, 10.0, closed="right"),
        "landing_speed_mps": Interval(float, 0.0, 10.0, closed="right"),
        "tracking_allowance_m": Interval(float, 0.0, 10.0),
        "mission_tracking_allowance_m": Interval(float, 0.0, 10.0),
        "timing_allowance_s": Interval(float, 0.0, 60.0),
        "settle_s": Interval(float, 0.0, 600.0),
        "ground_z_m": Interval(float, None, None),
    }

    def __post_init__(self) -> None:
        check_params("AutopilotModel", {k: getattr(self, k) for k in self._constraints}, self._constraints)

    def climb_time_s(self, height_m: float) -> float:
        """Time of a rest-to-rest vertical move of ``height_m`` at the take-off speed and acceleration, s."""
        return sum(d for d, _, _ in _stop_profile(0.0, self.takeoff_speed_mps, abs(height_m),
                                                  self.acceleration_mps2))

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, **asdict(self)}


# ---- one leg's speed profile ----------------------------------------------------------------------------------
Phase = tuple[float, float, float]
"""(duration s, speed at its start m/s, acceleration m/s^2) of a constant-acceleration piece."""


def _stop_profile(u: float, v: float, length: float, a: float) -> list[Phase]:
    """From speed u, towards v, over ``length`` m, arriving at rest (braking at a, harder if it must)."""
    if length <= 0.0:
        return []
    if u <= v:
        p = min(v, math.sqrt(a * length + 0.5 * u * u))
        cruise = max(length - (p * p - u * u) / (2 * a) - p * p / (2 * a), 0.0)
        return [((p - u) / a, u, a), (cruise / p if p > 0 else 0.0, p, 0.0), (p / a, p, -a)]
    if u * u / (2 * a) <= length:  # slow to v, cruise, brake
        cruise = length - (u * u - v * v) / (2 * a) - v * v / (2 * a)
        return [((u - v) / a, u, -a), (cruise / v if v > 0 else 0.0, v, 0.0), (v / a, v, -a)]
    brake = u * u / (2 * length)  # too fast to stop at a: the model brakes harder (and says so by its timing)
    return [(u / brake, u, -brake)]


def _pass_profile(u: float, v: float, length: float, a: float) -> list[Phase]:
    """From speed u, towards v, over ``length`` m, passing through the end at whatever speed it has reached."""
    if length <= 0.0:
        return []
    sign = 1.0 if v >= u else -1.0
    ramp = abs(v * v - u * u) / (2 * a)
    if ramp >= length:
        w = math.sqrt(max(u * u + sign * 2 * a * length, 0.0))
        return [(abs(w - u) / a, u, sign * a)]
    return [(abs(v - u) / a, u, sign * a), ((length - ramp) / v, v, 0.0)]


def _profile(u: float, v: float, length: float, a: float, stop: bool) -> list[Phase]:
    return _stop_profile(u, v, length, a) if stop else _pass_profile(u, v, length, a)


def _end_speed(phases: Sequence[Phase]) -> float:
    d, u, acc = phases[-1] if phases else (0.0, 0.0, 0.0)
    return max(u + acc * d, 0.0)


def _duration(phases: Sequence[Phase]) -> float:
    return float(sum(p[0] for p in phases))


def leg_speed(u: float, length: float, target_s: float, a: float, stop: bool, v_cap: float,
              v_min: float = 0.05) -> float:
    """The commanded speed (m/s, in [v_min, v_cap]) with which a leg of ``length`` m entered at speed u takes
    ``target_s`` seconds under the model (the slowest such speed; v_cap when even that is too slow, v_min when
    even that is too fast). Bisection: a leg's duration does not increase with the commanded speed."""
    lo, hi = v_min, max(v_cap, v_min)
    if _duration(_profile(u, hi, length, a, stop)) >= target_s:
        return hi
    if _duration(_profile(u, lo, length, a, stop)) <= target_s:
        return lo
    for _ in range(48):
        mid = 0.5 * (lo + hi)
        if _duration(_profile(u, mid, length, a, stop)) > target_s:
            lo = mid
        else:
            hi = mid
    return hi


# ---- the mission and its nominal flight -----------------------------------------------------------------------
@dataclass(frozen=True)
class WaypointMission:
    """A waypoint mission as an autopilot receives it, in the site's ENU frame.

    waypoints_m: (K, 3) the start (take-off target), the waypoints flown through, the goal (landing above).
    speeds_mps: (K - 1,) commanded 3-D speed of each leg. yaw_rad: (K,) heading at each waypoint (ENU).
    holds_s: (K,) hold time at each waypoint (0: pass through). The first leg begins at mission time 0.
    """

    waypoints_m: Array
    speeds_mps: Array
    yaw_rad: Array
    holds_s: Array

    def __post_init__(self) -> None:
        k = np.asarray(self.waypoints_m).shape[0]
        if k < 2 or np.shape(self.speeds_mps) != (k - 1,) or np.shape(self.holds_s) != (k,) \
                or np.shape(self.yaw_rad) != (k,):
            raise ValueError(f"WaypointMission: need K >= 2 waypoints, K - 1 speeds and K holds and yaws, got "
                             f"{np.shape(self.waypoints_m)}, {np.shape(self.speeds_mps)}, {np.shape(self.holds_s)}")

    @property
    def leg_lengths_m(self) -> Array:
        return np.asarray(np.linalg.norm(np.diff(self.waypoints_m, axis=0), axis=1), float)

    def turn_angles_rad(self) -> Array:
        """(K,) angle between the incoming and outgoing leg at each waypoint (0 at the ends and on a line)."""
        d = np.diff(self.waypoints_m, axis=0)
        n = np.linalg.norm(d, axis=1)
        u = d / np.where(n > 0, n, 1.0)[:, None]
        c = np.clip(np.sum(u[:-1] * u[1:], axis=1), -1.0, 1.0)
        out = np.zeros(len(self.waypoints_m))
        out[1:-1] = np.arccos(c)
        return out


def timed_mission(waypoints_m: ArrayLike, times_s: ArrayLike, yaw_rad: ArrayLike, v_max_mps: Sequence[float],
                  model: AutopilotModel) -> WaypointMission:
    """The mission whose nominal flight passes each waypoint (K, 3) at its plan time (K,) s where the model
    allows: leg by leg, the slowest commanded speed that arrives in time, capped per axis by v_max_mps."""
    wp = np.asarray(waypoints_m, float)
    t = np.asarray(times_s, float)
    lengths = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    speeds = np.zeros(len(wp) - 1)
    u, clock = 0.0, 0.0
    vmax = np.asarray(v_max_mps, float)
    for k, length in enumerate(lengths):
        direction = np.abs(wp[k + 1] - wp[k]) / max(length, 1e-12)
        cap = float(np.min(vmax / np.maximum(direction, 1e-12)))
        stop = k == len(lengths) - 1
        target = max(t[k + 1] - clock, 1e-3)  # catch up with the plan's clock if an earlier leg was late
        speeds[k] = leg_speed(u, float(length), target, model.acceleration_mps2, stop, cap)
        phases = _profile(u, speeds[k], float(length), model.acceleration_mps2, stop)
        clock += _duration(phases)
        u = _end_speed(phases)
    return WaypointMission(wp, speeds, np.asarray(yaw_rad, float), np.zeros(len(wp)))


@dataclass(frozen=True)
class FlownPath:
    """The nominal flight of a mission under the model: a polyline (launch, start, waypoints, goal, landing)
    and the arc length along it as a piecewise-quadratic function of the mission clock.

    t0_s: launch time (< 0 when the climb precedes the mission start); t_f: touchdown time, s.
    waypoint_times_s: (K,) when the nominal flight passes each mission waypoint (start at 0).
    """

    vertices_m: Array
    arc_m: Array
    phase_t_s: Array
    phase_s_m: Array
    phase_u_mps: Array
    phase_a_mps2: Array
    t0_s: float
    t_f: float
    waypoint_times_s: Array
    yaw_rad: Array
    spatial_allowance_m: float
    """The tracking allowance plus the largest corner cut, m (what the fleet's separation check inflates by)."""
    timing_allowance_s: float
    leg_speeds_mps: Array = field(default_factory=lambda: np.zeros(0))
    tracking_allowance_m: float = 0.0
    corner_cuts_m: Array = field(default_factory=lambda: np.zeros(0))
    """(K,) how far the turn at each mission waypoint may cut inside the polyline, m (0 at the ends)."""
    acceptance_radius_m: float = 0.0

    def arc_at(self, t_s: ArrayLike) -> Array:
        """Arc length (m) along the polyline at mission times t_s (s), held at the ends."""
        t = np.clip(np.asarray(t_s, float), self.t0_s, self.t_f)
        i = np.clip(np.searchsorted(self.phase_t_s, t, side="right") - 1, 0, len(self.phase_t_s) - 1)
        dt = t - self.phase_t_s[i]
        s = self.phase_s_m[i] + self.phase_u_mps[i] * dt + 0.5 * self.phase_a_mps2[i] * dt * dt
        return np.asarray(np.clip(s, 0.0, self.arc_m[-1]), float)

    def points_at_arc(self, s_m: ArrayLike) -> Array:
        """Positions (..., 3) m on the polyline at arc lengths s_m."""
        s = np.clip(np.asarray(s_m, float), 0.0, self.arc_m[-1])
        j = np.clip(np.searchsorted(self.arc_m, s, side="right") - 1, 0, len(self.arc_m) - 2)
        seg = self.arc_m[j + 1] - self.arc_m[j]
        f = np.where(seg > 0, (s - self.arc_m[j]) / np.where(seg > 0, seg, 1.0), 0.0)
        out: Array = self.vertices_m[j] + f[..., None] * (self.vertices_m[j + 1] - self.vertices_m[j])
        return out

    def positions(self, t_s: ArrayLike) -> Array:
        """(..., 3) nominal positions (m) at mission times t_s (s): on the ground before launch and after
        touchdown."""
        return self.points_at_arc(self.arc_at(t_s))

    def derivatives(self, t_s: ArrayLike) -> Array:
        """(2, M, 4): positions and velocities (x, y, z m, m/s; yaw rad and 0) at times t_s, as a Trajectory's
        first two orders, so that the fleet's separation check reads either."""
        t = np.atleast_1d(np.asarray(t_s, float))
        p = self.positions(t)
        eps = 1e-3
        v = (self.positions(t + eps) - self.positions(t - eps)) / (2 * eps)
        yaw = np.zeros(t.shape)
        return np.stack([np.column_stack([p, yaw]), np.column_stack([v, yaw])])

    def polyline_samples(self, step_m: float) -> Array:
        """Positions (N, 3) along the whole flown polyline, consecutive samples at most ``step_m`` apart."""
        n = max(2, int(math.ceil(self.arc_m[-1] / step_m)) + 1)
        return self.points_at_arc(np.linspace(0.0, self.arc_m[-1], n))


def fly(mission: WaypointMission, model: AutopilotModel, *, launch_s: float | None = None) -> FlownPath:
    """The nominal flight of ``mission`` under ``model`` (see the module docstring). ``launch_s``: the mission
    time (s, <= 0) at which the take-off begins, common to a fleet (default: this vehicle's climb and
    ``settle_s`` before 0); a launch too late to climb and settle in time is moved earlier."""
    a = model.acceleration_mps2
    wp = np.asarray(mission.waypoints_m, float)
    launch = np.array([wp[0, 0], wp[0, 1], model.ground_z_m])
    land = np.array([wp[-1, 0], wp[-1, 1], model.ground_z_m])
    vertices = np.vstack([launch, wp, land])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(vertices, axis=0), axis=1))])
    phases: list[Phase] = []
    climb = _stop_profile(0.0, model.takeoff_speed_mps, float(arc[1]), a)
    t0 = -(_duration(climb) + model.settle_s)
    t0 = t0 if launch_s is None else min(float(launch_s), t0)
    phases += climb
    phases.append((max(-t0 - _duration(climb), 0.0), 0.0, 0.0))  # NAV_DELAY until the mission clock is 0
    times = [0.0]
    u, clock = 0.0, 0.0
    lengths = mission.leg_lengths_m
    for k, length in enumerate(lengths):
        stop = k == len(lengths) - 1 or mission.holds_s[k + 1] > 0
        leg = _profile(u, float(mission.speeds_mps[k]), float(length), a, stop)
        phases += leg
        clock += _duration(leg)
        u = _end_speed(leg)
        times.append(clock)
        if mission.holds_s[k + 1] > 0:
            phases.append((float(mission.holds_s[k + 1]), 0.0, 0.0))
            clock += float(mission.holds_s[k + 1])
    phases += _stop_profile(0.0, model.landing_speed_mps, float(arc[-1] - arc[-2]), a)
    d = np.array([p[0] for p in phases])
    u0 = np.array([p[1] for p in phases])
    acc = np.array([p[2] for p in phases])
    starts = t0 + np.concatenate([[0.0], np.cumsum(d)[:-1]])
    s0 = np.concatenate([[0.0], np.cumsum(u0 * d + 0.5 * acc * d * d)[:-1]])
    # round-off of the closed-form pieces: scale the arc so the last piece ends exactly on the ground
    total = float(np.sum(u0 * d + 0.5 * acc * d * d))
    scale = arc[-1] / total if total > 0 else 1.0
    turns = mission.turn_angles_rad()
    cuts = model.acceptance_radius_m * np.sin(0.5 * turns) * (np.asarray(mission.holds_s) <= 0)
    cuts[[0, -1]] = 0.0
    cut = float(np.max(cuts, initial=0.0))
    return FlownPath(vertices_m=vertices, arc_m=arc, phase_t_s=starts, phase_s_m=s0 * scale,
                     phase_u_mps=u0 * scale, phase_a_mps2=acc * scale, t0_s=t0, t_f=float(t0 + d.sum()),
                     waypoint_times_s=np.asarray(times), yaw_rad=np.asarray(mission.yaw_rad, float),
                     spatial_allowance_m=model.mission_tracking_allowance_m + cut,
                     timing_allowance_s=model.timing_allowance_s, leg_speeds_mps=np.asarray(mission.speeds_mps),
                     tracking_allowance_m=model.mission_tracking_allowance_m, corner_cuts_m=cuts,
                     acceptance_radius_m=model.acceptance_radius_m)


# ---- the certificate of the flight ----------------------------------------------------------------------------
@dataclass(frozen=True)
class FlownCertificate:
    """What the nominal flight shows under the model. ``ok`` when every check holds.

    min_clearance_m: the clearance check's margin with the safety radius inflated by the allowances.
    max_speed_mps: per-axis largest commanded speed (legs, climb, descent). max_timing_error_s: largest
    |nominal - plan| passing time over the waypoints. checks: every state check's result (clearance first).
    """

    ok: bool
    model: str
    spatial_allowance_m: float
    timing_allowance_s: float
    min_clearance_m: float
    binding: str | None
    max_speed_mps: tuple[float, float, float]
    max_timing_error_s: float
    launch_s: float
    touchdown_s: float
    reasons: tuple[str, ...]
    checks: tuple[CheckResult, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def certify_flown(path: FlownPath, problem: MissionProblem, *, plan_times_s: ArrayLike | None = None,
                  resolution: Resolution | None = None, checks: Sequence[StateCheck] | None = None,
                  vertical_speeds_mps: tuple[float, float] = (0.0, 0.0)) -> FlownCertificate:
    """Check the nominal flight of a mission against ``problem``: every state check (default: the problem's,
    as for the plan's certificate) on the flown polyline sampled at the resolution's clearance step, with the
    safety radius inflated by the tracking allowance, and within the acceptance radius of each pass-through
    waypoint by its corner cut as well; per-axis speeds within v_max; the flight volume.

    plan_times_s: (K,) the plan's passing times of the waypoints, for the timing error (optional).
    vertical_speeds_mps: the take-off and landing speeds (checked against v_max along z).
    """
    res = Resolution() if resolution is None else resolution
    checks = state_checks(problem) if checks is None else tuple(checks)

    def run(points: Array, allowance: float) -> tuple[CheckResult, ...]:
        radius = round(problem.safety_radius_m + allowance, 9)
        return tuple(c.check(points, problem.world, radius, res) for c in checks)

    # the whole flight within the tracking allowance; around each turn, within its corner cut as well
    base = path.tracking_allowance_m
    pts = path.polyline_samples(res.clearance_step_m(problem.safety_radius_m + base))
    results = run(pts, base)
    for k in np.flatnonzero(path.corner_cuts_m > 1e-6):
        s0 = path.arc_m[k + 1]  # vertex k + 1 of the flown polyline is mission waypoint k (0 is the launch)
        step = res.clearance_step_m(problem.safety_radius_m + base + path.corner_cuts_m[k])
        r = path.acceptance_radius_m
        arc = np.linspace(s0 - r, s0 + r, max(3, int(math.ceil(2 * r / step)) + 1))
        near = run(path.points_at_arc(arc), base + float(path.corner_cuts_m[k]))
        results = tuple(min(a, b, key=lambda c: c.margin_m) for a, b in zip(results, near, strict=True))
    clear = next((r for r in results if r.name == CLEARANCE), None)
    d = np.diff(path.vertices_m[1:-1], axis=0)
    n = np.linalg.norm(d, axis=1)
    per_axis = np.abs(d) / np.where(n > 0, n, 1.0)[:, None] * path.leg_speeds_mps[:, None]
    vmax = per_axis.max(axis=0) if per_axis.size else np.zeros(3)
    vmax[2] = max(vmax[2], *vertical_speeds_mps)
    reasons = [r.reason or f"{r.name} check failed" for r in results if not r.ok]
    for ax, v, lim in zip("xyz", vmax, problem.v_max_mps, strict=True):
        if v > lim + 1e-9:
            reasons.append(f"commanded speed along {ax} {v:.3f} m/s above the limit {lim} m/s")
    bex = float(problem.world.bounds_excess(pts).max())
    if bex > 1e-9:
        reasons.append(f"the flown path leaves the flight volume by {bex:.3f} m")
    timing = 0.0
    if plan_times_s is not None:
        timing = float(np.max(np.abs(path.waypoint_times_s - np.asarray(plan_times_s, float))))
    return FlownCertificate(
        ok=not reasons, model=MODEL_NAME, spatial_allowance_m=path.spatial_allowance_m,
        timing_allowance_s=path.timing_allowance_s, min_clearance_m=math.inf if clear is None else clear.margin_m,
        binding=None if clear is None else clear.binding,
        max_speed_mps=(float(vmax[0]), float(vmax[1]), float(vmax[2])), max_timing_error_s=timing,
        launch_s=path.t0_s, touchdown_s=path.t_f, reasons=tuple(reasons), checks=results)
