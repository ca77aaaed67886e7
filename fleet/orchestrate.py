"""Plan a whole fleet: one decomposition-PSO plan per vehicle, certified with FCL, deconflicted in waves.

Deconfliction (plan, then repair by priority, in waves):
1. Wave 0 plans every vehicle on its own, all in parallel. A vehicle's plan depends only on the mission, its
   seed (mission seed, vehicle index, wave, attempt) and the plans it must avoid, and every task of a wave
   is given its inputs before the wave starts: so the plans do not depend on the executor (this process,
   local processes, a Dask cluster), the number of workers or the order in which tasks finish.
2. Each plan is certified against the static world with FCL where it is computed; a plan that the surrogate
   passed but FCL rejects is replanned with a larger clearance margin, then reported infeasible.
3. Separation between every pair of vehicles is checked on their time-aligned trajectories (both start at
   t = 0 and hover at their goals after t_f). Of each conflicting pair, the lower-ranked vehicle (priority,
   then file order) is replanned in the next wave, with the higher-ranked vehicles' plans of the previous
   wave as moving obstacles. The vehicles of one wave plan in parallel, and a conflict among them (two
   vehicles replanned in the same wave) is found by the next wave's check and repaired there. Waves repeat
   up to ``deconfliction.max_rounds``; if conflicts remain, a last pass replans the remaining vehicles one
   by one in rank order against every higher-ranked plan (classic prioritised planning, sequential).
4. The fleet is certified as a whole at the end: FCL separation over every pair and instant. A fleet is
   reported successful only if that certificate holds, whatever the waves did; otherwise the remaining
   conflicts are named.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import fcl
import numpy as np
import shapely

from uavplan import DecompositionPSO, MaxIterations, PlannerSettings, minimize
from uavplan.certify import Certificate
from uavplan.errors import MissionError
from uavplan.obstacles import World
from uavplan.problem import MissionProblem, MovingObstacle
from uavplan.trajectory import Trajectory

from .executor import ExecutionReport, Executor, InlineExecutor, ProcessExecutor
from .world import ClearanceReport, FCLWorld, MeshObstacle

Progress = Callable[[str, str], None]  # (vehicle id, event text)
CORRIDOR_M = 5.0  # how far a replan may stray from its previous swept box before others count as in reach
REACH_WINDOW_S = 5.0  # time windows of the reach test between a replanned vehicle and the plans it avoids
REACH_SLACK_S = 5.0  # least time a replan may shift its passage by (else a quarter of its t_f)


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
particles. At most 4 attempts and 9.5 x the mission's swarm evaluations in all; an attempt whose plan fails the
dense or the FCL check is retried with finer sampling or more clearance within the same 4."""
ESCALATION_TEXT = "4 attempts, at most 9.5 x the mission's evaluations"


@dataclass
class Site:
    """What every vehicle's problem shares: the world (primitives and meshes) and its FCL twin."""

    world: World
    fcl: FCLWorld
    geofence: shapely.Geometry | None
    floor_m: float
    ceiling_m: float
    surrogate_build_s: float
    n_triangles: int

    def __setstate__(self, state: dict[str, Any]) -> None:  # a worker's copy: prepare the geofence again
        self.__dict__.update(state)
        if self.geofence is not None:
            shapely.prepare(self.geofence)


@dataclass
class VehicleSpecLite:
    """The planning inputs of one vehicle, detached from the mission file."""

    id: str
    index: int
    priority: int
    problem: MissionProblem
    planner: PlannerSettings
    algorithm: DecompositionPSO
    iterations: int
    seed: int


@dataclass
class VehiclePlan:
    vehicle_id: str
    success: bool
    message: str
    trajectory: Trajectory | None
    objectives: dict[str, float]
    certificate: Certificate | None
    clearance: ClearanceReport | None
    plan_time_s: float
    evaluations: int
    round: int
    attempts: int
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def certified(self) -> bool:
        return bool(self.success and self.certificate is not None and self.certificate.ok and self.clearance
                    is not None and self.clearance.ok and self.extra.get("geofence_ok", True))


@dataclass
class FleetResult:
    site: str
    plans: dict[str, VehiclePlan]
    min_separation_m: float  # smallest centre distance minus required separation, over all pairs and times
    closest_pair: tuple[str, str] | None
    conflicts_resolved: int
    rounds: int
    timings_s: dict[str, float]
    messages: list[str]
    execution: ExecutionReport | None = None  # where the plans ran; worker losses and re-runs

    @property
    def success(self) -> bool:
        return all(p.certified for p in self.plans.values()) and self.min_separation_m >= 0.0


# ---- one vehicle ---------------------------------------------------------------------------------------------
_SITE: Site | None = None


def _init_worker(site: Site) -> None:
    global _SITE
    _SITE = site
    try:  # one BLAS thread per worker process: the workers already use every core
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        pass


def _bare(world: World) -> World:
    """The world without its obstacles (same flight volume and geofence): what a task carries to a worker."""
    return World.of([], world.bounds_min_m, world.bounds_max_m, world.geofence)


def _task_seed(seed: int, index: int, round_: int, attempt: int) -> int:
    return int(np.random.SeedSequence([seed, index, round_, attempt]).generate_state(1)[0])


def _plan_one(spec: VehicleSpecLite, moving: Sequence[tuple[str, Trajectory, float]], round_: int,
              site: Site | None = None) -> VehiclePlan:
    site = site or _SITE
    assert site is not None
    # the task travels without the (heavy) world; every worker holds the site's own copy
    problem = replace(spec.problem, world=site.world,
                      moving_obstacles=tuple(MovingObstacle(n, t, s) for n, t, s in moving))
    t0 = time.perf_counter()
    planner, algorithm, iterations = spec.planner, spec.algorithm, spec.iterations
    result = None
    attempts = 0
    clearance = None
    fcl_failures: list[str] = []
    log: list[dict[str, Any]] = []
    for attempt in range(len(ESCALATION)):
        attempts = attempt + 1
        result = minimize(problem, algorithm, MaxIterations(iterations),
                          seed=_task_seed(spec.seed, spec.index, round_, attempt), planner=planner)
        entry = {"attempt": attempts, "iterations": iterations, "particles": algorithm.n_particles,
                 "waypoints": planner.n_waypoints, "search_scale": planner.search_scale,
                 "status": result.status.name, "message": result.message, "evaluations": result.n_evaluations}
        log.append(entry)
        if result.selected is None:
            if result.status.name == "NOT_CERTIFIED":  # sampled constraints passed, the dense check did not:
                used = result.settings["sampling"]["n_samples"]  # sample finer than the last attempt
                planner = replace(planner, n_samples=min(int(used * 1.5), 600),
                                  clearance_margin_m=planner.clearance_margin_m + 0.05)
            elif attempt + 1 < len(ESCALATION):  # infeasible: escalate (new seed, more iterations, wider search)
                step = ESCALATION[attempt + 1]
                iterations = int(math.ceil(spec.iterations * step.iterations))
                algorithm = replace(spec.algorithm, n_particles=int(math.ceil(spec.algorithm.n_particles
                                                                              * step.particles)))
                planner = replace(planner, n_waypoints=min(spec.planner.n_waypoints + step.extra_waypoints, 50),
                                  search_scale=step.search_scale)
            continue
        pos = _dense_positions(result.selected.trajectory, problem.safety_radius_m)
        clearance = site.fcl.clearance(pos, problem.safety_radius_m)
        if clearance.ok:
            break
        entry["status"] = "FCL_REJECTED"
        fcl_failures.append(f"clearance {clearance.min_clearance_m:.3f} m to obstacle {clearance.nearest_obstacle!r}")
        # the surrogate passed a plan that FCL rejects: ask for more clearance and plan again
        planner = replace(planner, clearance_margin_m=planner.clearance_margin_m + 0.1 + max(
            -clearance.min_clearance_m if math.isfinite(clearance.min_clearance_m) else 0.5, 0.0))
    wall = time.perf_counter() - t0
    assert result is not None
    sel = result.selected
    ok = bool(result.success and sel is not None and clearance is not None and clearance.ok)
    if fcl_failures and not ok:
        msg = (f"FCL certification failed ({'; '.join(fcl_failures)}); after {attempts} attempts: "
               f"{result.message if not result.success else 'still not clear'}")
    elif not ok and attempts > 1:
        msg = f"{result.message} [after {attempts} attempts, the escalation budget: {ESCALATION_TEXT}]"
    else:
        msg = result.message
    extra: dict[str, Any] = {
        "pareto_size": len(result.pareto_set), "timings": result.timings_s, "attempts": log,
        "pareto": [{**s.objectives, "violation": s.violation, "weights": list(s.weights or ())}
                   for s in result.pareto_set],
        "convergence": {"evaluations": result.history.evaluations.tolist(),
                        "best_g": result.history.best_g[:, 0].tolist(),
                        "feasible_share": result.history.feasible_share.tolist()},
    }
    if sel is not None and site.geofence is not None:
        pos = _dense_positions(sel.trajectory, problem.safety_radius_m)
        inside = shapely.contains_xy(site.geofence, pos[:, 0], pos[:, 1])
        gf_ok = bool(np.all(inside) and pos[:, 2].min() >= site.floor_m and pos[:, 2].max() <= site.ceiling_m)
        extra["geofence_ok"] = gf_ok
        if not gf_ok:
            ok, msg = False, "leaves the geofence"
    return VehiclePlan(
        vehicle_id=spec.id, success=ok, message=msg, trajectory=sel.trajectory if sel else None,
        objectives=dict(sel.objectives) if sel else {}, certificate=sel.certificate if sel else None,
        clearance=clearance, plan_time_s=wall, evaluations=result.n_evaluations, round=round_,
        attempts=attempts, extra=extra,
    )


def _dense_positions(traj: Trajectory, safety_radius_m: float) -> np.ndarray:
    """Positions at a spacing no coarser than a quarter of the safety radius (and 5 cm)."""
    step = min(0.25 * safety_radius_m, 0.05)
    t = np.linspace(0.0, traj.t_f, 400)
    p = traj.positions(t)
    length = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
    n = max(2, int(math.ceil(length / step * 1.2)) + 1)
    p = traj.positions(np.linspace(0.0, traj.t_f, n))
    while np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)) > step:
        n *= 2
        p = traj.positions(np.linspace(0.0, traj.t_f, n))
    return p


# ---- separation ----------------------------------------------------------------------------------------------
def separation(plans: Sequence[tuple[str, Trajectory, float]], margin_m: float, *, with_fcl: bool = True
               ) -> tuple[float, tuple[str, str] | None, list[tuple[int, int, float]]]:
    """Time-aligned separation of the fleet, certified with FCL spheres of radius r_i + margin / 2 at every
    sample (spacing such that no vehicle pair closes in by more than a quarter of the smallest radius).

    Returns (min over pairs and times of centre distance - r_i - r_j - margin, that pair, all conflicting
    pairs (i, j, worst shortfall))."""
    if len(plans) < 2:
        return math.inf, None, []
    horizon = max(t.t_f for _, t, _ in plans)
    vmax = max(float(np.max(np.linalg.norm(t.derivatives(np.linspace(0, t.t_f, 400))[1, :, :3], axis=-1)))
               for _, t, _ in plans)
    rmin = min(r for _, _, r in plans)
    dt = max(0.25 * rmin / max(2.0 * vmax, 1e-6), 1e-3)
    ts = np.linspace(0.0, horizon, int(math.ceil(horizon / dt)) + 1)
    pos = np.stack([t.positions(ts) for _, t, _ in plans])  # (V, T, 3)
    radii = np.array([r for _, _, r in plans]) + 0.5 * margin_m
    conflicts = []
    best, best_pair = math.inf, None
    lo, hi = pos.min(axis=1), pos.max(axis=1)  # swept boxes: pairs whose boxes stay apart cannot meet
    for i in range(len(plans)):
        for j in range(i + 1, len(plans)):
            gap = float(np.max(np.maximum(lo[j] - hi[i], lo[i] - hi[j])))
            if gap > radii[i] + radii[j] and gap - radii[i] - radii[j] > best:
                continue
            d = np.linalg.norm(pos[i] - pos[j], axis=-1) - radii[i] - radii[j]
            m = float(d.min())
            if m < best:
                best, best_pair = m, (plans[i][0], plans[j][0])
            if m < 0:
                conflicts.append((i, j, m))
    if not with_fcl:
        return best, best_pair, conflicts
    objs = [fcl.CollisionObject(fcl.Sphere(float(r)), fcl.Transform()) for r in radii]
    manager = fcl.DynamicAABBTreeCollisionManager()
    manager.registerObjects(objs)
    manager.setup()
    fcl_min = math.inf
    # certification: FCL's broad phase gives the fleet-wide minimum at every instant
    for k in range(ts.size):
        for o, p in zip(objs, pos[:, k], strict=True):
            o.setTranslation(p)
        manager.update()
        data = fcl.DistanceData()
        manager.distance(data, fcl.defaultDistanceCallback)
        d = float(data.result.min_distance)
        if d < fcl_min:
            fcl_min = d
    # FCL reports -1 on contact: then trust the exact sphere arithmetic for the depth
    overall = best if fcl_min < 0 or abs(fcl_min - best) < 1e-6 else min(best, fcl_min)
    return overall, best_pair, conflicts


# ---- the fleet -----------------------------------------------------------------------------------------------
def plan_fleet(site: Site, specs: Sequence[VehicleSpecLite], *, separation_margin_m: float, max_rounds: int,
               workers: int = 1, progress: Progress | None = None, site_name: str = "site",
               executor: Executor | None = None) -> FleetResult:
    """Plan, deconflict (in waves, see the module docstring) and certify a fleet.

    Parameters
    ----------
    site : the shared world, built once (``build_site``).
    specs : one per vehicle; their problems' worlds are stripped before they travel to workers.
    separation_margin_m : required gap (m) between safety spheres.
    max_rounds : parallel repair waves before the sequential last pass.
    workers : local processes when no ``executor`` is given (1: this process).
    executor : where to run the vehicle plans (kept open: the caller closes it); default from ``workers``.
    """
    t_start = time.perf_counter()
    rank = sorted(range(len(specs)), key=lambda i: (-specs[i].priority, specs[i].index))
    order = {specs[i].id: r for r, i in enumerate(rank)}
    messages: list[str] = []
    timings = {"surrogate_build": site.surrogate_build_s, "planning": 0.0, "deconfliction": 0.0,
               "certification": 0.0}
    own = executor is None
    ex: Executor = executor if executor is not None else (
        InlineExecutor() if workers <= 1 else ProcessExecutor(workers, _init_worker))
    ex.start(site)

    def run(batch: list[tuple[VehicleSpecLite, list[tuple[str, Trajectory, float]]]], round_: int) -> None:
        for spec, _ in batch:
            if progress:
                progress(spec.id, f"planning (round {round_})")
        # a task is one vehicle's problem without the (heavy) world, its wave and what it must avoid
        items = [(replace(spec, problem=replace(spec.problem, world=_bare(spec.problem.world))), mv, round_)
                 for spec, mv in batch]
        outs = ex.map(_plan_one, items, [spec.id for spec, _ in batch], context=f"round {round_}")
        ex.report.batches[-1]["task_s"] = [p.plan_time_s for p in outs]  # compute time inside each task
        for plan in outs:
            plans[plan.vehicle_id] = plan
            if progress:
                progress(plan.vehicle_id, "certified" if plan.certified else f"failed: {plan.message}")

    plans: dict[str, VehiclePlan] = {}
    try:
        t0 = time.perf_counter()
        run([(s, []) for s in specs], 0)
        timings["planning"] += time.perf_counter() - t0
        resolved, rounds = 0, 0
        radius = {s.id: s.problem.safety_radius_m for s in specs}
        by_id = {s.id: s for s in specs}

        def fleet() -> list[tuple[str, Trajectory, float]]:
            return [(s.id, plans[s.id].trajectory, radius[s.id]) for s in specs  # type: ignore[misc]
                    if plans[s.id].trajectory is not None]

        boxes: dict[str, tuple[Trajectory, np.ndarray, np.ndarray]] = {}

        def windows(vid: str, n_win: int) -> tuple[np.ndarray, np.ndarray]:
            """(n_win, 3) lower and upper corners of the space vehicle ``vid`` sweeps in each REACH_WINDOW_S of
            time (hovering at its goal after t_f); cached per plan."""
            traj = plans[vid].trajectory
            assert traj is not None
            hit = boxes.get(vid)
            if hit is None or hit[0] is not traj or hit[1].shape[0] < n_win:
                per = 16  # samples per window: at 2 m/s, 0.6 m apart
                t = np.linspace(0.0, n_win * REACH_WINDOW_S, n_win * per + 1)
                p = traj.positions(t)
                blocks = np.stack([p[k * per:(k + 1) * per + 1] for k in range(n_win)])  # (n_win, per + 1, 3)
                hit = (traj, blocks.min(axis=1), blocks.max(axis=1))
                boxes[vid] = hit
            return hit[1][:n_win], hit[2][:n_win]

        def moving_for(vid: str) -> list[tuple[str, Trajectory, float]]:
            """Higher-ranked plans this vehicle must avoid: those that come within reach of its current plan
            at about the same time. Time is cut into REACH_WINDOW_S windows; the other vehicle counts if in
            some window its swept box comes within separation + CORRIDOR_M of this vehicle's box over that
            window and max(REACH_SLACK_S, 0.25 t_f) either side (a replan may stray in space and time). A
            replan that strays further is caught by the next round's check, and the fleet is certified as a
            whole at the end."""
            others = [o for o in sorted(order, key=order.get)  # type: ignore[arg-type]
                      if order[o] < order[vid] and plans[o].trajectory is not None]
            mine_traj = plans[vid].trajectory
            if mine_traj is None or not others:
                return [(o, plans[o].trajectory, radius[vid] + radius[o] + separation_margin_m)  # type: ignore
                        for o in others]
            horizon = max([mine_traj.t_f] + [plans[o].trajectory.t_f for o in others])  # type: ignore[union-attr]
            slack = max(REACH_SLACK_S, 0.25 * mine_traj.t_f)
            k = int(math.ceil(slack / REACH_WINDOW_S))
            n_win = int(math.ceil((horizon + slack) / REACH_WINDOW_S)) + 1
            lo, hi = windows(vid, n_win)
            pad_lo = np.concatenate([np.repeat(lo[:1], k, 0), lo, np.repeat(lo[-1:], k, 0)])
            pad_hi = np.concatenate([np.repeat(hi[:1], k, 0), hi, np.repeat(hi[-1:], k, 0)])
            grown_lo = np.min(np.stack([pad_lo[i:i + n_win] for i in range(2 * k + 1)]), axis=0)
            grown_hi = np.max(np.stack([pad_hi[i:i + n_win] for i in range(2 * k + 1)]), axis=0)
            olo, ohi = zip(*(windows(o, n_win) for o in others), strict=True)
            olo_a, ohi_a = np.stack(olo), np.stack(ohi)  # (n_others, n_win, 3)
            sep = np.array([radius[vid] + radius[o] + separation_margin_m for o in others])
            reach = (sep + CORRIDOR_M)[:, None, None]
            apart = (olo_a > grown_hi[None] + reach) | (grown_lo[None] > ohi_a + reach)  # per axis
            near = ~np.all(np.any(apart, axis=-1), axis=-1)  # some window where no axis separates them
            return [(o, plans[o].trajectory, float(d)) for o, d, n in zip(others, sep, near, strict=True)  # type: ignore
                    if n]

        t0 = time.perf_counter()
        for round_ in range(1, max_rounds + 2):
            current = fleet()
            _, _, conflicts = separation(current, separation_margin_m, with_fcl=False)
            if not conflicts:
                break
            rounds = round_
            losers = sorted({max(current[i][0], current[j][0], key=order.get) for i, j, _ in conflicts},  # type: ignore
                            key=order.get)  # type: ignore[arg-type]
            for i, j, m in conflicts:
                messages.append(f"round {round_}: {current[i][0]} and {current[j][0]} come {-m:.2f} m too close")
            if round_ <= max_rounds:
                run([(by_id[v], moving_for(v)) for v in losers], round_)
            else:  # last resort: strictly sequential prioritised planning of what still conflicts
                for v in losers:
                    run([(by_id[v], moving_for(v))], round_)
            resolved += len(conflicts)
        timings["deconfliction"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        min_sep, pair, conflicts = separation(fleet(), separation_margin_m)
        timings["certification"] = time.perf_counter() - t0 + sum(
            p.extra.get("timings", {}).get("selection_certification", 0.0) for p in plans.values())
        if conflicts:
            resolved -= len(conflicts)
            for i, j, m in conflicts:
                cur = fleet()
                messages.append(f"unresolved: {cur[i][0]} and {cur[j][0]} come {-m:.2f} m too close")
    finally:
        if own:
            ex.close()
    timings["total"] = time.perf_counter() - t_start + site.surrogate_build_s
    return FleetResult(site=site_name, plans=plans, min_separation_m=min_sep, closest_pair=pair,
                       conflicts_resolved=max(resolved, 0), rounds=rounds, timings_s=timings, messages=messages,
                       execution=ex.report)


def build_site(world: World, geofence: shapely.Geometry | None = None, floor_m: float = -math.inf,
               ceiling_m: float = math.inf) -> Site:
    t0 = time.perf_counter()
    fw = FCLWorld(world)
    meshes = [o for o in world.obstacles if isinstance(o, MeshObstacle)]
    build = sum(m.build_time_s for m in meshes) + (time.perf_counter() - t0)
    if geofence is not None:
        shapely.prepare(geofence)
    return Site(world=world, fcl=fw, geofence=geofence, floor_m=floor_m, ceiling_m=ceiling_m,
                surrogate_build_s=build, n_triangles=sum(m.n_triangles for m in meshes))


def check_endpoints(site: Site, vehicle_id: str, label: str, pose: Sequence[float], safety_radius_m: float) -> None:
    """Start or goal inside (or within the safety radius of) an obstacle is an input error naming both."""
    rep = site.fcl.clearance(np.asarray([pose[:3]], float), safety_radius_m)
    if not rep.ok:
        depth = "inside" if rep.inside or not math.isfinite(rep.min_clearance_m) else "within the safety radius of"
        clear = "" if not math.isfinite(rep.min_clearance_m) else f" (clearance {rep.min_clearance_m:.2f} m)"
        raise MissionError(f"vehicle {vehicle_id!r}: {label} {tuple(round(float(x), 3) for x in pose[:3])} lies "
                           f"{depth} obstacle {rep.nearest_obstacle!r}{clear}")
