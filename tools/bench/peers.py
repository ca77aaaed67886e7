"""The peers: OMPL (RRT*, BIT*) + minimum snap, and pymoo (NSGA-II, MOEA/D with the seed's eq. 19).

Both pymoo algorithms optimise exactly uavplan's objective function (:class:`uavplan.objectives.Evaluator`) on
the same decision vector (waypoints and t_f) and start from the same seeded guesses as uavplan's swarm.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavplan.decomposition import WorstCaseDecomposition
from uavplan.objectives import Evaluator
from uavplan.obstacles import Box, Sphere, VerticalCylinder
from uavplan.planner import PlannerSettings, initial_guesses
from uavplan.planner import make_evaluator as core_make_evaluator
from uavplan.problem import MissionProblem

from .minsnap import RepairOutcome, min_snap_with_repair, prune_waypoints

Array = NDArray[np.float64]
PLANNING_MARGIN_M = 0.02  # extra clearance asked of geometric paths: uavplan's swarm asks the same


# ---- OMPL ------------------------------------------------------------------------------------------------------
_OMPL_SEEDED = False


def seed_ompl(seed: int) -> None:
    """OMPL's RNG can be seeded once, before any planner exists: later runs continue its stream."""
    global _OMPL_SEEDED
    if _OMPL_SEEDED:
        return
    from ompl import util as ou

    ou.RNG.setSeed(int(seed))
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    _OMPL_SEEDED = True


def _scalar_distance(problem: MissionProblem) -> Any:
    """A fast scalar signed-distance function of the world (pure Python for primitives; a mesh's conservative
    grid only when the point is within its band), for OMPL's per-state Python callback."""
    funcs: list[Callable[..., float]] = []
    for o in problem.world.obstacles:
        if isinstance(o, VerticalCylinder):
            cx, cy, r, z0, z1 = *o.center_xy_m, o.radius_m, o.z_min_m, o.z_max_m
            inf = math.isinf(z0) and math.isinf(z1)

            def cylinder(x: float, y: float, z: float, cx: float = cx, cy: float = cy, r: float = r, z0: float = z0,
                         z1: float = z1, inf: bool = inf) -> float:
                radial = math.hypot(x - cx, y - cy) - r
                if inf:
                    return radial
                axial = max(z0 - z, z - z1)
                return math.hypot(max(radial, 0.0), max(axial, 0.0)) + min(max(radial, axial), 0.0)
            funcs.append(cylinder)
        elif isinstance(o, Sphere):
            (cx, cy, cz), r = o.center_m, o.radius_m

            def sphere(x: float, y: float, z: float, cx: float = cx, cy: float = cy, cz: float = cz,
                       r: float = r) -> float:
                return math.sqrt((x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2) - r
            funcs.append(sphere)
        elif isinstance(o, Box):
            (cx, cy, cz), (sx, sy, sz), yaw = o.center_m, o.size_m, o.yaw_rad
            c, s = math.cos(yaw), math.sin(yaw)

            def box(x: float, y: float, z: float, cx: float = cx, cy: float = cy, cz: float = cz, hx: float = sx / 2,
                    hy: float = sy / 2, hz: float = sz / 2, c: float = c, s: float = s) -> float:
                px, py, pz = x - cx, y - cy, z - cz
                qx, qy, qz = abs(c * px + s * py) - hx, abs(-s * px + c * py) - hy, abs(pz) - hz
                out = math.sqrt(max(qx, 0.0) ** 2 + max(qy, 0.0) ** 2 + max(qz, 0.0) ** 2)
                return out + min(max(qx, qy, qz), 0.0)
            funcs.append(box)
        else:  # a mesh: the same conservative grid the swarm reads, trilinear in pure Python for one point
            g = o._grid  # type: ignore[attr-defined]
            org = [float(v) for v in o._origin]  # type: ignore[attr-defined]
            pitch, band = float(o.pitch_m), float(o.band_m)  # type: ignore[attr-defined]
            n = [int(v) - 1 for v in g.shape]
            hi = [org[a] + n[a] * pitch for a in range(3)]

            def mesh(x: float, y: float, z: float, g: Any = g, org: list[float] = org, hi: list[float] = hi,
                     pitch: float = pitch, band: float = band, n: list[int] = n) -> float:
                ex = max(org[0] - x, x - hi[0], org[1] - y, y - hi[1], org[2] - z, z - hi[2])
                if ex > 0.0:  # outside the grid: as MeshObstacle.distance_xyz
                    return band + ex
                fx, fy, fz = (x - org[0]) / pitch, (y - org[1]) / pitch, (z - org[2]) / pitch
                i, j, k = min(max(int(fx), 0), n[0] - 1), min(max(int(fy), 0), n[1] - 1), min(max(int(fz), 0), n[2] - 1)
                tx, ty, tz = fx - i, fy - j, fz - k
                c00 = g[i, j, k] * (1 - tx) + g[i + 1, j, k] * tx
                c10 = g[i, j + 1, k] * (1 - tx) + g[i + 1, j + 1, k] * tx
                c01 = g[i, j, k + 1] * (1 - tx) + g[i + 1, j, k + 1] * tx
                c11 = g[i, j + 1, k + 1] * (1 - tx) + g[i + 1, j + 1, k + 1] * tx
                return float((c00 * (1 - ty) + c10 * ty) * (1 - tz) + (c01 * (1 - ty) + c11 * ty) * tz)
            funcs.append(mesh)
    return funcs


@dataclass
class OMPLRun:
    planner: str
    budget_s: float
    solved: bool
    exact: bool
    wall_s: float  # geometric planning + simplification + minimum snap + repair
    solve_s: float
    path_length_m: float
    path: Array
    repair: RepairOutcome | None
    checks: int
    notes: list[str] = field(default_factory=list)


def ompl_plan(problem: MissionProblem, planner: str, budget_s: float) -> OMPLRun:
    """Plan a geometric path with OMPL's ``planner`` ("RRTstar" or "BITstar") for ``budget_s`` of wall time
    (path length objective), simplify it, and time it with minimum snap plus repair."""
    from ompl import base as ob
    from ompl import geometric as og

    t0 = time.perf_counter()
    fixed = problem.fixed_altitude
    dim = 2 if fixed else 3
    lo, hi = problem.waypoint_bounds()
    space = ob.RealVectorStateSpace(dim)
    bounds = ob.RealVectorBounds(dim)
    for i in range(dim):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    funcs = _scalar_distance(problem)
    need = problem.safety_radius_m + PLANNING_MARGIN_M
    z_fixed = float(problem.start[2])
    n_checks = [0]

    def valid(s: Any) -> bool:
        n_checks[0] += 1
        x, y = s[0], s[1]
        z = z_fixed if fixed else s[2]
        return all(f(x, y, z) >= need for f in funcs)

    ss.setStateValidityChecker(valid)
    si = ss.getSpaceInformation()
    extent = float(np.max(hi[:dim] - lo[:dim]))
    si.setStateValidityCheckingResolution(0.02 / max(extent, 1e-3))  # motion checks every ~2 cm
    start, goal = space.allocState(), space.allocState()
    for i in range(dim):
        start[i] = float(problem.start[i])
        goal[i] = float(problem.goal[i])
    ss.setStartAndGoalStates(start, goal)
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    algo = {"RRTstar": og.RRTstar, "BITstar": og.BITstar}[planner](si)
    ss.setPlanner(algo)
    t1 = time.perf_counter()
    status = ss.solve(float(budget_s))
    solve_s = time.perf_counter() - t1
    solved = bool(status) and ss.haveSolutionPath()
    exact = bool(ss.haveExactSolutionPath()) if solved else False
    notes: list[str] = []
    if not exact:
        wall = time.perf_counter() - t0
        return OMPLRun(planner, budget_s, solved, exact, wall, solve_s, math.inf, np.empty((0, 3)), None,
                       n_checks[0], ["no exact solution within the budget"])
    path = ss.getSolutionPath()
    simp = og.PathSimplifier(si)
    simp.reduceVertices(path)
    simp.ropeShortcutPath(path)
    pts = np.array([[path.getState(i)[j] for j in range(dim)] for i in range(path.getStateCount())])
    if fixed:
        pts = np.column_stack([pts, np.full(pts.shape[0], z_fixed)])
    pts = prune_waypoints(pts, problem, need)
    length = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
    repair = min_snap_with_repair(pts, problem, clearance_m=problem.safety_radius_m + 0.005)
    if not repair.clear:
        notes.append(f"repair gave up after {repair.insertions} insertions")
    wall = time.perf_counter() - t0
    return OMPLRun(planner, budget_s, solved, exact, wall, solve_s, length, pts, repair, n_checks[0], notes)


# ---- pymoo -----------------------------------------------------------------------------------------------------
def make_evaluator(problem: MissionProblem, planner: PlannerSettings | None = None) -> Evaluator:
    """The objective function exactly as :func:`uavplan.minimize` builds it."""
    return core_make_evaluator(problem, planner or PlannerSettings())  # same samples and margin as the swarm


def initial_population(problem: MissionProblem, evaluator: Evaluator, size: int, rng: np.random.Generator,
                       guess_share: float = 0.25, guess_spread: float = 0.02) -> Array:
    """Uniform in the box, a ``guess_share`` of rows at (or near) uavplan's seeding guesses, as its swarm does."""
    lo, hi = evaluator.space.lower, evaluator.space.upper
    x = lo + rng.random((size, lo.size)) * (hi - lo)
    guesses = initial_guesses(problem, evaluator)
    n_guess = int(round(guess_share * size)) if guesses.size else 0
    for i in range(n_guess):
        g = guesses[i % guesses.shape[0]]
        noise = 0.0 if i < guesses.shape[0] else rng.normal(0.0, guess_spread, lo.size) * (hi - lo)
        x[i] = np.clip(g + noise, lo, hi)
    return x


@dataclass
class PymooRun:
    algorithm: str
    x: Array  # final set's decision vectors
    wall_s: float
    evaluations: int
    history_evaluations: list[int]
    history_best_g: list[float]


def pymoo_run(problem: MissionProblem, algorithm: str, n_evaluations: int, seed: int) -> PymooRun:
    """NSGA-II (constrained: objectives f, constraint <v_t> <= 0) or MOEA/D (which rejects constraints: the
    relaxed objectives z with z1 = f1 (1 + beta <v_t>), as uavplan's swarm sees them; eq. 19 decomposition
    on objectives normalised as uavplan normalises them) at ``n_evaluations`` evaluations."""
    from pymoo.algorithms.moo.moead import MOEAD
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.decomposition import Decomposition
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize as pymoo_minimize
    from pymoo.util.ref_dirs import get_reference_directions

    t0 = time.perf_counter()
    evaluator = make_evaluator(problem)
    lo, hi = evaluator.space.lower, evaluator.space.upper
    constrained = algorithm == "nsga2"
    counter = [0]
    feasible: dict[bytes, bool] = {}  # MOEA/D sees only z: remember which decision vectors were feasible
    feasible_ideal = np.full(5, np.inf)  # best seen per objective over feasible candidates, as uavplan's ideal

    class Bench(Problem):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__(n_var=lo.size, n_obj=5, n_ieq_constr=1 if constrained else 0, xl=lo, xu=hi)

        def _evaluate(self, x: Array, out: dict[str, Any], *args: Any, **kwargs: Any) -> None:
            ev = evaluator.evaluate(x)
            counter[0] += x.shape[0]
            if constrained:
                out["F"] = ev.objectives
                out["G"] = ev.violation[:, None]
            else:
                out["F"] = ev.relaxed
                for row, v in zip(np.asarray(x, float), ev.violation, strict=True):
                    feasible[row.tobytes()] = bool(v == 0.0)
                if np.any(ev.violation == 0.0):
                    np.minimum(feasible_ideal, ev.relaxed[ev.violation == 0.0].min(axis=0), out=feasible_ideal)

    rng = np.random.default_rng(seed)
    if constrained:
        pop = 48
        algo: Any = NSGA2(pop_size=pop, sampling=initial_population(problem, evaluator, pop, rng))
    else:
        ref = get_reference_directions("das-dennis", 5, n_partitions=3)  # 35 directions
        dec = WorstCaseDecomposition(problem.weighting.alpha)

        class Eq19(Decomposition):  # type: ignore[misc]
            """g of eq. 19 on (F - o*) / (nadir - o*), normalised as uavplan's swarm normalises: o* the best
            seen over feasible candidates, the nadir the worst of the current population's feasible members (over
            all candidates and members while none is feasible)."""

            algo: Any = None

            def _do(self, F: Array, weights: Array, **kwargs: Any) -> Array:
                ideal = feasible_ideal if np.all(np.isfinite(feasible_ideal)) else self.utopian_point
                nadir = None
                if self.algo is not None and getattr(self.algo, "pop", None) is not None:
                    pf, px = self.algo.pop.get("F"), np.asarray(self.algo.pop.get("X"), float)
                    ok = np.array([feasible.get(r.tobytes(), False) for r in px])
                    nadir = (pf[ok] if ok.any() else pf).max(axis=0)
                tiny = 1e-12 * np.abs(ideal) + 1e-300
                span = np.ones_like(ideal) if nadir is None else np.maximum(nadir - ideal, tiny)
                return dec((F - ideal) / span, weights)

        eq19 = Eq19()
        algo = MOEAD(ref, n_neighbors=10, decomposition=eq19,
                     sampling=initial_population(problem, evaluator, ref.shape[0], rng))
        eq19.algo = algo
    res = pymoo_minimize(Bench(), algo, ("n_eval", int(n_evaluations)), seed=seed, verbose=False)
    # the whole final population: certification may reject a non-dominated member and keep a dominated one
    pop_x = res.pop.get("X")
    return PymooRun(algorithm, np.atleast_2d(np.asarray(pop_x, float)), time.perf_counter() - t0, counter[0],
                    [], [])
