"""What the fleet flies, certified: each vehicle's waypoint mission under the autopilot model
(:mod:`uavplan.autopilot`) and its setpoint stream, on one mission clock.

For every certified plan:

1. The plan is reduced to waypoints (Douglas-Peucker) with a tolerance that follows from its certified margins:
   half the fleet's separation margin and its own clearance margin, within [TOL_MIN_M, TOL_MAX_M]; the legs get
   the speeds that pass each waypoint at the plan's time (:func:`uavplan.autopilot.timed_mission`).
2. Its nominal flight is certified (:func:`uavplan.autopilot.certify_flown`) with the site's checks (exact FCL
   clearance, geofence) at the site's resolution, the safety radius inflated by the spatial allowance. If it
   fails, the tolerance is halved (down to TOL_MIN_M); still failing, the mission file is refused.
3. The fleet is certified as it would fly: mission files where exported, setpoint streams otherwise
   (:func:`uavplan.fleet.separation.flown_separation`, each vehicle within its spatial and timing allowance).
   While a pair conflicts, the lower-ranked vehicle with a mission file is separated in space: its route (same
   waypoints, same timing) moves to an altitude layer above or below (LAYERS) if that flight is certified
   too; if no layer is, its mission file is refused (named with the pair); its setpoint stream stays
   available.

Setpoint streams are the certified plans themselves: planned with the safety radius plus the tracking allowance
(:func:`uavplan.fleet.pipeline.vehicle_tasks`), so the plan's certificate covers them as flown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from datetime import datetime
from typing import Any

import numpy as np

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
from uavplan.waypoints import plan_waypoints

from .deconflict import FleetResult
from .mission import Mission
from .separation import Flight, FlownSeparation, SeparationReport
from .site import Site
from .summary import FlownSummary, MissionFileSummary, VehicleFlownSummary
from .task import VehicleTask

TOL_MIN_M, TOL_MAX_M = 0.02, 0.5
"""Range of the waypoint tolerance, m: below 2 cm the waypoints stop being a simplification; above 0.5 m the
legs' timing drifts from the plan's between waypoints."""
SETPOINTS = "setpoint-stream/1"
"""Name of the model the setpoint streams are certified under: the plan itself, planned with the safety radius
plus the tracking allowance, followed on the mission clock."""


@dataclass(frozen=True)
class VehicleFlight:
    """One vehicle's exports as flown: its mission (if any), the nominal flight and its certificate, and why
    the mission file is refused (None when it is exported)."""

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

    @property
    def mission_file(self) -> bool:
        """The mission file is certified and exported."""
        return self.refused is None and self.mission is not None

    def summary(self) -> VehicleFlownSummary:
        c = self.certificate
        return VehicleFlownSummary(self.system_id, SETPOINTS, MissionFileSummary(
            certified=self.mission_file, model=c.model if c is not None else None, refused=self.refused,
            tolerance_m=self.tolerance_m, layer_m=self.layer_m,
            waypoints=None if self.mission is None else int(len(self.mission.waypoints_m)),
            min_clearance_m=None if c is None or not math.isfinite(c.min_clearance_m) else c.min_clearance_m,
            nearest_obstacle=None if c is None else c.binding,
            spatial_allowance_m=None if c is None else c.spatial_allowance_m,
            max_timing_error_s=None if c is None else c.max_timing_error_s,
            max_speed_mps=None if c is None else list(c.max_speed_mps),
            launch_s=None if c is None else c.launch_s, touchdown_s=None if c is None else c.touchdown_s))


@dataclass(frozen=True)
class FlightPlan:
    """The fleet's flights: the autopilot model, the mission clock (``start_at`` is t = 0; the take-offs begin
    at ``launch_s``), every vehicle's flight, and the separation of the fleet as it would fly."""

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


LAYERS = (1, -1, 2, -2)
"""Altitude layers a mission file may move to, in steps of :func:`_layer_step`, in this order."""
MIN_LAYER_HEIGHT_M = 2.0
"""A layer below the plan's altitude keeps every waypoint at least this high above the ground (or at the plan's
own lowest altitude, if that is lower)."""


def _layer_step(mission: Mission, tasks: list[VehicleTask], model: AutopilotModel) -> float:
    """Height of one altitude layer, m: the largest separation two vehicles need under the model (their safety
    radii, the margin and twice the spatial allowance), rounded up to 0.5 m."""
    radii = sorted(mission.vehicle(t.id).safety_radius_m for t in tasks)[-2:]
    need = sum(radii) + mission.deconfliction.separation_margin_m + 2 * (model.mission_tracking_allowance_m
                                                                      + model.acceptance_radius_m)
    return 0.5 * math.ceil(need / 0.5)


def _tolerance(clearance_m: float, separation_m: float) -> float:
    """The waypoint tolerance from a plan's certified margins (m): the polyline may use half of each."""
    room = min(clearance_m, 0.5 * separation_m) if math.isfinite(separation_m) else clearance_m
    return float(np.clip(0.5 * room if math.isfinite(room) else TOL_MAX_M, TOL_MIN_M, TOL_MAX_M))


def flights_of(mission: Mission, site: Site, tasks: list[VehicleTask], result: FleetResult, start_at: datetime,
               model: AutopilotModel | None = None) -> FlightPlan:
    """Every certified vehicle's mission and flight under ``model`` (default: the mission's
    ``outputs.autopilot``), certified one by one and as a fleet (see the module docstring)."""
    model = mission.outputs.autopilot.model() if model is None else model
    res = site.resolution
    ids = mission.system_ids()
    rank = {t.id: r for r, t in enumerate(sorted(tasks, key=lambda s: (-s.priority, s.index)))}
    plans = {t.id: result.plans[t.id] for t in tasks}
    layer = _layer_step(mission, tasks, model)
    # one launch for the fleet: time for the highest climb, a layer of LAYERS above its start included
    climbs = [model.climb_time_s(t.problem.start[2] + max(LAYERS) * layer - model.ground_z_m) for t in tasks]
    launch_s = -float(math.ceil(max(climbs, default=0.0) + model.settle_s))
    fleet_sep = result.min_separation_m
    flights: dict[str, VehicleFlight] = {}
    for task in tasks:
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
        problem = replace(task.attached(site, []), safety_radius_m=radius)
        while True:
            wp, times, yaw = plan_waypoints(traj, tol)
            wm = timed_mission(wp, times, yaw, problem.v_max_mps, model)
            path = fly(wm, model, launch_s=launch_s)
            cert = certify_flown(path, problem, plan_times_s=times, resolution=res,
                                 vertical_speeds_mps=(model.takeoff_speed_mps, model.landing_speed_mps))
            if cert.ok or tol <= TOL_MIN_M:
                break
            tol = max(0.5 * tol, TOL_MIN_M)
        why = None if cert.ok else f"mission file refused: {cert.reasons[0]} (model {cert.model})"
        flights[task.id] = VehicleFlight(task.id, ids[task.id], tol, wm, path, cert, why, task.problem.start[2])
    messages: list[str] = []
    tries: dict[str, set[float]] = {}
    flying = [t.id for t in tasks if plans[t.id].trajectory is not None]

    def flight(vid: str) -> Flight:
        return _flight(flights[vid], plans[vid].trajectory, mission.vehicle(vid).safety_radius_m, model)

    fleet = [flight(v) for v in flying]
    horizon = max(f.motion.t_f for f in fleet) if fleet else 0.0
    # the fleet's separation as flown, measured once and then again only for the pairs of a vehicle that changes
    kept = FlownSeparation(fleet, mission.deconfliction.separation_margin_m, res, t0_s=launch_s, t1_s=horizon)
    report = kept.report()
    while True:
        fleet = kept.flights
        movable = [c for c in report.conflicts
                   if flights[fleet[c.i].id].mission_file or flights[fleet[c.j].id].mission_file]
        if not movable:
            break
        c = min(movable, key=lambda c: c.shortfall_m)
        a, b = fleet[c.i].id, fleet[c.j].id
        pick = [v for v in (a, b) if flights[v].mission_file]
        loser = max(pick, key=rank.__getitem__)
        other = b if loser == a else a
        tried = tries.setdefault(loser, set())
        moved = None
        for k in LAYERS:  # separate in space first: the same route and timing on another altitude layer
            dz = k * layer
            if dz in tried:
                continue
            tried.add(dz)
            f = flights[loser]
            if f.mission is None:
                break
            base = f.mission.waypoints_m - np.array([0.0, 0.0, f.layer_m])  # the plan's own altitude
            if base[:, 2].min() + dz < min(base[:, 2].min(), model.ground_z_m + MIN_LAYER_HEIGHT_M):
                continue  # not down to the ground
            wm = replace(f.mission, waypoints_m=base + np.array([0.0, 0.0, dz]))
            path = fly(wm, model, launch_s=launch_s)
            problem = replace(tasks[[t.id for t in tasks].index(loser)].attached(site, []),
                              safety_radius_m=mission.vehicle(loser).safety_radius_m)
            cert = certify_flown(path, problem, plan_times_s=f.path.waypoint_times_s if f.path else None,
                                 resolution=res,
                                 vertical_speeds_mps=(model.takeoff_speed_mps, model.landing_speed_mps))
            if cert.ok:
                moved = replace(f, mission=wm, path=path, certificate=cert, layer_m=dz)
                break
        if moved is not None:
            flights[loser] = moved
            report = kept.update(flying.index(loser), flight(loser))
            where = "above" if moved.layer_m > 0 else "below"
            messages.append(f"{loser}: mission file flown {abs(moved.layer_m):g} m {where} the plan's altitude, clear "
                            f"of {other!r} (which it would otherwise come {-c.shortfall_m:.2f} m too close to)")
            continue
        why = (f"mission file refused: flown as a waypoint mission it comes {-c.shortfall_m:.2f} m closer to "
               f"{other!r} than the {mission.deconfliction.separation_margin_m:g} m margin allows, on every "
               f"altitude layer tried (model {model.name}, timing allowance {model.timing_allowance_s:g} s); fly "
               f"its setpoint stream")
        flights[loser] = replace(flights[loser], refused=why)
        report = kept.update(flying.index(loser), flight(loser))
        messages.append(f"{loser} and {other}: {why}")
    return FlightPlan(model, start_at, launch_s, flights, report, tuple(messages))


def _flight(f: VehicleFlight, traj: Any, radius_m: float, model: AutopilotModel) -> Flight:
    """The vehicle as it would fly: its mission file's nominal flight where exported, else its setpoint stream
    (the plan, hovering at the start before t = 0 and at the goal after t_f)."""
    if f.mission_file and f.path is not None:
        return Flight(f.id, f.path, radius_m, f.path.spatial_allowance_m, f.path.timing_allowance_s)
    return Flight(f.id, traj, radius_m, model.tracking_allowance_m, 0.0)
