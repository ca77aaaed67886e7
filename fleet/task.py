"""One vehicle's planning task, as it travels to a worker, and the certified plan it returns.

A task carries one vehicle's problem without the (heavy) world and without the site's checks, its seed and
wave, and the trajectories it must keep clear of; the worker attaches its own copy of the site. What a task
returns holds only plain data and core objects (trajectory, certificate), so that every executor returns the
same bytes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from uavplan import DecompositionPSO, MaxIterations, PlannerSettings, minimize
from uavplan.certificate import CLEARANCE, Certificate
from uavplan.errors import MissionError
from uavplan.planner import PlanResult, Status
from uavplan.problem import MissionProblem, MovingObstacle
from uavplan.trajectory import Trajectory

from .site import Site


@dataclass(frozen=True)
class Escalation:
    """One planning attempt after an infeasible one: a new seed always; iterations and particles as multiples of
    the mission's, extra free waypoints, and the search box's scale (:meth:`MissionProblem.waypoint_bounds`)."""

    iterations: float
    particles: float = 1.0
    extra_waypoints: int = 0
    search_scale: float = 1.0


ESCALATION = (Escalation(1.0), Escalation(2.0), Escalation(2.0, 1.0, 2, 3.0), Escalation(3.0, 1.5, 2, 1000.0))
"""The attempts before a vehicle is reported infeasible: as given; a new seed with twice the iterations; a wider
search (3 x the search box, 2 more waypoints); the whole flight volume with 3 x the iterations and 1.5 x the
particles. At most 4 attempts and 9.5 x the mission's swarm evaluations in all; an attempt whose candidates fail
the certificate (exact clearance, or speed and torque between samples) is retried with more clearance or finer
sampling within the same 4."""
ATTEMPTS = len(ESCALATION)
ESCALATION_TEXT = "4 attempts, at most 9.5 x the mission's evaluations"

Avoid = tuple[str, Trajectory, float]
"""(vehicle id, its plan, the centre distance to keep from it in m)."""


@dataclass(frozen=True)
class VehicleTask:
    """The planning inputs of one vehicle, detached from the mission file."""

    id: str
    index: int
    priority: int
    problem: MissionProblem
    planner: PlannerSettings
    algorithm: DecompositionPSO
    iterations: int
    seed: int

    def detached(self, site: Site) -> VehicleTask:
        """This task as it travels: its problem without the site's obstacles and checks (a few kB)."""
        return replace(self, problem=replace(self.problem, world=site.bare_world, checks=()))

    def attached(self, site: Site, avoid: Sequence[Avoid]) -> MissionProblem:
        """The task's problem in ``site`` (the worker's copy), keeping clear of ``avoid``."""
        return replace(self.problem, world=site.world, checks=site.checks,
                       moving_obstacles=tuple(MovingObstacle(n, t, s) for n, t, s in avoid))


@dataclass(frozen=True)
class ParetoMember:
    """One subproblem's best of a plan's Pareto set: its five objectives, violation and weight vector."""

    objectives: dict[str, float]
    violation: float
    weights: tuple[float, ...]


@dataclass(frozen=True)
class Convergence:
    """The preference subproblem's best cost per iteration, against the evaluations spent."""

    evaluations: tuple[int, ...]
    best_g: tuple[float, ...]
    feasible_share: tuple[float, ...]


@dataclass(frozen=True)
class Attempt:
    """One planning attempt of a vehicle: its settings and what it gave."""

    attempt: int
    iterations: int
    particles: int
    waypoints: int
    search_scale: float
    status: str
    message: str
    evaluations: int


@dataclass(frozen=True)
class VehiclePlan:
    """What planning one vehicle gave: the selected trajectory and its certificate (or why there is none)."""

    vehicle_id: str
    message: str
    trajectory: Trajectory | None
    objectives: dict[str, float]
    certificate: Certificate | None
    plan_time_s: float
    evaluations: int
    round: int
    attempts: int
    pareto: tuple[ParetoMember, ...] = ()
    convergence: Convergence | None = None
    timings_s: dict[str, float] = field(default_factory=dict)
    attempt_log: tuple[Attempt, ...] = ()

    @property
    def certified(self) -> bool:
        """The plan's one certificate (every limit, exact clearance, geofence, separation) holds."""
        return self.trajectory is not None and self.certificate is not None and self.certificate.ok


# ---- in a worker -----------------------------------------------------------------------------------------------
_SITE: Site | None = None


def init_worker(site: Site) -> None:
    """Store the site where :func:`plan_vehicle` finds it, with one BLAS thread (the workers use every core)."""
    global _SITE
    _SITE = site
    from .executors.local import worker_signals

    worker_signals()  # Ctrl-C reaches the whole process group: the parent stops the pool and says so in one line
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        pass


def task_seed(seed: int, index: int, round_: int, attempt: int) -> int:
    """The seed of one attempt: fixed by (mission seed, vehicle, wave, attempt), never by where it runs."""
    return int(np.random.SeedSequence([seed, index, round_, attempt]).generate_state(1)[0])


def _retry_settings(planner: PlannerSettings, result: PlanResult) -> tuple[PlannerSettings, str | None]:
    """Settings for the next attempt after feasible candidates failed the certificate, and what failed.

    Clearance that the swarm's surrogate allowed but the exact check refuses: ask for that much more clearance
    (and 10 cm). Anything else between samples (speed, torque): sample finer and ask 5 cm more clearance."""
    certs = [s.certificate for s in result.pareto_set if s.feasible and s.certificate is not None]
    failed = [c.clearance for c in certs if c.clearance is not None and not c.clearance.ok]
    if failed:
        worst = min(failed, key=lambda c: c.margin_m)
        depth = -worst.margin_m if math.isfinite(worst.margin_m) else 0.5
        note = f"clearance {worst.margin_m:.3f} m to obstacle {worst.binding!r}"
        return replace(planner, clearance_margin_m=planner.clearance_margin_m + 0.1 + max(depth, 0.0)), note
    used = result.settings["sampling"]["n_samples"]
    return replace(planner, n_samples=min(int(used * 1.5), 600),
                   clearance_margin_m=planner.clearance_margin_m + 0.05), None


def plan_vehicle(task: VehicleTask, avoid: Sequence[Avoid], round_: int, site: Site | None = None) -> VehiclePlan:
    """Plan one vehicle in ``site`` (default: the worker's), certified by the site's checks, in up to
    :data:`ATTEMPTS` attempts (:data:`ESCALATION`), each kept in the plan's ``attempt_log``."""
    site = site or _SITE
    if site is None:
        raise RuntimeError("plan_vehicle: no site (init_worker was not called)")
    problem = task.attached(site, avoid)
    t0 = time.perf_counter()
    planner, algorithm, iterations = task.planner, task.algorithm, task.iterations
    failures: list[str] = []
    log: list[Attempt] = []
    attempts = 0
    result: PlanResult | None = None
    for attempt in range(ATTEMPTS):
        attempts = attempt + 1
        try:
            result = minimize(problem, algorithm, MaxIterations(iterations),
                              seed=task_seed(task.seed, task.index, round_, attempt), planner=planner)
        except MissionError as exc:
            if attempt == 0 or result is None:  # the mission as given cannot be posed: bad input
                raise
            # a retry's own settings (more clearance, a wider search) cannot be posed: the vehicle is infeasible
            # with what the earlier attempts found, never bad input
            failures.append(f"attempt {attempts} could not be posed: {exc}")
            log.append(Attempt(attempts, iterations, algorithm.n_particles, planner.n_waypoints,
                               planner.search_scale, "NOT_POSED", str(exc), 0))
            break
        log.append(Attempt(attempts, iterations, algorithm.n_particles, planner.n_waypoints, planner.search_scale,
                           result.status.name, result.message, result.n_evaluations))
        if result.success:
            break
        if result.status is Status.NOT_CERTIFIED:
            planner, failure = _retry_settings(planner, result)
            if failure is not None:
                failures.append(failure)
        elif attempt + 1 < ATTEMPTS:  # infeasible: escalate (new seed, more iterations, a wider search)
            step = ESCALATION[attempt + 1]
            iterations = int(math.ceil(task.iterations * step.iterations))
            algorithm = replace(task.algorithm, n_particles=int(math.ceil(task.algorithm.n_particles * step.particles)))
            planner = replace(planner, n_waypoints=min(task.planner.n_waypoints + step.extra_waypoints, 50),
                              search_scale=step.search_scale)
    assert result is not None
    wall = time.perf_counter() - t0
    sel = result.selected
    msg = result.message
    if failures and not result.success:
        msg = f"certification failed ({'; '.join(failures)}); after {attempts} attempts: {msg}"
    elif not result.success and attempts > 1:
        msg = f"{msg} [after {attempts} attempts, the escalation budget: {ESCALATION_TEXT}]"
    hist = result.history
    return VehiclePlan(
        vehicle_id=task.id, message=msg, trajectory=sel.trajectory if sel else None,
        objectives=dict(sel.objectives) if sel else {}, certificate=sel.certificate if sel else None,
        plan_time_s=wall, evaluations=result.n_evaluations, round=round_, attempts=attempts,
        pareto=tuple(ParetoMember(dict(s.objectives), s.violation, tuple(s.weights or ())) for s in result.pareto_set),
        convergence=Convergence(tuple(int(e) for e in hist.evaluations), tuple(float(g) for g in hist.best_g[:, 0]),
                                tuple(float(f) for f in hist.feasible_share)),
        timings_s=dict(result.timings_s), attempt_log=tuple(log),
    )


def clearance_of(plan: VehiclePlan) -> tuple[float | None, str | None]:
    """(smallest exact clearance in m, nearest obstacle) of a plan's certificate, or (None, None)."""
    c = None if plan.certificate is None else plan.certificate.check(CLEARANCE)
    return (None, None) if c is None else (c.margin_m, c.binding)
