"""What the fleet flies, certified: each vehicle's waypoint mission under the autopilot model
(:mod:`uavplan.autopilot`) and its setpoint stream, on one mission clock.

For every certified plan, a mission file is searched for before it is refused (the setpoint streams stay exactly
as they are). Each vehicle's mission has a :class:`Form`: how its plan becomes waypoints, speeds and holds.

1. **As reduced.** The plan is reduced to waypoints (Douglas-Peucker) with a tolerance that follows from its
   certified margins (half its clearance beyond the allowance and a quarter of the fleet's separation margin,
   within [TOL_MIN_M, TOL_MAX_M]); the legs get the speeds that pass each waypoint at the plan's time
   (:func:`uavplan.autopilot.timed_mission`). Its nominal flight is certified
   (:func:`uavplan.autopilot.certify_flown`) with the site's checks at the site's resolution, the safety radius
   inflated by the allowance where it applies.
2. **Where the certificate fails** (the flown segments it names), in order of cost: **denser waypoints** there
   (a smaller tolerance locally, DENSER, the plan's timing kept as well), then **lower leg speeds** there
   (SLOWER: DO_CHANGE_SPEED per leg; smaller turn and stop excursions).
3. **The fleet as it would fly**: mission files where exported, setpoint streams otherwise
   (:func:`uavplan.fleet.separation.flown_separation`, each vehicle within its spatial and timing allowance).
   While a pair conflicts, the lower-ranked vehicle with a mission file is mended at the conflict's instant
   (found from the two flights): denser waypoints around it (its timing follows the plan's, which was
   deconflicted), then a **hold** that separates the pair in time (a NAV_WAYPOINT hold time at its last
   waypoint before the instant, HOLDS_S; or a longer NAV_DELAY at the start, DELAYS_S), then an **altitude
   layer** (LAYERS) that separates it in space.

The first form the as-flown certificate accepts is kept; a mission file is refused only when none is, naming
every form tried and why it failed (:class:`uavplan.fleet.summary.MissionAttempt`, in the summary); its setpoint
stream stays available. Each vehicle's final decision is one line (:attr:`FlightPlan.messages`).

Setpoint streams are the certified plans themselves: planned with the safety radius plus the tracking allowance
(:func:`uavplan.fleet.pipeline.vehicle_tasks`), so the plan's certificate covers them as flown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from datetime import datetime
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavplan.autopilot import (
    AutopilotModel,
    FlownCertificate,
    FlownPath,
    WaypointMission,
    certify_flown,
    fly,
    timed_mission,
)
from uavplan.frames import Origin
from uavplan.io.mavlink import Firmware, MissionItem, MissionStart, mission_items
from uavplan.problem import MissionProblem
from uavplan.resolution import Resolution
from uavplan.trajectory import Trajectory
from uavplan.waypoints import plan_waypoints

from .deconflict import FleetResult
from .mission import Mission
from .separation import Conflict, Flight, FlownSeparation, SeparationReport
from .site import Site
from .summary import FlownSummary, MissionAttempt, MissionFileSummary, VehicleFlownSummary
from .task import VehicleTask

Array = NDArray[np.float64]
TOL_MIN_M, TOL_MAX_M = 0.02, 0.5
"""Range of the waypoint tolerance, m: below 2 cm the waypoints stop being a simplification; above 0.5 m the
legs' timing drifts from the plan's between waypoints."""
SETPOINTS = "setpoint-stream/1"
"""Name of the model the setpoint streams are certified under: the plan itself, planned with the safety radius
plus the tracking allowance, followed on the mission clock."""
DENSER = (0.5, 0.25, 0.0)
"""Denser waypoints where the certificate fails: these shares of the base tolerance (at least TOL_MIN_M; 0:
TOL_TIGHT_M), in order."""
TOL_TIGHT_M = 0.005
"""The smallest tolerance of denser waypoints, m: where a plan passes an obstacle with less room beyond its
tracking allowance than TOL_MIN_M (a waypoint every few decimetres along a curve)."""
SLOWER = (0.7, 0.5, 0.35, 0.2, 0.1)
"""Lower leg speeds where it fails: these shares of the legs' speeds, in order (with the densest waypoints): at
a tenth, a curve flown at 1.5 m/s strays a hundredth as far (the lag after turns grows with the speed squared)."""
SLOW_LEAD_S = 3.0
"""Lower leg speeds begin this much plan time before where the certificate fails, s: no leg may be flown below
a third or so of the speed it is entered at (:meth:`uavplan.autopilot.AutopilotModel.slowest_after_mps`)."""
HOLDS_S = (1.0, 2.0, 4.0, 8.0)
"""Hold times tried at the last waypoint before a conflict, s."""
GOAL_HOLDS_S = (2.0, 4.0, 8.0, 16.0, 32.0)
"""Hover times tried at the goal before the landing, for a conflict in the landing column, s."""
DELAYS_S = (1.0, 2.0, 4.0, 8.0, 16.0)
"""Waits beyond the common start tried in the NAV_DELAY, s (whole seconds: ArduPilot's NAV_DELAY waits for a
time of day in whole seconds)."""
CONFLICT_WINDOW_S = 6.0
"""Half-width of the plan-time window around a conflict's instant in which denser waypoints keep the timing, s."""
MENDS_PER_VEHICLE = 4
"""A vehicle's mission file is mended for at most this many conflicts; one still conflicting is refused."""
LONGEST_FACTOR, LONGEST_EXTRA_S = 3.0, 120.0
"""A mission form whose flight lasts more than LONGEST_FACTOR x its plan's t_f + LONGEST_EXTRA_S (s) is refused
(legs slowed to almost nothing): by the fleet's mending before its separation is measured."""
LAYERS = (1, -1, 2, -2)
"""Altitude layers a mission file may move to, in steps of :func:`_layer_step`, in this order."""
MIN_LAYER_HEIGHT_M = 2.0
"""A layer below the plan's altitude keeps every waypoint at least this high above the ground (or at the plan's
own lowest altitude, if that is lower)."""


@dataclass(frozen=True)
class Form:
    """How a vehicle's plan becomes its mission: the reduction tolerance (m), plan-time windows reduced more
    finely with their timing kept (from s, to s, tolerance m), windows whose legs fly at a share of their speed
    (from s, to s, share), a hold at the last waypoint at or before a plan time (plan time s, hold s; time 0: the
    start, as a longer NAV_DELAY), and an altitude offset (m)."""

    tolerance_m: float
    tight: tuple[tuple[float, float, float], ...] = ()
    slow: tuple[tuple[float, float, float], ...] = ()
    hold: tuple[float, float] | None = None
    layer_m: float = 0.0

    def describe(self, holds_s: Array | None = None) -> str:
        """The form in words: 'as reduced (tolerance 0.21 m)', 'denser waypoints at 3.0-9.5 s (tolerance 0.05
        m); hold 2 s at waypoint 4', ..."""
        parts = [f"as reduced (tolerance {self.tolerance_m:.2f} m)"] if not (self.tight or self.slow or self.hold
                                                                              or self.layer_m) else []
        if self.tight:
            parts.append("denser waypoints at " + ", ".join(f"{a:.1f}-{b:.1f} s" for a, b, _ in self.tight)
                         + f" (tolerance {min(x for _, _, x in self.tight):.3g} m)")
        if self.slow:
            parts.append("legs at " + ", ".join(f"{a:.1f}-{b:.1f} s" for a, b, _ in self.slow)
                         + f" at {100 * min(x for _, _, x in self.slow):.0f} % speed")
        if self.hold is not None:
            j = None if holds_s is None else int(np.flatnonzero(holds_s > 0)[0]) if np.any(holds_s > 0) else None
            last = holds_s is not None and j == len(holds_s) - 1
            parts.append(f"NAV_DELAY {self.hold[1]:g} s beyond the start" if j == 0 or self.hold[0] <= 0 else
                         f"hold {self.hold[1]:g} s at the goal before landing" if last else
                         f"hold {self.hold[1]:g} s at waypoint {j if j is not None else '?'}")
        if self.layer_m:
            parts.append(f"altitude layer {self.layer_m:+g} m")
        return "; ".join(parts)


@dataclass(frozen=True)
class VehicleFlight:
    """One vehicle's exports as flown: its mission (if any), the nominal flight and its certificate, and why
    the mission file is refused (None when it is exported); the form exported and every form tried."""

    id: str
    system_id: int
    tolerance_m: float
    mission: WaypointMission | None
    path: FlownPath | None
    certificate: FlownCertificate | None
    refused: str | None
    start_z_m: float = 0.0
    """Altitude of the plan's start (ENU z), m: the take-off climbs there (plus the layer)."""
    layer_m: float = 0.0
    """Altitude offset of the mission file's route from the plan's (a layer that separates it in space), m."""
    form: Form | None = None
    attempts: tuple[MissionAttempt, ...] = ()
    plan_times_s: Array | None = None
    """(K,) the plan's times at the mission's waypoints, s."""

    @property
    def mission_file(self) -> bool:
        """The mission file is certified and exported."""
        return self.refused is None and self.mission is not None

    @property
    def decision(self) -> str:
        """The final mission-file decision in one line (every form tried and why it failed: ``attempts``)."""
        tried = [a for a in self.attempts if not a.certified]
        if not self.mission_file or self.mission is None or self.form is None:
            if not tried:
                return f"{self.id}: {self.refused or 'no mission file'}"
            last = tried[-1]
            return (f"{self.id}: mission file refused (fly its setpoint stream): {len(tried)} forms tried, the "
                    f"last {last.form}: {last.reason} (every form and why: summary.json flown)")
        after = f", after {len(tried)} forms that failed (summary.json flown)" if tried else ""
        return (f"{self.id}: mission file certified, {self.form.describe(self.mission.holds_s)} "
                f"({len(self.mission.waypoints_m)} waypoints){after}")

    def summary(self) -> VehicleFlownSummary:
        c = self.certificate
        m = self.mission
        return VehicleFlownSummary(self.system_id, SETPOINTS, MissionFileSummary(
            certified=self.mission_file, model=c.model if c is not None else None, refused=self.refused,
            tolerance_m=self.tolerance_m, layer_m=self.layer_m,
            waypoints=None if m is None else int(len(m.waypoints_m)),
            min_clearance_m=None if c is None or not math.isfinite(c.min_clearance_m) else c.min_clearance_m,
            nearest_obstacle=None if c is None else c.binding,
            spatial_allowance_m=None if c is None else c.spatial_allowance_m,
            max_timing_error_s=None if c is None else c.max_timing_error_s,
            max_speed_mps=None if c is None else list(c.max_speed_mps),
            launch_s=None if c is None else c.launch_s, touchdown_s=None if c is None else c.touchdown_s,
            form=self.form.describe(m.holds_s if m is not None else None) if self.mission_file and self.form
            else None,
            attempts=self.attempts, holds_s=None if m is None else [float(h) for h in m.holds_s],
            flight_time_s=None if self.path is None else self.path.flight_time_s, decision=self.decision))


@dataclass(frozen=True)
class FlightPlan:
    """The fleet's flights: the autopilot model, the mission clock (``start_at`` is t = 0; the take-offs begin
    at ``launch_s``), every vehicle's flight, and the separation of the fleet as it would fly. ``messages``: one
    line per vehicle, its final mission-file decision."""

    model: AutopilotModel
    start_at: datetime
    launch_s: float
    vehicles: dict[str, VehicleFlight]
    separation: SeparationReport
    messages: tuple[str, ...] = field(default=())

    def start_of(self, vehicle_id: str) -> MissionStart:
        """A vehicle's mission clock: the common start, the fleet's launch, and its own climb (to its start
        altitude, on its mission file's layer) under the model."""
        f = self.vehicles[vehicle_id]
        climb = self.model.climb_time_s(f.start_z_m + f.layer_m - self.model.ground_z_m)
        return MissionStart(self.start_at, self.launch_s, climb)

    def items(self, vehicle_id: str, origin: Origin, firmware: Firmware = "px4") -> list[MissionItem]:
        """The certified mission file's items of a vehicle (none when its mission file is refused)."""
        f = self.vehicles[vehicle_id]
        if not f.mission_file or f.mission is None:
            return []
        return mission_items(f.mission, origin, acceptance_radius_m=self.model.acceptance_radius_m,
                             start=self.start_of(vehicle_id), firmware=firmware)

    def exports_json(self, vehicle_id: str) -> dict[str, Any]:
        """What a plan payload says about its exports (``exports`` of ``uavplan.Plan/1``)."""
        return {"start_at": _iso(self.start_at), "launch_s": self.launch_s, "model": self.model.to_dict(),
                **self.vehicles[vehicle_id].summary().to_json()}

    def summary(self) -> FlownSummary:
        sep = self.separation.min_margin_m
        return FlownSummary(model=self.model.to_dict(), setpoint_model=SETPOINTS, start_at=_iso(self.start_at),
                            launch_s=self.launch_s, min_separation_margin_m=sep if math.isfinite(sep) else None,
                            closest_pair=self.separation.closest, messages=self.messages,
                            vehicles={k: v.summary() for k, v in self.vehicles.items()})


def _iso(t: datetime) -> str:
    return t.isoformat().replace("+00:00", "Z")


def _layer_step(radii_m: list[float], margin_m: float, allowance_m: float) -> float:
    """Height of one altitude layer, m: the largest separation two vehicles need (their safety radii, the margin
    and twice the largest spatial allowance of a mission), rounded up to 0.5 m."""
    need = sum(sorted(radii_m)[-2:]) + margin_m + 2 * allowance_m
    return 0.5 * math.ceil(need / 0.5)


def _tolerance(clearance_m: float, separation_m: float) -> float:
    """The waypoint tolerance from a plan's certified margins (m): the polyline may use half of each."""
    room = min(clearance_m, 0.5 * separation_m) if math.isfinite(separation_m) else clearance_m
    return float(np.clip(0.5 * room if math.isfinite(room) else TOL_MAX_M, TOL_MIN_M, TOL_MAX_M))


def _merge(windows: list[tuple[float, float, float]]) -> tuple[tuple[float, float, float], ...]:
    """Overlapping (from, to, value) windows as one each, with the smaller value."""
    out: list[tuple[float, float, float]] = []
    for a, b, x in sorted(windows):
        if out and a <= out[-1][1]:
            pa, pb, px = out[-1]
            out[-1] = (pa, max(pb, b), min(px, x))
        else:
            out.append((a, b, x))
    return tuple(out)


@dataclass(frozen=True)
class _Vehicle:
    """What the search needs of one vehicle: its plan, its problem (own safety radius), the model and clock."""

    id: str
    system_id: int
    traj: Trajectory
    problem: MissionProblem
    model: AutopilotModel
    resolution: Resolution

    def build(self, form: Form) -> tuple[WaypointMission, Array]:
        """The mission of ``form`` and the plan's times at its waypoints (s)."""
        tight = form.tight

        def tol(t: Array) -> Array:
            out = np.full(t.shape, form.tolerance_m)
            for a, b, x in tight:
                out[(t >= a) & (t <= b)] = np.minimum(out[(t >= a) & (t <= b)], x)
            return out

        def sync(t: Array) -> NDArray[np.bool_]:
            m = np.zeros(t.shape, bool)
            for a, b, _ in tight:
                m |= (t >= a) & (t <= b)
            return m

        wp, times, yaw = plan_waypoints(self.traj, tol if tight else form.tolerance_m,
                                        synchronised=sync if tight else None)
        holds = np.zeros(len(wp))
        if form.hold is not None:
            j = 0 if form.hold[0] <= 0 else max(int(np.searchsorted(times, form.hold[0], "right")) - 1, 0)
            holds[j] = form.hold[1]
        v_max = self.problem.v_max_mps
        plan = self.plan_speeds(times)  # no leg faster than the plan there: a late mission does not rush
        wm = timed_mission(wp, times, yaw, v_max, self.model, speed_caps_mps=plan, holds_s=holds)
        if form.slow:
            caps = plan.copy()
            for a, b, share in form.slow:
                legs = (times[:-1] <= b) & (times[1:] >= a)
                caps = np.where(legs, np.minimum(caps, share * wm.speeds_mps), caps)
            wm = timed_mission(wp, times, yaw, v_max, self.model, speed_caps_mps=caps, holds_s=holds)
        if form.layer_m:
            wm = replace(wm, waypoints_m=wm.waypoints_m + np.array([0.0, 0.0, form.layer_m]))
        return wm, times

    def plan_speeds(self, times: Array) -> Array:
        """(K - 1,) the plan's largest speed between consecutive waypoint times (s), m/s (a 20 ms grid)."""
        t = np.linspace(0.0, self.traj.t_f, max(2, int(math.ceil(self.traj.t_f / 0.02)) + 1))
        speed = np.linalg.norm(self.traj.derivatives(t)[1, :, :3], axis=-1)
        i = np.clip(np.searchsorted(t, times, side="left"), 0, t.size - 1)
        return np.array([float(speed[i[k]:max(i[k + 1], i[k] + 1) + 1].max()) for k in range(len(times) - 1)])

    def fly(self, form: Form, launch_s: float | None) -> tuple[WaypointMission, Array, FlownPath]:
        """The mission of ``form``, the plan's times at its waypoints, its nominal flight from ``launch_s``."""
        wm, times = self.build(form)
        return wm, times, fly(wm, self.model, launch_s=launch_s)

    def too_long(self, path: FlownPath) -> str | None:
        """Why a form's flight is not worth certifying: it lasts more than LONGEST_FACTOR x the plan's t_f +
        LONGEST_EXTRA_S (a leg slowed to almost nothing), else None."""
        limit = LONGEST_FACTOR * self.traj.t_f + LONGEST_EXTRA_S
        if path.t_f - path.t0_s <= limit:
            return None
        return (f"the mission would fly {path.t_f - path.t0_s:.0f} s, more than {limit:.0f} s "
                f"({LONGEST_FACTOR:g} x the plan's t_f + {LONGEST_EXTRA_S:g} s)")

    def attempt(self, form: Form, launch_s: float | None,
                flown: tuple[WaypointMission, Array, FlownPath] | None = None
                ) -> tuple[WaypointMission, FlownPath, FlownCertificate, Array]:
        """The mission of ``form``, its nominal flight from ``launch_s`` (``flown``: already at hand, from
        :meth:`fly`) and that flight's certificate."""
        wm, times, path = self.fly(form, launch_s) if flown is None else flown
        shift = np.concatenate([[wm.holds_s[0]], np.cumsum(wm.holds_s)[:-1]])  # the holds delay what follows
        cert = certify_flown(path, self.problem, plan_times_s=times + shift, resolution=self.resolution,
                             vertical_speeds_mps=(self.model.takeoff_speed_mps, self.model.landing_speed_mps))
        if (why := self.too_long(path)) is not None:
            cert = replace(cert, ok=False, reasons=(why, *cert.reasons))
        return wm, path, cert, times

    def flight(self, form: Form, tolerance_m: float, attempts: list[MissionAttempt], launch_s: float | None,
               start_z_m: float, flown: tuple[WaypointMission, Array, FlownPath] | None = None
               ) -> tuple[VehicleFlight, FlownCertificate]:
        """Try ``form``: the VehicleFlight it gives (refused with its certificate's reason) and the certificate;
        the attempt is appended to ``attempts``."""
        wm, path, cert, times = self.attempt(form, launch_s, flown)
        why = None if cert.ok else f"{cert.reasons[0]} (model {cert.model})"
        attempts.append(MissionAttempt(form.describe(wm.holds_s), cert.ok, why))
        return VehicleFlight(self.id, self.system_id, tolerance_m, wm, path, cert, why, start_z_m, form.layer_m,
                             form, tuple(attempts), times), cert


def _failing_windows(cert: FlownCertificate, times: Array) -> list[tuple[float, float]]:
    """The plan-time windows (s) around the flown segments where ``cert`` fails: each failing leg with its
    neighbours (the excursions of its waypoints reach into them); the climb's and landing's end waypoints."""
    seg = np.asarray(cert.segment_margins_m)
    k = len(times)
    out = []
    for i in np.flatnonzero(seg < 0):  # segment i: the climb (0), mission leg i - 1, the landing (k)
        lo, hi = max(int(i) - 2, 0), min(int(i) + 1, k - 1)
        out.append((float(times[lo]), float(times[hi])))
    return out


def _alone(v: _Vehicle, tol: float, start_z_m: float) -> VehicleFlight:
    """A vehicle's mission certified on its own (obstacles, geofence, flight volume, speeds, turns): the first
    form the certificate accepts (module docstring, step 2), else refused naming every form tried."""
    attempts: list[MissionAttempt] = []
    base = Form(tol)
    flight, cert = v.flight(base, tol, attempts, None, start_z_m)
    if cert.ok:
        return flight
    assert flight.plan_times_s is not None
    windows = _failing_windows(cert, flight.plan_times_s)
    form, tried = base, {base}
    for share in DENSER:
        t = max(share * tol, TOL_MIN_M) if share > 0 else TOL_TIGHT_M
        if t >= tol and share > 0:
            continue
        form = replace(base, tight=_merge([(a, b, t) for a, b in windows]))
        if form in tried:
            continue
        tried.add(form)
        flight, cert = v.flight(form, tol, attempts, None, start_z_m)
        if cert.ok:
            return flight
        assert flight.plan_times_s is not None
        windows += _failing_windows(cert, flight.plan_times_s)
    for share in SLOWER:  # from a little before each window: a slow-down takes a few legs
        slow = replace(form, slow=_merge([(max(a - SLOW_LEAD_S, 0.0), b, share) for a, b in windows]))
        flight, cert = v.flight(slow, tol, attempts, None, start_z_m)
        if cert.ok:
            return flight
    return replace(flight, refused=_refusal(attempts))


def _refusal(attempts: list[MissionAttempt] | tuple[MissionAttempt, ...]) -> str:
    tried = "; ".join(f"{a.form}: {a.reason}" for a in attempts if not a.certified)
    return f"mission file refused (fly its setpoint stream): tried {tried}"


def flights_of(mission: Mission, site: Site, tasks: list[VehicleTask], result: FleetResult, start_at: datetime,
               model: AutopilotModel | None = None) -> FlightPlan:
    """Every certified vehicle's mission and flight under ``model`` (default: the mission's
    ``outputs.autopilot``), searched for, certified one by one and as a fleet (see the module docstring)."""
    model = mission.outputs.autopilot.model() if model is None else model
    res = site.resolution
    ids = mission.system_ids()
    margin = mission.deconfliction.separation_margin_m
    rank = {t.id: r for r, t in enumerate(sorted(tasks, key=lambda s: (-s.priority, s.index)))}
    plans = {t.id: result.plans[t.id] for t in tasks}
    fleet_sep = result.min_separation_m
    vehicles: dict[str, _Vehicle] = {}
    flights: dict[str, VehicleFlight] = {}
    for task in tasks:  # 1. each vehicle on its own
        plan = plans[task.id]
        traj = plan.trajectory
        radius = mission.vehicle(task.id).safety_radius_m
        if traj is None or not plan.certified or plan.certificate is None:
            flights[task.id] = VehicleFlight(task.id, ids[task.id], math.nan, None, None, None, "no certified plan",
                                             task.problem.start[2])
            continue
        # the plan's margins beyond the vehicle's own safety radius (it was planned with the allowance added)
        clear = plan.certificate.min_clearance_m + (task.problem.safety_radius_m - radius)
        tol = _tolerance(clear - model.mission_tracking_allowance_m, fleet_sep)
        v = _Vehicle(task.id, ids[task.id], traj, replace(task.attached(site, []), safety_radius_m=radius), model,
                     res)
        vehicles[task.id] = v
        flights[task.id] = _alone(v, tol, task.problem.start[2])
    # 2. one launch for the fleet: time for the highest climb, two layers above its start included
    allowance = max((f.path.spatial_allowance_m for f in flights.values() if f.path is not None and f.mission_file),
                    default=model.mission_tracking_allowance_m)
    layer = _layer_step([mission.vehicle(t.id).safety_radius_m for t in tasks], margin, allowance)
    climbs = [model.climb_time_s(t.problem.start[2] + max(LAYERS) * layer - model.ground_z_m) for t in tasks]
    launch_s = -float(math.ceil(max(climbs, default=0.0) + model.settle_s))
    for vid, f in flights.items():  # the same missions on the fleet's launch (a longer wait at the start)
        if f.mission is not None and f.certificate is not None:
            path = fly(f.mission, model, launch_s=launch_s)
            flights[vid] = replace(f, path=path, certificate=replace(f.certificate, launch_s=path.t0_s,
                                                                     touchdown_s=path.t_f))
    # 3. the fleet as it would fly
    fleet = _Fleet(mission, tasks, plans, vehicles, flights, model, res, launch_s, layer, margin)
    report = fleet.deconflict(rank)
    messages = tuple(fleet.flights[t.id].decision for t in tasks)
    return FlightPlan(model, start_at, launch_s, dict(fleet.flights), report, messages)


@dataclass
class _Fleet:
    """The fleet's flights while conflicts are mended (module docstring, step 3)."""

    mission: Mission
    tasks: list[VehicleTask]
    plans: dict[str, Any]
    vehicles: dict[str, _Vehicle]
    flights: dict[str, VehicleFlight]
    model: AutopilotModel
    resolution: Resolution
    launch_s: float
    layer_m: float
    margin_m: float
    _pairs: dict[tuple[str, str], tuple[Flight, Flight, float, float]] = field(default_factory=dict)
    """Pairs measured with the allowance where each vehicle is (:func:`_pair_margin`), with the two flights."""

    def flight_of(self, f: VehicleFlight) -> Flight:
        """The vehicle as it would fly: its mission file's nominal flight where exported, else its setpoint
        stream (the plan, hovering at the start before t = 0 and at the goal after t_f)."""
        radius = self.mission.vehicle(f.id).safety_radius_m
        if f.mission_file and f.path is not None:
            return Flight(f.id, f.path, radius, f.path.spatial_allowance_m, f.path.timing_allowance_s)
        return Flight(f.id, self.plans[f.id].trajectory, radius, self.model.tracking_allowance_m, 0.0)

    def fleet(self) -> list[Flight]:
        return [self.flight_of(self.flights[t.id]) for t in self.tasks if self.plans[t.id].trajectory is not None]

    def separation(self, kept: FlownSeparation) -> SeparationReport:
        """The fleet's separation as flown, from ``kept`` (each flight with its largest allowance, kept up to
        date as flights change); a pair that falls short there is measured again with the allowance where each
        vehicle is at each instant (:func:`_pair_margin`: a mission's allowance is small mid-leg, large near its
        stops and sharp turns). The pairs that keep their separation under the largest allowances keep it under
        these too, so only the short pairs are measured again; the smallest margin reported is the least of
        theirs and the others' (under the largest allowances: a lower bound of those pairs' figures)."""
        report = kept.report()
        if not report.conflicts:
            return report
        flights, horizon = kept.flights, kept.t1_s
        best, closest, conflicts = math.inf, report.closest, []
        short = {(c.i, c.j) for c in report.conflicts}
        for (i, j), d in kept.minima.items():  # the pairs that keep their separation, as measured
            m = d - float(kept.need[i, j])
            if (i, j) not in short and m < best:
                best, closest = m, (flights[i].id, flights[j].id)
        for c in report.conflicts:
            a, b = flights[c.i], flights[c.j]
            known = self._pairs.get((a.id, b.id))
            if known is not None and known[0] is a and known[1] is b and known[2] == horizon:
                m = known[3]  # neither flight changed since it was measured
            else:
                m = _pair_margin(a, b, self.margin_m, self.resolution, self.launch_s, horizon)
                self._pairs[(a.id, b.id)] = (a, b, horizon, m)
            if m < best:
                best, closest = m, (flights[c.i].id, flights[c.j].id)
            if m < 0:
                conflicts.append(Conflict(c.i, c.j, m))
        return SeparationReport(best, closest, tuple(conflicts))

    def deconflict(self, rank: dict[str, int]) -> SeparationReport:
        mends: dict[str, int] = {}
        flying = [t.id for t in self.tasks if self.plans[t.id].trajectory is not None]
        fleet = self.fleet()
        horizon = max(f.motion.t_f for f in fleet) if fleet else 0.0
        # measured once, then again only for the pairs of a vehicle whose flight changes
        kept = FlownSeparation(fleet, self.margin_m, self.resolution, t0_s=self.launch_s, t1_s=horizon)
        while True:
            fleet = kept.flights
            report = self.separation(kept)
            movable = [c for c in report.conflicts
                       if self.flights[fleet[c.i].id].mission_file or self.flights[fleet[c.j].id].mission_file]
            if not movable:
                return report
            c = min(movable, key=lambda c: c.shortfall_m)
            a, b = fleet[c.i], fleet[c.j]
            pick = [x for x in (a.id, b.id) if self.flights[x].mission_file]
            loser = max(pick, key=rank.__getitem__)
            other = b if loser == a.id else a
            mends[loser] = mends.get(loser, 0) + 1
            before = {x: self.flights[x].path for x in (a.id, b.id)}
            if mends[loser] <= MENDS_PER_VEHICLE and self.mend(loser, other, c.shortfall_m, kept):
                for x, path in before.items():
                    if self.flights[x].path is not path:  # this vehicle flies another mission now
                        kept.update(flying.index(x), self.flight_of(self.flights[x]))
                continue
            f = self.flights[loser]
            why = (f"comes {-c.shortfall_m:.2f} m closer to {other.id!r} than the {self.margin_m:g} m margin "
                   f"allows")
            attempts = f.attempts if mends[loser] <= MENDS_PER_VEHICLE else (
                *f.attempts, MissionAttempt(f"{MENDS_PER_VEHICLE} conflicts mended already", False, why))
            self.flights[loser] = replace(f, refused=_refusal(attempts), attempts=tuple(attempts))
            kept.update(flying.index(loser), self.flight_of(self.flights[loser]))  # its setpoint stream now

    def candidates(self, f: VehicleFlight, t_c: float, *, timing_only: bool = False) -> list[Form]:
        """Forms of a vehicle's mission that may mend a conflict at mission time t_c, in order of cost (module
        docstring, step 3); with ``timing_only`` only the denser waypoints (the plan's timing kept)."""
        assert f.form is not None and f.path is not None and f.plan_times_s is not None and f.mission is not None
        form = f.form
        out: list[Form] = []
        for share in DENSER:
            t = max(share * form.tolerance_m, TOL_MIN_M) if share > 0 else TOL_TIGHT_M
            out.append(replace(form, tight=_merge([*form.tight, (max(t_c - CONFLICT_WINDOW_S, 0.0),
                                                                 t_c + CONFLICT_WINDOW_S, t)])))
        if timing_only:
            return out
        arrival = float(f.path.waypoint_times_s[-1])
        if t_c >= arrival - 1.0:  # at its goal or landing: hover there (as its plan does) until the other passes
            out += [replace(form, hold=(float(f.plan_times_s[-1]), h)) for h in GOAL_HOLDS_S]
        before = np.flatnonzero(f.path.waypoint_times_s[:-1] <= t_c - 1.0)
        if before.size and before[-1] > 0:
            at = float(f.plan_times_s[before[-1]])
            out += [replace(form, hold=(at, h)) for h in HOLDS_S]
        out += [replace(form, hold=(0.0, h)) for h in DELAYS_S]
        base = f.mission.waypoints_m[:, 2] - f.layer_m
        floor = min(float(base.min()), self.model.ground_z_m + MIN_LAYER_HEIGHT_M)
        out += [replace(form, layer_m=k * self.layer_m) for k in LAYERS if base.min() + k * self.layer_m >= floor]
        return out

    def mend(self, loser: str, other: Flight, shortfall_m: float, kept: FlownSeparation) -> bool:
        """Mend a conflict between ``loser`` (which has a mission file) and ``other`` at its instant: denser
        waypoints for the loser, then for the other (if it has a mission file: its timing may be what drifted),
        then holds (the loser's first), then altitude layers (the loser's first). The first form certified on
        its own that keeps every separation replaces that vehicle's flight. Every form tried is recorded on its
        vehicle's flight."""
        fleet = kept.flights
        index = {x.id: k for k, x in enumerate(fleet)}
        mine = fleet[index[loser]]
        t_c = _closest_instant(mine, other, self.launch_s)
        what = (f"comes {-shortfall_m:.2f} m closer to {{}} than the {self.margin_m:g} m margin allows at "
                f"t = {t_c:.1f} s")
        both = [loser, other.id] if self.flights[other.id].mission_file else [loser]
        forms = {x: self.candidates(self.flights[x], t_c) for x in both}
        plan = [(x, f) for x in both for f in forms[x][:len(DENSER)]]  # both keep their plans' timing
        plan += [(x, f) for x in both for f in forms[x][len(DENSER):] if f.hold is not None]  # then wait
        plan += [(x, f) for x in both for f in forms[x][len(DENSER):] if f.layer_m != forms[x][0].layer_m]
        attempts: dict[str, list[MissionAttempt]] = {}
        tried: dict[str, set[Form | None]] = {}
        for vid, form in plan:
            f = self.flights[vid]
            if vid not in attempts:  # the conflict, as the first line of this vehicle's mending
                attempts[vid] = [*f.attempts, MissionAttempt(
                    f.form.describe(f.mission.holds_s) if f.form and f.mission is not None else "as before", False,
                    what.format(repr(other.id if vid == loser else loser)))]
                tried[vid] = {f.form}
            if form in tried[vid]:
                continue
            tried[vid].add(form)
            # the pair in conflict first (a form that does not part them is not certified at all), then the
            # form's own certificate, then every other vehicle
            v, partner = self.vehicles[vid], other if vid == loser else mine
            flown = v.fly(form, self.launch_s)
            path = flown[2]
            if (why := v.too_long(path)) is not None:
                attempts[vid].append(MissionAttempt(form.describe(flown[0].holds_s), False, why))
                continue
            quick = Flight(vid, path, self.mission.vehicle(vid).safety_radius_m, path.spatial_allowance_m,
                           path.timing_allowance_s)
            m = _pair_margin(quick, partner, self.margin_m, self.resolution, self.launch_s,
                             max(path.t_f, partner.motion.t_f))
            if m < 0:
                attempts[vid].append(MissionAttempt(form.describe(flown[0].holds_s), False,
                                                    f"comes {-m:.2f} m closer to {partner.id!r} than the "
                                                    f"{self.margin_m:g} m margin allows"))
                continue
            trial, cert = v.flight(form, f.tolerance_m, attempts[vid], self.launch_s, f.start_z_m, flown)
            if not cert.ok:
                continue
            flight = self.flight_of(trial)
            worst = None
            near = kept.margins_with(index[vid], flight)  # the others within the pad under the largest allowances
            others = [x for x in fleet if x.id != vid] if near is None else [
                fleet[j] for j, m in near.items() if m < 0]  # the rest keep their separation under any allowance
            for o in others:
                if o.id == partner.id:
                    continue  # measured above
                horizon = max(flight.motion.t_f, o.motion.t_f)
                m = _pair_margin(flight, o, self.margin_m, self.resolution, self.launch_s, horizon)
                if m < 0:
                    worst = (o.id, m)
                    break  # this form fails: the next one
            if worst is None:
                self.flights[vid] = replace(trial, attempts=tuple(attempts[vid]))
                for x, recorded in attempts.items():
                    if x != vid:
                        self.flights[x] = replace(self.flights[x], attempts=tuple(recorded))
                return True
            attempts[vid][-1] = replace(attempts[vid][-1], certified=False,
                                        reason=f"comes {-worst[1]:.2f} m closer to {worst[0]!r} than the "
                                               f"{self.margin_m:g} m margin allows")
        for x, recorded in attempts.items():
            self.flights[x] = replace(self.flights[x], attempts=tuple(recorded))
        return False


def _closest_instant(a: Flight, b: Flight, t0_s: float, step_s: float = 0.05) -> float:
    """The mission time (s) at which two flights come closest (no time shift), on a ``step_s`` grid."""
    t1 = max(a.motion.t_f, b.motion.t_f)
    ts = np.arange(t0_s, t1 + step_s, step_s)
    d = np.linalg.norm(a.motion.positions(ts) - b.motion.positions(ts), axis=-1)
    return float(ts[int(np.argmin(d))])


def _allowances(f: Flight, t_s: Array) -> Array:
    """How far (m) the vehicle of ``f`` may stray from its motion at mission times t_s: a mission's allowance
    where its nominal flight is then (:meth:`uavplan.autopilot.FlownPath.allowance_at`), a stream's constant."""
    motion = f.motion
    if isinstance(motion, FlownPath):
        return motion.allowance_at(t_s)
    return np.full(t_s.shape, f.allowance_m)


def _pair_margin(a: Flight, b: Flight, margin_m: float, resolution: Resolution, t0_s: float, t1_s: float, *,
                 compiled: bool = True) -> float:
    """The smallest centre distance of two flights minus what they must keep (their safety radii, the margin and
    each one's allowance where it is then), over [t0_s, t1_s] and every relative time shift within the sum of
    their timing windows, on the separation grid of ``resolution`` (as
    :func:`uavplan.fleet.separation.flown_separation` samples it, with allowances that vary along each flight).
    What the separation module reports per pair is its smallest margin under each flight's largest allowance;
    this is the figure for one pair that falls short there, computed from its two flights."""
    probe = np.linspace(t0_s, t1_s, 800)
    speeds = [float(np.max(np.linalg.norm(f.motion.derivatives(probe)[1, :, :3], axis=-1))) for f in (a, b)]
    dt = resolution.separation_dt_s(min(a.radius_m, b.radius_m), max(speeds))
    k_max = int(math.ceil((a.window_s + b.window_s) / dt))
    n = int(math.ceil((t1_s - t0_s) / dt)) + 1
    ts = t0_s + dt * np.arange(-k_max, n + k_max)
    pa, pb = a.motion.positions(ts), b.motion.positions(ts)
    aa, ab = _allowances(a, ts), _allowances(b, ts)
    need = a.radius_m + b.radius_m + margin_m
    core = slice(k_max, k_max + n)
    gap = np.linalg.norm(pa[core] - pb[core], axis=-1) - aa[core]
    best = float(np.min(gap - ab[core]))  # no shift: an upper bound of the smallest margin (+ need)
    # a shift moves b by at most its speed times the shift, and its allowance is at most its largest: only the
    # instants whose bound can beat the unshifted figure need every shift
    idx = np.flatnonzero(gap - speeds[1] * k_max * dt * 1.01 - float(ab.max()) <= best)
    return _shifted_gap_min(pa, pb, aa, ab, idx, k_max, best, compiled=compiled) - need


def _shifted_gap_min(pa: Array, pb: Array, aa: Array, ab: Array, idx: NDArray[np.intp], k_max: int, best: float,
                     *, compiled: bool = True) -> float:
    """The smallest |pa[i] - pb[i + k]| - aa[i] - ab[i + k] over the core samples i of ``idx`` (offset by k_max in
    the arrays) and every shift |k| <= k_max, and ``best``: compiled (:func:`uavplan.kernels.shifted_gap_min`),
    or this loop over the shifts (the reference)."""
    from uavplan import kernels

    if compiled and kernels.AVAILABLE:
        return float(kernels.shifted_gap_min(pa, pb, aa, ab, idx.astype(np.intp), int(k_max), float(best)))
    for k in range(-k_max, k_max + 1):
        if idx.size == 0:
            break
        j = idx + k_max + k
        d = np.linalg.norm(pa[idx + k_max] - pb[j], axis=-1) - aa[idx + k_max] - ab[j]
        best = min(best, float(d.min()))
    return best
