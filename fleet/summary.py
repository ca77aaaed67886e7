"""The fleet summary: one typed record of a planning run, built once (:meth:`uavplan.fleet.run.FleetRun.summary`),
that every output reads (the console table, ``summary.json``, the archive's ``/fleet/summary`` and objectives
channels, the Zenoh plan payloads and fleet message, and the planner service's reply)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from uavplan.aging import Damage
from uavplan.checks import CLEARANCE
from uavplan.io.atomic import finite
from uavplan.problem import OBJECTIVE_SPECS

from .task import VehiclePlan


def aging_increment(plan: VehiclePlan) -> dict[str, Any] | None:
    """The exact aging figures of a certified plan (damage per component, cycles, energy), or None."""
    a = None if plan.certificate is None else plan.certificate.aging
    return None if a is None or not plan.certified else a.to_dict()


@dataclass(frozen=True)
class VehicleSummary:
    """One vehicle's row: objectives of the selected plan, its exact clearance and aging, how it was found."""

    id: str
    certified: bool
    message: str
    objectives: dict[str, float | None]
    """Each objective of :data:`uavplan.problem.OBJECTIVE_SPECS` by its key (``length_m``, ``t_f_s``, ...): the
    certificate's exact figure where the swarm's is a surrogate (f5: rainflow on the dense grid), and the
    surrogate beside it as ``<key>_surrogate``."""
    min_clearance_m: float | None
    nearest_obstacle: str | None
    plan_time_s: float
    evaluations: int
    round: int
    attempts: int
    attempt_log: tuple[dict[str, Any], ...]
    """Every planning attempt (settings, status, message, evaluations): see :data:`uavplan.fleet.task.ESCALATION`."""
    serial: str
    tau_max_nm: float
    aging_increment: dict[str, Any] | None
    aging_before: dict[str, float]
    aging_after: dict[str, float] | None

    @classmethod
    def of(cls, plan: VehiclePlan, *, serial: str, tau_max_nm: float, wear: Damage) -> VehicleSummary:
        o = plan.objectives
        clear = None if plan.certificate is None else plan.certificate.check(CLEARANCE)
        exact = {} if plan.certificate is None else plan.certificate.exact_objectives()
        figures: dict[str, float | None] = {}
        for spec in OBJECTIVE_SPECS:
            if spec.surrogate:
                figures[spec.key] = exact.get(spec.name)
                figures[f"{spec.key}_surrogate"] = o.get(spec.name)
            else:
                figures[spec.key] = o.get(spec.name)
        inc = aging_increment(plan)
        after = None if inc is None else (wear + Damage.from_dict(inc["damage"])).to_dict()
        return cls(id=plan.vehicle_id, certified=plan.certified, message=plan.message, objectives=figures,
                   min_clearance_m=None if clear is None else clear.margin_m,
                   nearest_obstacle=None if clear is None else clear.binding, plan_time_s=plan.plan_time_s,
                   evaluations=plan.evaluations, round=plan.round, attempts=plan.attempts,
                   attempt_log=tuple(asdict(a) for a in plan.attempt_log), serial=serial,
                   tau_max_nm=tau_max_nm, aging_increment=inc, aging_before=wear.to_dict(), aging_after=after)

    def figure(self, key: str) -> float | None:
        """An objective's figure by its key (``length_m``, ``t_f_s``, ``aging`` ...)."""
        return self.objectives.get(key)

    def to_json(self) -> dict[str, Any]:
        """The row as JSON: the objectives by key at the top level, beside the other fields."""
        row = asdict(self)
        figures = row.pop("objectives")
        out: dict[str, Any] = finite({"id": row.pop("id"), "certified": row.pop("certified"),
                                      "message": row.pop("message"), **figures, **row})
        return out


@dataclass(frozen=True)
class MissionAttempt:
    """One form of a vehicle's mission file that the search of :func:`uavplan.fleet.flights.flights_of` tried:
    what it was (``form``: e.g. "as reduced (tolerance 0.21 m)", "denser waypoints at 12.0-19.5 s (tolerance
    0.05 m)", "legs at 12.0-19.5 s at 60 % speed", "hold 4 s at waypoint 6", "NAV_DELAY 3 s", "altitude layer
    +3 m"), whether the as-flown certificate accepted it, and why not."""

    form: str
    certified: bool
    reason: str | None = None


@dataclass(frozen=True)
class MissionFileSummary:
    """A vehicle's mission file as flown: certified and exported, or refused with why; its certificate's figures
    (None where there is no certificate); the form exported and every form tried, in order."""

    certified: bool
    model: str | None
    refused: str | None
    tolerance_m: float
    layer_m: float
    waypoints: int | None
    min_clearance_m: float | None
    nearest_obstacle: str | None
    spatial_allowance_m: float | None
    max_timing_error_s: float | None
    max_speed_mps: list[float] | None
    launch_s: float | None
    touchdown_s: float | None
    form: str | None = None
    """The form exported (None when refused)."""
    attempts: tuple[MissionAttempt, ...] = ()
    """Every form tried, in the order of the search, the exported one last."""
    holds_s: list[float] | None = None
    """The hold at each waypoint, s (the first: NAV_DELAY beyond the common start)."""
    flight_time_s: float | None = None
    """The nominal flight from the mission start to the arrival at the goal, s (holds included)."""
    decision: str = ""
    """The vehicle's mission-file decision in one line (the console prints it)."""


@dataclass(frozen=True)
class VehicleFlownSummary:
    """One vehicle's exports as flown: its MAVLink system id, the setpoint stream's model (always certified: it
    is the plan) and the mission file."""

    system_id: int
    setpoint_model: str
    mission_file: MissionFileSummary

    def to_json(self) -> dict[str, Any]:
        return {"system_id": self.system_id, "setpoints": {"certified": True, "model": self.setpoint_model},
                "mission_file": asdict(self.mission_file)}


@dataclass(frozen=True)
class FlownSummary:
    """The exports as flown: the autopilot model, the mission clock, every vehicle's exports and the fleet's
    separation as flown (:meth:`uavplan.fleet.flights.FlightPlan.summary`)."""

    model: dict[str, Any]
    setpoint_model: str
    start_at: str
    """The mission clock's t = 0, ISO 8601 UTC."""
    launch_s: float
    min_separation_margin_m: float | None
    closest_pair: tuple[str, str] | None
    messages: tuple[str, ...]
    vehicles: dict[str, VehicleFlownSummary]

    @property
    def mission_files(self) -> int:
        """How many vehicles have a certified mission file."""
        return sum(v.mission_file.certified for v in self.vehicles.values())

    def to_json(self) -> dict[str, Any]:
        return {"model": self.model, "setpoint_model": self.setpoint_model, "start_at": self.start_at,
                "launch_s": self.launch_s, "min_separation_margin_m": self.min_separation_margin_m,
                "closest_pair": list(self.closest_pair) if self.closest_pair else None,
                "messages": list(self.messages), "vehicles": {k: v.to_json() for k, v in self.vehicles.items()}}


@dataclass(frozen=True)
class FleetSummary:
    """A fleet planning run at a glance: success, separation, deconfliction, timings, and a row per vehicle."""

    site: str
    run_id: str
    success: bool
    seed: int
    workers: int
    min_separation_margin_m: float
    closest_pair: tuple[str, str] | None
    conflicts_resolved: int
    deconfliction_rounds: int
    timings_s: dict[str, float]
    triangles: int
    messages: tuple[str, ...]
    vehicles: tuple[VehicleSummary, ...]
    execution: dict[str, Any] | None = field(default=None)
    flown: FlownSummary | None = field(default=None)
    """The exports as flown: the autopilot model, the mission clock, per vehicle whether its setpoint stream
    and mission file are certified (and under which model) or why the mission file is refused, and the fleet's
    separation as flown; None unless the fleet is certified."""

    def vehicle(self, vehicle_id: str) -> VehicleSummary:
        return next(v for v in self.vehicles if v.id == vehicle_id)

    @property
    def uncertified(self) -> tuple[VehicleSummary, ...]:
        return tuple(v for v in self.vehicles if not v.certified)

    def to_json(self) -> dict[str, Any]:
        """The summary as JSON (no inf or nan: those become null), the shape ``summary.json`` starts with."""
        out = {k: v for k, v in asdict(self).items() if k not in ("vehicles", "flown")}
        out["flown"] = None if self.flown is None else self.flown.to_json()
        out["closest_pair"] = list(self.closest_pair) if self.closest_pair is not None else None
        out["messages"] = list(self.messages)
        out["vehicles"] = [v.to_json() for v in self.vehicles]
        clean: dict[str, Any] = finite(out)
        return clean
