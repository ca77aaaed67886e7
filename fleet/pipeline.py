"""From a mission file to certified fleet plans and everything they are delivered as: the pipeline that
``uavplan-fleet plan`` and the planner service (``serve``) share.

1. :func:`run_mission`: build the site, pose every vehicle's problem (derated by its airframe's wear), plan and
   deconflict the fleet, certify it.
2. :func:`plan_and_deliver`: that, then, only when the whole fleet is certified, its outputs
   (:data:`uavplan.fleet.outputs.OUTPUTS`: the MAVLink exports, the MCAP archive, the Zenoh publication) and
   ``summary.json`` last, all staged beside the output folder and moved into its place together
   (:class:`uavplan.io.atomic.StagedFolder`), then the ledger record.
"""

from __future__ import annotations

import time
from datetime import UTC, datetime, timedelta
from pathlib import Path

from uavplan import MissionProblem, Weighting
from uavplan.aging import WEAR_STEP, Damage, PhysicalAging, check_serviceable, derate, worn_preference
from uavplan.io.atomic import StagedFolder, write_json
from uavplan.io.zenoh_io import PlanPublisher

from .deconflict import Progress, plan_fleet
from .executors import open_executor, parse_executor
from .ledger import Ledger, state_dir
from .mission import Mission, adapter
from .outputs import OUTPUTS, DeliveryContext, Output, deliver, is_run_folder
from .partial import partial_run
from .progress import phase_event
from .ros2 import Ros2Plans
from .run import Delivery, FleetRun, Outcome
from .site import Site, site_of
from .task import VehicleTask, init_worker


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
        if progress is not None:
            progress(*phase_event("site (obstacles and their distance grids)", 0))
        site = site_of(mission, workers=choice.build_workers)
        tasks = vehicle_tasks(mission, site, seed=seed, wear=wear)
        dc = mission.deconfliction
        result = plan_fleet(site, tasks, separation_margin_m=dc.separation_margin_m, max_rounds=dc.max_rounds,
                            progress=progress, site_name=mission.site.name, executor=ex)
    return FleetRun(mission, site, tasks, result, seed, ex.report.workers, wear, identities)


def default_start(now: datetime | None = None) -> datetime:
    """The mission start when none is given: the next whole minute at least 5 minutes from ``now`` (UTC)."""
    now = datetime.now(UTC) if now is None else now
    t = now + timedelta(minutes=5)
    return (t + timedelta(minutes=1)).replace(second=0, microsecond=0) if t.second or t.microsecond else t


def mission_start(mission: Mission, start_at: datetime | None = None) -> datetime:
    """``start_at``, else the mission's ``outputs.start_at``, else :func:`default_start` (UTC)."""
    chosen = start_at or mission.outputs.start_at or default_start()
    return chosen.astimezone(UTC)


def plan_and_deliver(mission: Mission, *, seed: int | None = None, workers: int = 1, cluster: str | None = None,
                     progress: Progress | None = None, state: str | None = None, out_dir: Path | None = None,
                     publisher: PlanPublisher | None = None, commit: bool = False,
                     start_at: datetime | None = None, allow_partial: bool = False,
                     outputs: tuple[Output, ...] = OUTPUTS, ros2: Ros2Plans | None = None) -> Outcome:
    """Plan ``mission`` with its airframes' wear from the ledger of ``state`` and deliver a certified fleet as
    ``outputs`` (:data:`uavplan.fleet.outputs.OUTPUTS`: exports and archive into ``out_dir`` if given, plans over
    ``publisher`` if given, as ROS 2 topics over ``ros2`` if given, the ledger record with ``commit``, last) and
    ``summary.json`` (if ``out_dir``). A
    fleet that is not certified as a whole delivers its summary only.

    The mission clock starts at ``start_at`` (:func:`mission_start`). The exports are certified as flown
    (:func:`uavplan.fleet.flights.flights_of`): a mission file whose as-flown certificate fails is not written
    (its setpoint stream is), and the summary, archive and payloads say which artefacts are certified.

    ``allow_partial``: a fleet not certified as a whole delivers its certified vehicles that are separated from
    each other (:func:`uavplan.fleet.partial.partial_run`); the summary's ``partial`` names those that fly and
    those left on the ground with why, and the run still fails."""
    start = mission_start(mission, start_at)
    # the output folder is checked and its staging folder made before any work: an unusable one fails at once
    stage = StagedFolder(out_dir, replaceable=lambda f: is_run_folder(f, outputs)) if out_dir is not None else None
    ctx = None
    try:
        run = run_mission(mission, seed=seed, workers=workers, progress=progress, wear=read_wear(mission, state),
                          cluster=cluster)
        flights, delivered, partial = None, run, None
        if allow_partial and not run.result.success:  # the certified, mutually separated vehicles fly
            sub, grounded = partial_run(run)
            partial = {"flying": [t.id for t in sub.tasks] if sub is not None else [], "grounded": grounded}
            delivered = sub if sub is not None else run
        if delivered.result.success:
            t0 = time.perf_counter()
            if progress is not None:
                progress(*phase_event("certification as flown", len(delivered.tasks)))
            flights = delivered.flights(start)
            run.result.timings_s["flown_certification"] = time.perf_counter() - t0
            run.result.timings_s["total"] += run.result.timings_s["flown_certification"]
        outcome = Outcome(run, run.summary(flights), Delivery(partial=partial), flights)
        if delivered.result.success and flights is not None:
            if progress is not None:
                progress(*phase_event("outputs", 0))
            ctx = DeliveryContext(delivered, outcome.summary, flights, None if stage is None else stage.path,
                                  publisher, commit, state, outcome.delivery, ros2)
            deliver(outputs, ctx, staged=True)
        elif commit:
            outcome.delivery.notes.append("not every plan is certified: nothing recorded in the aging ledger")
        if stage is not None:
            write_json(stage.path / "summary.json", outcome.to_json())
            stage.commit()  # every file of the run, summary.json included, in place at once
    except BaseException as exc:
        if stage is None:
            raise
        stage.abort()
        if isinstance(exc, OSError) and exc.filename is not None:  # name the file as the user asked for it
            name = stage.outside(exc.filename)
            if name != exc.filename:
                raise OSError(exc.errno, exc.strerror, name) from exc
        raise
    if ctx is not None:  # last: the outputs after the commit (the ledger record), then the summary again
        ctx.folder = out_dir
        before = set(outcome.delivery.records)
        deliver(outputs, ctx, staged=False)
        if out_dir is not None and set(outcome.delivery.records) != before:
            write_json(out_dir / "summary.json", outcome.to_json())
    return outcome
