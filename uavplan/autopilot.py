"""The mission as flown: how a multirotor autopilot (PX4 Mission mode, ArduPilot Auto) flies a waypoint mission,
as a documented kinematic model, and the certificate of that flight against the vehicle's limits and the site's
state checks (the same :class:`uavplan.checks.StateCheck` plugs as the plan's certificate, one resolution).

The model (:class:`AutopilotModel`, name ``uavplan-autopilot/1``), in the site's ENU frame:

- **Launch.** The vehicle stands on the ground (z = ``ground_z_m``) below its start. NAV_TAKEOFF climbs
  vertically to the start altitude at ``takeoff_speed_mps`` (ramps at ``acceleration_mps2``), then NAV_DELAY
  holds it at the start until the mission clock reaches the mission's start hold (0 unless the mission waits
  longer there: ``holds_s[0]``; the plan's t = 0 is the fleet's common start).
- **Legs.** Straight lines between consecutive waypoints, each flown at the 3-D speed its DO_CHANGE_SPEED
  commands. Speed changes ramp at ``acceleration_mps2`` and begin when the vehicle passes a waypoint; before a
  stop (a waypoint with a hold time, and the last one) it brakes at the same rate to arrive at rest. Waypoints
  without a hold are passed through: the autopilot turns within ``acceptance_radius_m`` of the corner, so the
  flown path leaves the polyline by at most ``acceptance_radius_m * sin(theta / 2)`` at a turn of angle theta.
- **Landing.** NAV_LAND right after the last waypoint: a vertical descent at ``landing_speed_mps`` to the ground.
- **Columns and volume.** The take-off and landing columns (ground to start, goal to ground) are checked against
  the obstacles (and the geofence's polygon and zones) and, in the fleet, against the other vehicles; the flight
  volume and the geofence's floor apply to the flight between them (a volume whose floor is above the ground is
  entered by the take-off and left by the landing).
- **Allowances** (:meth:`FlownPath.allowance_at`). The vehicle stays within ``mission_tracking_allowance_m`` of
  the nominal motion on a straight leg at constant speed, and within that plus an excursion after its turns and
  stops, in space; within ``timing_allowance_s`` of it in time (start synchronisation, the autopilot's own speed
  shaping). A navigator changes the direction it is told to fly at a pass-through waypoint at once (by dv = 2 u
  sin(theta / 2) at pass speed u and turn theta), and the vehicle's position loop follows with a lag: as a linear
  loop of natural frequency ``loop_frequency_radps`` and damping ``loop_damping`` it strays by
  dv |h(t - t_j)|, h the loop's response to a unit velocity step, and the excursions of successive turns add up
  (a curve flown through dense waypoints strays as its centripetal acceleration over the loop's stiffness).
  Slow legs thus need less room than fast ones, gentle turns less than sharp ones. Near each turn the vehicle
  may also cut inside by ``acceptance_radius_m * sin(theta / 2)``; a stop from speed u overshoots by
  ``min(u tau, a tau^2)`` (a: ``acceleration_mps2``, tau: the peak of h, :attr:`AutopilotModel.response_peak_s`).
  A slow-down from u to v at a waypoint puts a jerk-limited autopilot (jerk ``jerk_mps3``) ahead of the
  nominal flight by about (u - v) a / j, which it keeps along the slow leg: at most what ``timing_allowance_s``
  covers at v, so no leg may be slower than :meth:`AutopilotModel.slowest_after_mps` of the speed it is entered
  at (:func:`timed_mission` keeps to it; the certificate checks it). The excursion may not exceed the acceptance
  radius: a vehicle further than that from its waypoint is not
  sequenced on by the navigator, and the model no longer holds (``uavplan-fleet simulate``'s navigator then
  diverges); such a mission is slowed before its turns (:func:`timed_mission`) or refused. The certificate
  inflates the safety radius by the allowance where it applies; the fleet's separation certificate by the
  largest one (``spatial_allowance_m``), over every relative time shift within the sum of the timing allowances.
  ``uavplan-fleet simulate`` measures the deviation of simulated flights against this allowance, sample by sample.

Set the autopilot's parameters to the model's: PX4 ``MPC_ACC_HOR`` / ArduPilot ``WPNAV_ACCEL`` (acceleration),
``MPC_TKO_SPEED`` / ``WPNAV_SPEED_UP`` (take-off), ``MPC_LAND_SPEED`` / ``LAND_SPEED`` (landing); the acceptance
radius is written into every waypoint (PX4 reads it; ArduPilot Copter uses ``WPNAV_RADIUS``: set it no larger).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import Interval, check_params
from .certificate import state_checks
from .checks import CLEARANCE, CheckResult, StateCheck
from .resolution import Resolution

if TYPE_CHECKING:
    from .obstacles import World
    from .problem import MissionProblem

Array = NDArray[np.float64]
MODEL_NAME = "uavplan-autopilot/1"
MAX_LAG_SAMPLES = 200_000
"""Samples of the turns' lag on one grid at most (about an hour of mission at 20 ms); beyond, per turn."""
KERNEL_DECAYS = 5.0
"""A turn's excursion is followed for this many decay times 1 / (zeta omega) of the loop (then below 2 % of its
peak)."""
STOP_DECAYS = 3.0
"""A stop's overshoot applies for this many decay times after the stop (less what a hold there absorbs)."""
ALLOWANCE_BIN_M = 0.02
"""The allowance is a step function of the arc length along the flown polyline, in bins of this length, m."""
ALLOWANCE_STEP_M = 0.01
"""Where a segment fails at its largest allowance, it is checked again by parts of one allowance, rounded up to
this step, m."""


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
    mission_tracking_allowance_m : float, default 0.15
        How far a vehicle flying its waypoint mission may be from this model's nominal flight on a straight leg
        at constant speed, m; the excursions near waypoints come on top (module docstring).
    loop_frequency_radps, loop_damping : float, default 1.41 and 0.4
        Natural frequency (rad/s) and damping of the vehicle's position loop as it follows a change of the
        direction it is told to fly (a navigator does not feed the turn's acceleration forward): the excursion
        after a velocity change dv is dv |h|, h its response to a unit velocity step. The defaults fit
        ``uavplan-fleet simulate``'s SE(3) controller (kp = 2 /s^2, so omega = 1.41 rad/s; its attitude loop's lag
        leaves an effective damping of 0.4: it strays 0.42 s x dv, tools/bench flown).
    jerk_mps3 : float, default 4.0
        The autopilot's jerk limit, m/s^3 (PX4 MPC_JERK_AUTO default 4, ArduPilot WPNAV_JERK 1): a stop needs
        room for its S-curve (:meth:`brake_distance_m`), which the model's constant-acceleration ramps lack.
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
    mission_tracking_allowance_m: float = 0.15
    loop_frequency_radps: float = 1.41
    loop_damping: float = 0.4
    jerk_mps3: float = 4.0
    timing_allowance_s: float = 1.0
    settle_s: float = 2.0
    ground_z_m: float = 0.0
    name: ClassVar[str] = MODEL_NAME

    _constraints: ClassVar[dict[str, Interval]] = {
        "acceleration_mps2": Interval(float, 0.05, 20.0),
        "acceptance_radius_m": Interval(float, 0.01, 10.0),
        "takeoff_speed_mps": Interval(float, 0.05, 10.0),
        "landing_speed_mps": Interval(float, 0.05, 10.0),
        "tracking_allowance_m": Interval(float, 0.0, 10.0),
        "mission_tracking_allowance_m": Interval(float, 0.0, 10.0),
        "loop_frequency_radps": Interval(float, 0.1, 100.0),
        "loop_damping": Interval(float, 0.05, 0.95),
        "jerk_mps3": Interval(float, 0.1, 100.0),
        "timing_allowance_s": Interval(float, 0.0, 60.0),
        "settle_s": Interval(float, 0.0, 600.0),
        "ground_z_m": Interval(float, -1e5, 1e5),
    }

    def __post_init__(self) -> None:
        check_params("AutopilotModel", {k: getattr(self, k) for k in self._constraints}, self._constraints)

    def climb_time_s(self, height_m: float) -> float:
        """Time of a rest-to-rest vertical move of ``height_m`` at the take-off speed and acceleration, s."""
        return sum(d for d, _, _ in _stop_profile(0.0, self.takeoff_speed_mps, abs(height_m),
                                                  self.acceleration_mps2))

    def step_response_m(self, t_s: ArrayLike) -> Array:
        """|h(t)|: how far (m) the position loop lags after a unit velocity step (1 m/s) at t = 0, at times t_s
        (s; 0 before the step)."""
        t = np.maximum(np.asarray(t_s, float), 0.0)
        w, z = self.loop_frequency_radps, self.loop_damping
        wd = w * math.sqrt(1.0 - z * z)
        return np.asarray(np.abs(np.exp(-z * w * t) * np.sin(wd * t) / wd), float)

    @property
    def response_peak_s(self) -> float:
        """The peak of |h|, s (m of excursion per m/s of velocity change): at t = atan(wd / (zeta w)) / wd."""
        w, z = self.loop_frequency_radps, self.loop_damping
        wd = w * math.sqrt(1.0 - z * z)
        return float(self.step_response_m(math.atan2(wd, z * w) / wd))

    @property
    def decay_time_s(self) -> float:
        """1 / (zeta omega): the time the loop's excursions take to decay by e, s."""
        return 1.0 / (self.loop_damping * self.loop_frequency_radps)

    @property
    def max_turn_speed_change_mps(self) -> float:
        """The largest velocity change one pass-through turn may make on its own, m/s: its excursion (the
        response peak times dv) stays within the acceptance radius."""
        return self.acceptance_radius_m / self.response_peak_s

    def brake_distance_m(self, u_mps: float, v_mps: float) -> float:
        """How long (m) a leg that ends in a stop must be for a jerk-limited autopilot entering it at u_mps and
        commanded v_mps: up to the peak p = max(u, v), braking from p at the model's acceleration a, and a / j s
        at p for each change of acceleration its S-curves make (a p a / j in all)."""
        a, j = self.acceleration_mps2, self.jerk_mps3
        p = max(u_mps, v_mps)
        return (p * p - u_mps * u_mps) / (2 * a) + p * p / (2 * a) + p * a / j

    def stop_speed_cap_mps(self, u_mps: float, length_m: float) -> float:
        """The fastest commanded speed (m/s) of a stop leg of ``length_m`` entered at u_mps that
        :meth:`brake_distance_m` fits (0 when not even the entry speed does)."""
        a, j = self.acceleration_mps2, self.jerk_mps3
        # p^2 / a + p a / j = length + u^2 / (2 a), for the peak p >= u
        rhs = length_m + u_mps * u_mps / (2 * a)
        p = (-a / j + math.sqrt((a / j) ** 2 + 4 * rhs / a)) / (2 / a)
        return float(p) if p >= u_mps - 1e-12 else 0.0

    def slowest_after_mps(self, u_mps: float) -> float:
        """The slowest commanded speed (m/s) of a leg entered at u_mps: a jerk-limited autopilot sheds a speed
        change a / j s after the model, so it runs (u - v) a / j ahead along the leg, and the timing allowance
        covers that at v only while (u - v) a / j <= v w: v >= u (a / j) / (w + a / j)."""
        lag = self.acceleration_mps2 / self.jerk_mps3
        return float(u_mps * lag / (self.timing_allowance_s + lag)) if self.timing_allowance_s + lag > 0 else 0.0

    def stop_excursion_m(self, u_mps: ArrayLike) -> Array:
        """How far (m) a vehicle overshoots a stop it brakes for from speed u_mps: min(u tau, a tau^2), tau the
        response peak (its brake ends at most tau late)."""
        u = np.asarray(u_mps, float)
        tau = self.response_peak_s
        return np.asarray(np.minimum(u * tau, self.acceleration_mps2 * tau * tau), float)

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
                  model: AutopilotModel, *, speed_caps_mps: ArrayLike | None = None,
                  holds_s: ArrayLike | None = None) -> WaypointMission:
    """The mission whose nominal flight passes each waypoint (K, 3) at its plan time (K,) s where the model
    allows: leg by leg, the slowest commanded speed that arrives in time, capped per axis by v_max_mps, by
    ``speed_caps_mps`` (K - 1,) if given, and so that every pass-through turn changes the velocity by at most
    :attr:`AutopilotModel.max_turn_speed_change_mps`. ``holds_s`` (K,): hold times (the first: a wait at the
    start), each delaying what follows."""
    wp = np.asarray(waypoints_m, float)
    t = np.asarray(times_s, float)
    holds = np.zeros(len(wp)) if holds_s is None else np.asarray(holds_s, float)
    lengths = np.linalg.norm(np.diff(wp, axis=0), axis=1)
    speeds = np.zeros(len(wp) - 1)
    caps = np.full(len(wp) - 1, np.inf) if speed_caps_mps is None else np.asarray(speed_caps_mps, float)
    half = 0.5 * WaypointMission(wp, speeds, np.zeros(len(wp)), holds).turn_angles_rad()
    with np.errstate(divide="ignore"):
        turn_cap = np.where(half > 1e-9, model.max_turn_speed_change_mps / (2.0 * np.sin(half)), np.inf)
    # a stop needs room to brake from the speed its leg is entered at: the leg before may be no faster
    a, lag = model.acceleration_mps2, model.acceleration_mps2 / model.jerk_mps3
    stops = np.flatnonzero((np.arange(1, len(wp)) == len(wp) - 1) | (holds[1:] > 0))
    entry = a * (-lag + np.sqrt(lag * lag + 2 * lengths[stops] / a))  # u^2 / (2 a) + u a / j = L
    enter_cap = np.full(len(wp) - 1, np.inf)
    enter_cap[stops[stops > 0] - 1] = entry[stops > 0]
    u, clock, late = 0.0, float(holds[0]), float(holds[0])
    vmax = np.asarray(v_max_mps, float)
    for k, length in enumerate(lengths):
        direction = np.abs(wp[k + 1] - wp[k]) / max(length, 1e-12)
        cap = float(np.min(vmax / np.maximum(direction, 1e-12)))
        stop = k == len(lengths) - 1 or holds[k + 1] > 0
        hard = min(cap, float(enter_cap[k]),
                   float(turn_cap[k + 1]) if not stop else max(model.stop_speed_cap_mps(u, float(length)), 0.05))
        target = max(t[k + 1] + late - clock, 1e-3)  # catch up with the plan's clock if an earlier leg was late
        # early rather than ahead of the model's timing: a slow-down takes a few legs; a cap asked for (a slower
        # stretch, the plan's own speed) gives way to that, the limits (v_max, a turn, a stop) do not
        floor = min(max(0.05, model.slowest_after_mps(u)), hard)
        speeds[k] = leg_speed(u, float(length), target, model.acceleration_mps2, stop,
                              max(min(hard, float(caps[k])), floor), v_min=floor)
        phases = _profile(u, speeds[k], float(length), model.acceleration_mps2, stop)
        clock += _duration(phases) + float(holds[k + 1])
        late += float(holds[k + 1])
        u = _end_speed(phases)
    return WaypointMission(wp, speeds, np.asarray(yaw_rad, float), holds)


@dataclass(frozen=True)
class FlownPath:
    """The nominal flight of a mission under the model: a polyline (launch, start, waypoints, goal, landing)
    and the arc length along it as a piecewise-quadratic function of the mission clock.

    t0_s: launch time (< 0 when the climb precedes the mission start); t_f: touchdown time, s.
    waypoint_times_s: (K,) when the nominal flight passes each mission waypoint (leaves the start: its hold).
    allowance_edges_m (B + 1,) and allowance_extra_m (B,): a step function of the arc length (m): between two
    edges the vehicle may stray ``extra`` m more than ``tracking_allowance_m`` (the excursions after turns and
    stops, the corner cuts; the module docstring).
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
    """The largest allowance anywhere on the flight, m (what the fleet's separation check inflates by)."""
    timing_allowance_s: float
    leg_speeds_mps: Array = field(default_factory=lambda: np.zeros(0))
    tracking_allowance_m: float = 0.0
    allowance_edges_m: Array = field(default_factory=lambda: np.zeros(1))
    allowance_extra_m: Array = field(default_factory=lambda: np.zeros(0))
    turn_excursion_m: float = 0.0
    """The largest excursion after turns (the loop's lag, module docstring), m."""
    excursion_limit_m: float = math.inf
    """The largest excursion the model holds for (the acceptance radius), m."""
    worst_turn: int = 0
    """The mission waypoint whose turn contributes most where the excursion is largest."""
    worst_turn_arc_m: float = 0.0
    """Where (arc length, m) the excursion after turns is largest."""
    acceptance_radius_m: float = 0.0
    slow_down_shortfall_mps: Array = field(default_factory=lambda: np.zeros(0))
    """(K - 1,) per leg, how much faster it would have to be flown not to leave a jerk-limited autopilot ahead of
    the model by more than the timing allowance covers (:meth:`AutopilotModel.slowest_after_mps`), m/s (<= 0:
    fast enough)."""
    brake_shortfall_m: Array = field(default_factory=lambda: np.zeros(0))
    """(K - 1,) per leg that ends in a stop, how much longer it would have to be for a jerk-limited autopilot to
    brake for it (:meth:`AutopilotModel.brake_distance_m`), m (<= 0: it is long enough; -inf: no stop)."""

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

    def allowance_at_arc(self, s_m: ArrayLike) -> Array:
        """The spatial allowance (m) at arc lengths s_m: the straight-leg allowance plus the excursion there."""
        s = np.asarray(s_m, float)
        if self.allowance_extra_m.size == 0:
            return np.full(s.shape, self.tracking_allowance_m)
        b = np.clip(np.searchsorted(self.allowance_edges_m, s, side="right") - 1, 0, self.allowance_extra_m.size - 1)
        return np.asarray(self.tracking_allowance_m + self.allowance_extra_m[b], float)

    def allowance_at(self, t_s: ArrayLike) -> Array:
        """The spatial allowance (m) of the nominal motion at mission times t_s (s)."""
        return self.allowance_at_arc(self.arc_at(t_s))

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

    @property
    def flight_time_s(self) -> float:
        """From the mission start (t = 0) to the arrival at the goal, s (holds included)."""
        return float(self.waypoint_times_s[-1])


def fly(mission: WaypointMission, model: AutopilotModel, *, launch_s: float | None = None) -> FlownPath:
    """The nominal flight of ``mission`` under ``model`` (see the module docstring). ``launch_s``: the mission
    time (s, <= 0) at which the take-off begins, common to a fleet (default: this vehicle's climb and
    ``settle_s`` before 0); a launch too late to climb and settle in time is moved earlier."""
    a = model.acceleration_mps2
    wp = np.asarray(mission.waypoints_m, float)
    holds = np.asarray(mission.holds_s, float)
    launch = np.array([wp[0, 0], wp[0, 1], model.ground_z_m])
    land = np.array([wp[-1, 0], wp[-1, 1], model.ground_z_m])
    vertices = np.vstack([launch, wp, land])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(vertices, axis=0), axis=1))])
    phases: list[Phase] = []
    climb = _stop_profile(0.0, model.takeoff_speed_mps, float(arc[1]), a)
    t0 = -(_duration(climb) + model.settle_s)
    t0 = t0 if launch_s is None else min(float(launch_s), t0)
    phases += climb
    wait0 = max(-t0 - _duration(climb), 0.0) + float(holds[0])
    phases.append((wait0, 0.0, 0.0))  # NAV_DELAY until the mission clock reaches the start's hold
    times = [float(holds[0])]
    u, clock = 0.0, float(holds[0])
    lengths = mission.leg_lengths_m
    k_n = len(wp)
    pass_u, peak = np.zeros(k_n), np.zeros(k_n)
    brake = np.full(len(lengths), -math.inf)
    lead = np.zeros(len(lengths))
    for k, length in enumerate(lengths):
        stop = k == len(lengths) - 1 or holds[k + 1] > 0
        if stop:
            brake[k] = model.brake_distance_m(u, float(mission.speeds_mps[k])) - float(length)
        lead[k] = model.slowest_after_mps(u) - float(mission.speeds_mps[k])
        leg = _profile(u, float(mission.speeds_mps[k]), float(length), a, stop)
        phases += leg
        clock += _duration(leg)
        peak[k + 1] = max([u, *(p[1] for p in leg), _end_speed(leg)])
        u = _end_speed(leg)
        pass_u[k + 1] = u
        times.append(clock)
        if holds[k + 1] > 0:
            phases.append((float(holds[k + 1]), 0.0, 0.0))
            clock += float(holds[k + 1])
    landing = _stop_profile(0.0, model.landing_speed_mps, float(arc[-1] - arc[-2]), a)
    phases += landing
    d = np.array([p[0] for p in phases])
    u0 = np.array([p[1] for p in phases])
    acc = np.array([p[2] for p in phases])
    starts = t0 + np.concatenate([[0.0], np.cumsum(d)[:-1]])
    s0 = np.concatenate([[0.0], np.cumsum(u0 * d + 0.5 * acc * d * d)[:-1]])
    # round-off of the closed-form pieces: scale the arc so the last piece ends exactly on the ground
    total = float(np.sum(u0 * d + 0.5 * acc * d * d))
    scale = arc[-1] / total if total > 0 else 1.0
    path = FlownPath(vertices_m=vertices, arc_m=arc, phase_t_s=starts, phase_s_m=s0 * scale,
                     phase_u_mps=u0 * scale, phase_a_mps2=acc * scale, t0_s=t0, t_f=float(t0 + d.sum()),
                     waypoint_times_s=np.asarray(times), yaw_rad=np.asarray(mission.yaw_rad, float),
                     spatial_allowance_m=model.mission_tracking_allowance_m,
                     timing_allowance_s=model.timing_allowance_s, leg_speeds_mps=np.asarray(mission.speeds_mps),
                     tracking_allowance_m=model.mission_tracking_allowance_m,
                     excursion_limit_m=model.acceptance_radius_m, acceptance_radius_m=model.acceptance_radius_m,
                     brake_shortfall_m=brake, slow_down_shortfall_mps=lead)
    return _with_allowance(path, mission, model, pass_u, peak, wait0, climb)


def _with_allowance(path: FlownPath, mission: WaypointMission, model: AutopilotModel, pass_u: Array, peak: Array,
                    wait0: float, climb: Sequence[Phase]) -> FlownPath:
    """``path`` with its allowance (module docstring) as a step function of the arc length: the excursions
    after turns (the loop's lag, added up over the turns, on the mission clock), the corner cuts (within the
    acceptance radius of each pass-through waypoint) and the stops' overshoots."""
    r = model.acceptance_radius_m
    arc = path.arc_m
    holds = np.asarray(mission.holds_s, float)
    k_n = len(holds)
    idx = np.arange(k_n)
    half = 0.5 * mission.turn_angles_rad()
    passing = (holds <= 0) & (idx > 0) & (idx < k_n - 1)
    dv = np.where(passing, 2.0 * pass_u * np.sin(half), 0.0)
    n_bins = max(1, int(math.ceil(arc[-1] / ALLOWANCE_BIN_M)))
    edges = np.linspace(0.0, arc[-1], n_bins + 1)
    extra = np.zeros(n_bins)

    def raise_to(s0: float, s1: float, value: float) -> None:
        b0 = max(int(np.searchsorted(edges, s0, side="right")) - 1, 0)
        b1 = max(min(int(np.searchsorted(edges, s1, side="left")), n_bins), b0 + 1)
        extra[b0:b1] = np.maximum(extra[b0:b1], value)

    s_wp = arc[1:-1]  # mission waypoint j is vertex j + 1 of the flown polyline
    lag, worst, worst_arc = 0.0, 0, 0.0
    turns = np.flatnonzero(dv > 0)
    if turns.size:  # the loop's lag after the turns, added up on the mission clock
        t_turn = path.waypoint_times_s[turns]
        u_max = float(max(np.max(path.leg_speeds_mps, initial=0.0), 1e-3))
        dt = min(0.02, ALLOWANCE_BIN_M / u_max)
        span = KERNEL_DECAYS * model.decay_time_s
        t0, t1 = float(t_turn.min()), float(t_turn.max()) + span + dt
        if (t1 - t0) / dt <= MAX_LAG_SAMPLES:
            t = np.arange(t0, t1, dt)
        else:  # legs slowed to almost nothing: the turns' windows only (the responses are zero before their turn
            # and below 2 % of their peak after span), so that the samples stay bounded by the turns
            t = np.unique(np.concatenate([np.arange(a, a + span + dt, dt) for a in np.asarray(t_turn, float)]))
        per = dv[turns][None, :] * model.step_response_m(t[:, None] - t_turn[None, :])  # (T, turns)
        e = per.sum(axis=1)
        k = int(np.argmax(e))
        lag, worst, worst_arc = float(e[k]), int(turns[int(np.argmax(per[k]))]), float(path.arc_at(t[k]))
        b = np.clip(np.searchsorted(edges, path.arc_at(t), side="right") - 1, 0, n_bins - 1)
        np.maximum.at(extra, b, e)
        extra[1:] = np.maximum(extra[1:], extra[:-1].copy())  # a bin's neighbours: the samples are a bin apart
        extra[:-1] = np.maximum(extra[:-1], extra[1:].copy())
    for j in np.flatnonzero(passing & (half > 0)):  # the corner cuts, within the acceptance radius
        raise_to(float(s_wp[j] - r), float(s_wp[j] + r), r * float(np.sin(half[j])))
    climb_peak = max((p[1] for p in climb), default=0.0)
    v_next = np.append(np.asarray(mission.speeds_mps, float), model.landing_speed_mps)
    for j in np.flatnonzero(~passing):  # the stops' overshoots, until the next leg has flown them out
        over = float(model.stop_excursion_m(climb_peak if j == 0 else peak[j]))
        hold = wait0 if j == 0 else float(holds[j])
        after = r + float(v_next[j]) * max(STOP_DECAYS * model.decay_time_s - hold, 0.0)
        raise_to(float(s_wp[j] - r), float(s_wp[j] + after), over)
    return replace(path, spatial_allowance_m=model.mission_tracking_allowance_m + float(extra.max(initial=0.0)),
                   allowance_edges_m=edges, allowance_extra_m=extra, turn_excursion_m=lag, worst_turn=worst,
                   worst_turn_arc_m=worst_arc)


# ---- the certificate of the flight ----------------------------------------------------------------------------
@dataclass(frozen=True)
class FlownCertificate:
    """What the nominal flight shows under the model. ``ok`` when every check holds.

    min_clearance_m: the clearance check's margin with the safety radius inflated by the allowances.
    max_speed_mps: per-axis largest commanded speed (legs, climb, descent). max_timing_error_s: largest
    |nominal - plan| passing time over the waypoints. checks: every state check's result (clearance first).
    segment_margins_m: the smallest margin (m) of every check on each segment of the flown polyline (the climb,
    each mission leg, the landing; negative where it fails), for a search that mends a mission where it fails;
    exact where it fails and on the segment with the smallest margin, else possibly a lower bound that holds
    (:meth:`uavplan.checks.StateCheck.check_parts`).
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
    segment_margins_m: tuple[float, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _column_world(world: World) -> World:
    """The world the take-off and landing columns are checked in: the geofence without its floor (the columns
    pass through it, as they pass through the flight volume's floor)."""
    fence = world.geofence
    if fence is None or not math.isfinite(fence.floor_m):
        return world
    return replace(world, geofence=replace(fence, floor_m=-math.inf))


def certify_flown(path: FlownPath, problem: MissionProblem, *, plan_times_s: ArrayLike | None = None,
                  resolution: Resolution | None = None, checks: Sequence[StateCheck] | None = None,
                  vertical_speeds_mps: tuple[float, float] = (0.0, 0.0)) -> FlownCertificate:
    """Check the nominal flight of a mission against ``problem``: every state check (default: the problem's,
    as for the plan's certificate) on the flown polyline sampled at the resolution's clearance step, with the
    safety radius inflated by the allowance where it applies (:meth:`FlownPath.allowance_at_arc`); per-axis
    speeds within v_max; every turn's velocity change within the model's limit; the flight volume between the
    take-off and landing columns (the columns: the checks, the geofence without its floor).

    plan_times_s: (K,) the plan's passing times of the waypoints, for the timing error (optional).
    vertical_speeds_mps: the take-off and landing speeds (checked against v_max along z).
    """
    res = Resolution() if resolution is None else resolution
    checks = state_checks(problem) if checks is None else tuple(checks)
    columns = _column_world(problem.world)
    step = res.clearance_step_m(problem.safety_radius_m + path.tracking_allowance_m)
    n_seg = len(path.vertices_m) - 1
    seg = np.full(n_seg, math.inf)
    best: dict[str, CheckResult] = {}
    samples = []
    for i in range(n_seg):
        a, b = float(path.arc_m[i]), float(path.arc_m[i + 1])
        s = np.linspace(a, b, max(2, int(math.ceil((b - a) / step)) + 1))
        samples.append((path.points_at_arc(s), path.allowance_at_arc(s)))
    # the climb and the descent against the columns' world, the flight between against the problem's: each
    # group's segments judged at once (StateCheck.check_parts), every segment at its largest allowance first;
    # where that fails, by the allowance of each part (in steps of ALLOWANCE_STEP_M, rounded up)
    ends = sorted({0, n_seg - 1})
    for world, group in ((columns, ends), (problem.world, [i for i in range(n_seg) if i not in ends])):
        if not group:
            continue
        pts = np.concatenate([samples[i][0] for i in group])
        allow = np.concatenate([samples[i][1] for i in group])
        parts = np.concatenate([np.full(len(samples[i][0]), k, np.intp) for k, i in enumerate(group)])
        widest = np.concatenate([np.full(len(samples[i][0]), samples[i][1].max()) for i in group])
        found = [c.check_parts(pts, parts, np.round(problem.safety_radius_m + widest, 9), world, res)
                 for c in checks]
        short = [k for k in range(len(group)) if any(not f[k].ok for f in found)]
        if short:
            sel = np.isin(parts, short)
            level = np.ceil(allow[sel] / ALLOWANCE_STEP_M - 1e-9) * ALLOWANCE_STEP_M
            sub = np.searchsorted(short, parts[sel]).astype(np.intp)  # renumbered 0 .. len(short) - 1
            again = [c.check_parts(pts[sel], sub, np.round(problem.safety_radius_m + level, 9), world, res)
                     for c in checks]
            for f, g in zip(found, again, strict=True):
                for q, r in zip(short, g, strict=True):
                    f[q] = r
        for f in found:
            for q, r in enumerate(f):
                i = group[q]
                seg[i] = min(seg[i], r.margin_m)
                if r.name not in best or r.margin_m < best[r.name].margin_m:
                    best[r.name] = r
    bex = 0.0
    for i in range(1, n_seg - 1):  # the flight volume holds between the columns
        ex = float(problem.world.bounds_excess(samples[i][0]).max())
        seg[i] = min(seg[i], -ex)
        bex = max(bex, ex)
    results = tuple(best[c.name] for c in checks if c.name in best)
    clear = best.get(CLEARANCE)
    d = np.diff(path.vertices_m[1:-1], axis=0)
    n = np.linalg.norm(d, axis=1)
    per_axis = np.abs(d) / np.where(n > 0, n, 1.0)[:, None] * path.leg_speeds_mps[:, None]
    vmax = per_axis.max(axis=0) if per_axis.size else np.zeros(3)
    vmax[2] = max(vmax[2], *vertical_speeds_mps)
    reasons = [r.reason or f"{r.name} check failed" for r in results if not r.ok]
    lim = np.asarray(problem.v_max_mps, float)
    over = per_axis - lim[None, :] if per_axis.size else np.zeros((0, 3))
    for ax, v, lv in zip("xyz", vmax, lim, strict=True):
        if v > lv + 1e-9:
            reasons.append(f"commanded speed along {ax} {v:.3f} m/s above the limit {lv} m/s")
    if over.size:
        seg[1:-1] = np.minimum(seg[1:-1], np.where(over.max(axis=1) > 1e-9, -over.max(axis=1), math.inf))
    for k in np.flatnonzero(path.slow_down_shortfall_mps > 1e-6):
        reasons.append(f"leg {k} slows down to {path.leg_speeds_mps[k]:.2f} m/s, {path.slow_down_shortfall_mps[k]:.2f} "
                       f"m/s below what keeps a jerk-limited autopilot within the timing allowance of the model")
        seg[k + 1] = min(seg[k + 1], -float(path.slow_down_shortfall_mps[k]))
    for k in np.flatnonzero(path.brake_shortfall_m > 1e-6):
        reasons.append(f"the stop at waypoint {k + 1} needs {path.brake_shortfall_m[k]:.2f} m more than its leg "
                       f"to brake for it at {path.leg_speeds_mps[k]:.2f} m/s with the model's acceleration and jerk")
        seg[k + 1] = min(seg[k + 1], -float(path.brake_shortfall_m[k]))
    if path.turn_excursion_m > path.excursion_limit_m + 1e-9:
        j = path.worst_turn
        reasons.append(f"after the turn at waypoint {j} the vehicle would stray {path.turn_excursion_m:.2f} m, more "
                       f"than the acceptance radius {path.excursion_limit_m:g} m (the navigator would not sequence "
                       f"its waypoints)")
        i = int(np.clip(np.searchsorted(path.arc_m, path.worst_turn_arc_m, side="right") - 1, 0, n_seg - 1))
        seg[i] = min(seg[i], -(path.turn_excursion_m - path.excursion_limit_m))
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
        launch_s=path.t0_s, touchdown_s=path.t_f, reasons=tuple(reasons), checks=results,
        segment_margins_m=tuple(float(x) for x in seg))
