"""The fleet summary: one typed record of a planning run, built once, that every output reads (the console
table, ``summary.json``, the archive's ``/fleet/summary`` and objectives channels, the Zenoh plan payloads and
fleet message, and the planner service's reply)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

from uavplan.aging import Damage
from uavplan.certify import CLEARANCE
from uavplan.io.atomic import finite

from .task import VehiclePlan

if TYPE_CHECKING:
    from .flown import FlightPlan
    from .pipeline import FleetRun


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
    length_m: float | None
    t_f_s: float | None
    energy: float | None
    harshness: float | None
    aging: float | None
    """The exact f5 (rainflow on the certificate's dense grid)."""
    aging_surrogate: float | None
    """The swarm's f5 of the same plan."""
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
        exact = None if plan.certificate is None or plan.certificate.aging is None else plan.certificate.aging.f5
        inc = aging_increment(plan)
        after = None if inc is None else (wear + Damage.from_dict(inc["damage"])).to_dict()
        return cls(id=plan.vehicle_id, certified=plan.certified, message=plan.message, length_m=o.get("length"),
                   t_f_s=o.get("time"), energy=o.get("energy"), harshness=o.get("harshness"), aging=exact,
                   aging_surrogate=o.get("aging"), min_clearance_m=None if clear is None else clear.margin_m,
                   nearest_obstacle=None if clear is None else clear.binding, plan_time_s=plan.plan_time_s,
                   evaluations=plan.evaluations, round=plan.round, attempts=plan.attempts,
                   attempt_log=tuple(asdict(a) for a in plan.attempt_log), serial=serial,
                   tau_max_nm=tau_max_nm, aging_increment=inc, aging_before=wear.to_dict(), aging_after=after)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = finite(asdict(self))
        return out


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
    flown: dict[str, Any] | None = field(default=None)
    """The exports as flown: the autopilot model, the mission clock, per vehicle whether its setpoint stream
    and mission file are certified (and under which model) or why the mission file is refused, and the fleet's
    separation as flown (:meth:`uavplan.fleet.flown.FlightPlan.to_json`); None unless the fleet is certified."""

    @classmethod
    def of(cls, run: FleetRun, flights: FlightPlan | None = None) -> FleetSummary:
        r = run.result
        rows = tuple(VehicleSummary.of(r.plans[t.id], serial=run.identities[t.id],
                                       tau_max_nm=t.problem.airframe.tau_max_nm, wear=run.wear[t.id])
                     for t in run.tasks)
        return cls(site=r.site, run_id=run.run_id, success=r.success, seed=run.seed, workers=run.workers,
                   min_separation_margin_m=r.min_separation_m, closest_pair=r.closest_pair,
                   conflicts_resolved=r.conflicts_resolved, deconfliction_rounds=r.rounds,
                   timings_s=dict(r.timings_s), triangles=run.site.n_triangles, messages=tuple(r.messages),
                   vehicles=rows, execution=r.execution.to_dict() if r.execution is not None else None,
                   flown=None if flights is None else flights.to_json())

    def vehicle(self, vehicle_id: str) -> VehicleSummary:
        return next(v for v in self.vehicles if v.id == vehicle_id)

    @property
    def uncertified(self) -> tuple[VehicleSummary, ...]:
        return tuple(v for v in self.vehicles if not v.certified)

    def to_json(self) -> dict[str, Any]:
        """The summary as JSON (no inf or nan: those become null), the shape ``summary.json`` starts with."""
        out = {k: v for k, v in asdict(self).items() if k != "vehicles"}
        out["closest_pair"] = list(self.closest_pair) if self.closest_pair is not None else None
        out["messages"] = list(self.messages)
        out["vehicles"] = [v.to_json() for v in self.vehicles]
        clean: dict[str, Any] = finite(out)
        return clean
