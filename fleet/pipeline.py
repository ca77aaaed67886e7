"""From a mission file to certified fleet plans and everything they are delivered as: the pipeline that
``uavplan-fleet plan`` and the planner service (``serve``) share.

1. :func:`run_mission`: build the site, pose every vehicle's problem (derated by its airframe's wear), plan and
   deconflict the fleet, certify it.
2. :func:`plan_and_deliver`: that, then, only when the whole fleet is certified, the MAVLink exports and the MCAP
   archive, the Zenoh publication and ``summary.json`` last, all staged beside the output folder and moved into
   its place together (:class:`uavplan.io.atomic.StagedFolder`), then the ledger record.
"""

from __future__ import annotations

import json
import time
import uuid
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

from uavplan import MissionProblem, Weighting
from uavplan.aging import WEAR_STEP, Damage, PhysicalAging, check_serviceable, derate, worn_preference
from uavplan.errors import UavplanError
from uavplan.io.atomic import StagedFolder, finite, write_json
from uavplan.io.mavlink import Origin, export_vehicle
from uavplan.io.zenoh_io import PlanPublisher

from .archive import write_run_archive
from .deconflict import FleetResult, Progress, plan_fleet
from .executors import open_executor, parse_executor
from .flown import FlightPlan, flights_of
from .ledger import Ledger, Record, state_dir
from .mission import Mission, adapter
from .partial import partial_run
from .publish import Publication, publish_run
from .site import Site, site_of
from .summary import FleetSummary
from .task import VehicleTask, init_worker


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


def read_wear(mission: Mission, state: str | None) -> dict[str, Damage]:
    """Each vehicle's accumulated damage from the aging ledger of ``state`` (read only; never created)."""
    with Ledger(state_dir(state), create=False) as ledger:
        return {v.id: ledger.state(mission.identity(v.id)).damage for v in mission.vehicles}


def vehicle_tasks(mission: Mission, site: Site, *, seed: int, wear: dict[str, Damage] | None = None
                  ) -> list[VehicleTask]:
    """Each vehicle's problem in ``site``. ``wear`` (by vehicle id), in steps of WEAR_STEP, derates its airframe
    and raises its aging weight (:func:`uavplan.aging.derate`, :func:`uavplan.aging.worn_preference`); a
    worn-out airframe is refused. A start, via point or goal inside an obstacle is refused by the problem.
    Each problem's safety radius is the vehicle's plus the autopilot model's tracking allowance."""
    wear = wear or {}
    # what is flown strays from the plan by up to the tracking allowance: plan with that much more clearance
    # and separation, so that the plan's certificate covers the setpoint streams as flown
    allowance = mission.outputs.autopilot.tracking_allowance_m
    env = adapter.environment(mission.environment)
    algo = adapter.algorithm(mission.planner)
    # samples per candidate: the core's rule from the route's shortest-path bound (PlannerSettings)
    planner = adapter.planner_settings(mission.planner, site.resolution)
    tasks = []
    for i, v in enumerate(mission.vehicles):
        serial = mission.identity(v.id)
        params = adapter.aging_parameters(mission, v.airframe, v.id)
        check_serviceable(wear.get(v.id, Damage()), params, serial)
        worn = wear.get(v.id, Damage()).quantised(WEAR_STEP)
        airframe = derate(adapter.airframe(mission, v.airframe), worn, params, serial=serial)
        weighting = adapter.weighting(v)
        if worn != Damage():
            weighting = Weighting(preference=worn_preference(weighting.preference, worn),
                                  alpha=weighting.alpha, beta=weighting.beta, omega=weighting.omega)
        problem = MissionProblem(
            start=adapter.pose(v.start), goal=adapter.pose(v.goal), world=site.world, airframe=airframe,
            safety_radius_m=round(v.safety_radius_m + allowance, 9), v_max_mps=adapter.v_max(mission, v.airframe),
            t_max_s=v.t_max_s, fixed_altitude=v.fixed_altitude, weighting=weighting, name=v.id,
            via=adapter.via_poses(v), energy_budget_j=v.energy_budget_j, checks=site.checks,
            aging=PhysicalAging(parameters=params, environment=env, wear=worn))
        tasks.append(VehicleTask(v.id, i, v.priority, problem, planner, algo, mission.planner.iterations, seed))
    return tasks


def run_mission(mission: Mission, *, seed: int | None = None, workers: int = 1, progress: Progress | None = None,
                wear: dict[str, Damage] | None = None, cluster: str | None = None) -> FleetRun:
    """Plan a loaded mission; ``wear`` is the accumulated damage by vehicle id (see :func:`vehicle_tasks`);
    ``cluster`` is ``local:N`` or a Dask scheduler address (then ``workers`` is 1)."""
    seed = mission.planner.seed if seed is None else seed
    wear = {v.id: (wear or {}).get(v.id, Damage()) for v in mission.vehicles}
    identities = {v.id: mission.identity(v.id) for v in mission.vehicles}
    choice = parse_executor(workers, cluster)
    with open_executor(choice, init_worker) as ex:  # first: an unreachable cluster fails before any work
        site = site_of(mission, workers=choice.build_workers)
        tasks = vehicle_tasks(mission, site, seed=seed, wear=wear)
        dc = mission.deconfliction
        result = plan_fleet(site, tasks, separation_margin_m=dc.separation_margin_m, max_rounds=dc.max_rounds,
                            progress=progress, site_name=mission.site.name, executor=ex)
    return FleetRun(mission, site, tasks, result, seed, ex.report.workers, wear, identities)


def ledger_records(run: FleetRun, source: str = "plan") -> list[Record]:
    """One ledger record per certified vehicle of the run."""
    out = []
    for task in run.tasks:
        plan = run.result.plans[task.id]
        a = None if plan.certificate is None else plan.certificate.aging
        if a is None or not plan.certified:
            continue
        out.append(Record.from_assessment(
            a.to_dict(), run_id=run.run_id, serial=run.identities[task.id],
            airframe=run.mission.vehicle(task.id).airframe, source=source, site=run.result.site, vehicle=task.id,
            mission_hash=run.mission.content_hash(), **adapter.pack_record(run.mission, task.id)))  # type: ignore
    return out


@dataclass
class Delivery:
    """What a run delivered besides its summary: MAVLink exports and archive (files), plans published, the
    ledger record; ``notes`` are lines for the operator."""

    exports: dict[str, dict[str, Any]] | None = None
    archive: Path | None = None
    published: int | None = None
    """Plans that reached a matching subscriber (see :class:`uavplan.fleet.publish.Publication`)."""
    publication: Publication | None = None
    ledger: dict[str, Any] | None = None
    notes: list[str] = field(default_factory=list)
    partial: dict[str, Any] | None = None  # --allow-partial: {"flying": [ids], "grounded": {id: why}}

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        if self.exports is not None:
            out["exports"] = self.exports
        if self.archive is not None:
            out["archive"] = self.archive.name
        if self.published is not None:
            out["published"] = self.published
        if self.publication is not None:
            out["publication"] = self.publication.to_json()
        if self.ledger is not None:
            out["ledger"] = self.ledger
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


def default_start(now: datetime | None = None) -> datetime:
    """The mission start when none is given: the next whole minute at least 5 minutes from ``now`` (UTC)."""
    now = datetime.now(UTC) if now is None else now
    t = now + timedelta(minutes=5)
    return (t + timedelta(minutes=1)).replace(second=0, microsecond=0) if t.second or t.microsecond else t


def mission_start(mission: Mission, start_at: datetime | None = None) -> datetime:
    """``start_at``, else the mission's ``outputs.start_at``, else :func:`default_start` (UTC)."""
    chosen = start_at or mission.outputs.start_at or default_start()
    return chosen.astimezone(UTC)


def export_flights(out_dir: Path, run: FleetRun, flights: FlightPlan) -> dict[str, dict[str, Any]]:
    """Every certified vehicle's setpoint stream, and its mission files where the as-flown certificate holds."""
    out = run.mission.outputs
    model, start_us = flights.model, int(round(flights.start_at.timestamp())) * 1_000_000
    exports = {}
    for task in run.tasks:
        plan, f = run.result.plans[task.id], flights.vehicles[task.id]
        if plan.trajectory is None:
            continue
        climb = model.climb_time_s(task.problem.start[2] - model.ground_z_m)
        exports[task.id] = export_vehicle(
            out_dir, task.id, plan.trajectory, run.origin, start_at_us=start_us, system_id=f.system_id,
            mission=f.mission if f.mission_file else None, start=flights.start(climb),
            acceptance_radius_m=model.acceptance_radius_m, rate_hz=float(out.setpoint_rate_hz),
            preroll_s=model.settle_s, frame=out.setpoint_frame)
    return exports


RUN_FILES = (".tlog", ".plan", ".waypoints", ".mcap", ".json", ".png")
"""Suffixes of the files a run's folder holds (summary, exports, archive; plots a replay may add)."""


def is_run_folder(folder: Path) -> bool:
    """Whether ``folder`` holds an earlier uavplan run (its summary.json, with a run id, and only a run's files),
    which a new run may replace as a whole."""
    try:
        summary = json.loads((folder / "summary.json").read_text())
        names = [p for p in folder.iterdir() if not p.name.startswith(".")]
    except (OSError, ValueError):
        return False
    def ours(p: Path) -> bool:  # a run's file, or a folder of plots that replay --plots wrote into it
        if p.is_dir():
            return all(q.is_file() and q.suffix == ".png" for q in p.iterdir())
        return p.is_file() and p.suffix in RUN_FILES

    return isinstance(summary, dict) and "run_id" in summary and all(ours(p) for p in names)


def plan_and_deliver(mission: Mission, *, seed: int | None = None, workers: int = 1, cluster: str | None = None,
                     progress: Progress | None = None, state: str | None = None, out_dir: Path | None = None,
                     publisher: PlanPublisher | None = None, commit: bool = False,
                     start_at: datetime | None = None, allow_partial: bool = False) -> Outcome:
    """Plan ``mission`` with its airframes' wear from the ledger of ``state`` and deliver a certified fleet:
    exports and archive to ``out_dir`` (if given), plans over ``publisher`` (if given), the ledger record
    (``commit``, last: the run counts as flown only once everything a flight needs is written), and
    ``summary.json`` (if ``out_dir``). A fleet that is not certified as a whole delivers its summary only.

    The mission clock starts at ``start_at`` (:func:`mission_start`). The exports are certified as flown
    (:func:`uavplan.fleet.flown.flights_of`): a mission file whose as-flown certificate fails is not written
    (its setpoint stream is), and the summary, archive and payloads say which artefacts are certified.

    ``allow_partial``: a fleet not certified as a whole delivers its certified vehicles that are separated from
    each other (:func:`uavplan.fleet.partial.partial_run`); the summary's ``partial`` names those that fly and
    those left on the ground with why, and the run still fails."""
    start = mission_start(mission, start_at)
    # the output folder is checked and its staging folder made before any work: an unusable one fails at once
    stage = StagedFolder(out_dir, replaceable=is_run_folder) if out_dir is not None else None
    try:
        run = run_mission(mission, seed=seed, workers=workers, progress=progress, wear=read_wear(mission, state),
                          cluster=cluster)
        flights, deliver, partial = None, run, None
        if allow_partial and not run.result.success:  # the certified, mutually separated vehicles fly
            sub, grounded = partial_run(run)
            partial = {"flying": [t.id for t in sub.tasks] if sub is not None else [], "grounded": grounded}
            deliver = sub if sub is not None else run
        if deliver.result.success:
            t0 = time.perf_counter()
            flights = flights_of(deliver, start)
            run.result.timings_s["flown_certification"] = time.perf_counter() - t0
            run.result.timings_s["total"] += run.result.timings_s["flown_certification"]
        outcome = Outcome(run, FleetSummary.of(run, flights), Delivery(partial=partial), flights)
        d = outcome.delivery
        if deliver.result.success and flights is not None:
            if stage is not None:
                d.exports = export_flights(stage.path, deliver, flights)
                d.archive = write_run_archive(stage.path / f"{mission.site.name}.mcap", deliver, outcome.summary,
                                              committed=commit, flights=flights)
            if publisher is not None:
                d.publication = publish_run(publisher, deliver, outcome.summary,
                                            {"archive": d.archive.name} if d.archive is not None else None,
                                            flights)
                d.published = d.publication.matched
                d.notes.append(d.publication.note(mission.site.name))
        elif commit:
            d.notes.append("not every plan is certified: nothing recorded in the aging ledger")
        if stage is not None:
            write_json(stage.path / "summary.json", outcome.to_json())
            stage.commit()  # every file of the run, summary.json included, in place at once
            if d.archive is not None:
                d.archive = stage.target / d.archive.name
    except BaseException as exc:
        if stage is None:
            raise
        stage.abort()
        if isinstance(exc, OSError) and exc.filename is not None:  # name the file as the user asked for it
            name = stage.outside(exc.filename)
            if name != exc.filename:
                raise OSError(exc.errno, exc.strerror, name) from exc
        raise
    if commit and deliver.result.success and flights is not None:
        # last: the run counts as flown only once everything a flight needs is in place
        with Ledger(state_dir(state)) as ledger:
            try:
                after = ledger.commit(ledger_records(deliver))
            except UavplanError as exc:
                hint = f"uavplan-fleet replay {d.archive} --commit" if d.archive else "uavplan-fleet plan --commit"
                raise type(exc)(f"{exc}; the outputs are written but run {run.run_id} is not recorded: "
                                f"record it with '{hint}'") from None
        d.ledger = {"path": str(ledger.path), "run_id": run.run_id,
                    "after": {k: finite(v.to_dict()) for k, v in after.items()}}
        if out_dir is not None:
            write_json(out_dir / "summary.json", outcome.to_json())
    return outcome
