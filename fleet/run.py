"""A fleet run as data: the planned mission (:class:`FleetRun`), what was delivered of it (:class:`Delivery`),
and both together with the run's summary and flights (:class:`Outcome`). Every output reads these records; none
of them knows how a run is planned or delivered (:mod:`uavplan.fleet.pipeline`, :mod:`uavplan.fleet.outputs`)."""

from __future__ import annotations

import uuid
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

from uavplan.aging import Damage
from uavplan.frames import Origin

from .deconflict import FleetResult
from .flights import FlightPlan, flights_of
from .mission import Mission
from .site import Site
from .summary import FleetSummary, VehicleSummary
from .task import VehicleTask


@dataclass
class FleetRun:
    """A planned mission: the site, every vehicle's task and plan, and who planned it how."""

    mission: Mission
    site: Site
    tasks: list[VehicleTask]
    result: FleetResult
    seed: int
    workers: int
    wear: dict[str, Damage]
    """Accumulated damage per vehicle id at planning time (from the ledger; zero for a new airframe)."""
    identities: dict[str, str]
    """Ledger serial per vehicle id."""
    run_id: str = field(default_factory=lambda: uuid.uuid4().hex)
    """Identity of this planning run: the ledger counts a run once however often it is recorded."""

    @property
    def origin(self) -> Origin:
        """The geodetic origin of the site's ENU frame."""
        o = self.mission.site.origin
        return Origin(o.latitude_deg, o.longitude_deg, o.altitude_amsl_m)

    def task(self, vehicle_id: str) -> VehicleTask:
        return next(t for t in self.tasks if t.id == vehicle_id)

    def flights(self, start_at: datetime) -> FlightPlan:
        """The exports certified as flown on the mission clock starting at ``start_at``
        (:func:`uavplan.fleet.flights.flights_of`)."""
        return flights_of(self.mission, self.site, self.tasks, self.result, start_at)

    def summary(self, flights: FlightPlan | None = None) -> FleetSummary:
        """The run's one summary record (with its exports as flown, when given)."""
        r = self.result
        rows = tuple(VehicleSummary.of(r.plans[t.id], serial=self.identities[t.id],
                                       tau_max_nm=t.problem.airframe.tau_max_nm, wear=self.wear[t.id])
                     for t in self.tasks)
        return FleetSummary(site=r.site, run_id=self.run_id, success=r.success, seed=self.seed, workers=self.workers,
                            min_separation_margin_m=r.min_separation_m, closest_pair=r.closest_pair,
                            conflicts_resolved=r.conflicts_resolved, deconfliction_rounds=r.rounds,
                            timings_s=dict(r.timings_s), triangles=self.site.n_triangles,
                            messages=tuple(r.messages), vehicles=rows,
                            execution=r.execution.to_dict() if r.execution is not None else None,
                            flown=None if flights is None else flights.summary())


@dataclass
class Delivery:
    """What a run delivered besides its summary: each output's record by output name (its keys of
    ``summary.json``, e.g. ``exports``, ``archive``, ``published`` and ``publication``, ``ledger``), the partial
    fleet, and lines for the operator."""

    records: dict[str, dict[str, Any]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    partial: dict[str, Any] | None = None  # --allow-partial: {"flying": [ids], "grounded": {id: why}}

    def get(self, key: str) -> Any:
        """A key of ``summary.json`` that an output delivered (``exports``, ``archive``, ``ledger`` ...), or None."""
        return next((r[key] for r in self.records.values() if key in r), None)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for record in self.records.values():
            out.update(record)
        if self.partial is not None:
            out["partial"] = self.partial
        return out


@dataclass
class Outcome:
    """A delivered run: the run, its summary (built once), and what was delivered."""

    run: FleetRun
    summary: FleetSummary
    delivery: Delivery
    flights: FlightPlan | None = None
    """The exports as flown (certified fleets only): mission files, setpoint streams, the mission clock."""

    def to_json(self) -> dict[str, Any]:
        """The run as ``summary.json`` holds it."""
        return {**self.summary.to_json(), **self.delivery.to_json()}
