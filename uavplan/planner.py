"""Plan one vehicle: decomposition-based PSO over waypoints and t_f, SVR (or B-spline) trajectories,
worst-case decomposition (eq. 19-21), dense certification of the selected plan.

    result = minimize(problem, DecompositionPSO(n_particles=48, n_subproblems=16), MaxIterations(60), seed=7)
    result.success, result.status, result.message, result.pareto_set, result.selected
"""

from __future__ import annotations

import enum
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray
from threadpoolctl import threadpool_limits

from ._validation import Interval, Options, check_params
from .certificate import Certificate, certify
from .decomposition import Normaliser, WorstCaseDecomposition, subproblem_weights
from .errors import InfeasibleError, ParameterError
from .front import NondominatedArchive
from .objectives import Evaluation, Evaluator
from .problem import OBJECTIVES, MissionProblem, Weighting
from .pso import DecompositionPSO, History, MaxIterations, SwarmOutcome, Termination
from .resolution import Resolution
from .retime import SCORE_SAMPLES, RetimeSettings, Retiming, retime
from .seeding import SeedRoutes, resample_polyline, seed_routes
from .trajectory import AdaptiveLaws, BSplinePath, CruiseTimeLaw, LinearTimeLaw, PathModel, TimeLaw, Trajectory

TIME_LAWS = ("adaptive", "cruise", "linear")

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlannerSettings:
    """How trajectories are represented and sampled.

    method : "svr" (the paper) or "bspline" (the earlier method [2]).
    time_law : "adaptive" (default: rest to rest; each candidate's ramp fraction, warp strength and time factor
        are searched with its waypoints, its plateau warped to its speed limits, see :class:`AdaptiveLaws`),
        "cruise" (rest to rest, a fixed share ``accel_fraction`` of t_f speeding up and slowing down) or
        "linear" (paper-faithful: SVR directly in time).
    n_waypoints : intermediate waypoints N, default 3.
    accel_fraction : share of t_f spent accelerating (cruise law only), default 0.3.
    svr_C, svr_epsilon, svr_sigma_rel : SVR box constraint, tube (m) and kernel width (x knot spacing).
    n_samples : int or None, default None. Samples per candidate trajectory in the swarm; None chooses them
        from the route (see :func:`swarm_sampling`): the paper scenario gets 96, a 23 m route about 180.
    clearance_margin_m : float, default 0.02. Extra clearance asked of the samples (see :class:`Evaluator`);
        raised by :func:`swarm_sampling` when the samples cannot be close enough for it.
    limit_margin : tightening of the sampled speed and torque limits (see :class:`Evaluator`).
    search_scale : float, default 1.0. How far the waypoints' search box reaches beyond the route, the seed
        routes and the obstacles near them (:meth:`MissionProblem.waypoint_bounds`); larger widens the search.
    resolution : how finely the selected plan is certified (:class:`uavplan.resolution.Resolution`).
    retime : bool, default True. Retime the selected member along its own path to the airframe's limits
        (:func:`uavplan.planner.retimed_choice`: the fastest certified law, or a stretch of it that the
        weighting prefers); the certified original is kept when that is better or does not certify.
    """

    method: str = "svr"
    time_law: str = "adaptive"
    n_waypoints: int = 3
    accel_fraction: float = 0.3
    svr_C: float = 1e6
    svr_epsilon: float = 0.0
    svr_sigma_rel: float = 2.0
    n_samples: int | None = None
    clearance_margin_m: float = 0.02
    limit_margin: float = 0.01
    resolution: Resolution = field(default_factory=Resolution)
    search_scale: float = 1.0
    retime: bool = True

    _constraints: ClassVar[dict[str, Interval | Options]] = {
        "method": Options(("svr", "bspline")), "time_law": Options(TIME_LAWS),
        "n_waypoints": Interval(int, 1, 50), "accel_fraction": Interval(float, 0.0, 0.5, closed="right"),
        "svr_C": Interval(float, 0.0, None, closed="neither"),
        "svr_epsilon": Interval(float, 0.0, None, closed="left"),
        "svr_sigma_rel": Interval(float, 0.0, 10.0, closed="right"),
        "n_samples": Interval(int, 8, 100000), "clearance_margin_m": Interval(float, 0.0, None),
        "limit_margin": Interval(float, 0.0, 0.5), "search_scale": Interval(float, 0.0, 1000.0, closed="right"),
        "retime": Options((True, False))}

    def __post_init__(self) -> None:
        # n_samples None: chosen from the route by swarm_sampling
        given = {k: getattr(self, k) for k in self._constraints if not (k == "n_samples" and self.n_samples is None)}
        check_params("PlannerSettings", given, {k: self._constraints[k] for k in given})
        if not isinstance(self.resolution, Resolution):
            raise ParameterError(f"The 'resolution' parameter of PlannerSettings must be a Resolution. Got "
                                 f"{self.resolution!r} instead.")

    def path_model(self, n_via: int = 0) -> PathModel:
        """The path model through start, n_waypoints free knots, n_via fixed via knots and goal."""
        from .trajectory import SVRPath

        n = self.n_waypoints + n_via
        if self.method == "svr":
            return SVRPath(n, C=self.svr_C, epsilon=self.svr_epsilon, sigma_rel=self.svr_sigma_rel)
        return BSplinePath(n)

    def law(self) -> TimeLaw | AdaptiveLaws:
        if self.time_law == "adaptive":
            return AdaptiveLaws()
        return CruiseTimeLaw(self.accel_fraction) if self.time_law == "cruise" else LinearTimeLaw()


class Status(enum.Enum):
    CERTIFIED = 0
    INFEASIBLE = 1  # no candidate met every sampled constraint
    NOT_CERTIFIED = 2  # feasible candidates, but none passed the dense certification

    @property
    def message(self) -> str:
        return {
            Status.CERTIFIED: "plan certified: every constraint holds on a dense sampling",
            Status.INFEASIBLE: "no candidate met every constraint",
            Status.NOT_CERTIFIED: "feasible candidates failed the dense certification",
        }[self]


@dataclass(frozen=True)
class Solution:
    """One trajectory of the approximate Pareto set, with all five objectives and its constraint figures."""

    x: Array
    objectives: dict[str, float]
    violation: float
    violation_parts: dict[str, float]
    body_torque_integral: float
    shaft_energy_j: float
    trajectory: Trajectory
    weights: tuple[float, ...] | None = None
    certificate: Certificate | None = None
    retiming: Retiming | None = None
    """How the member was retimed (:mod:`uavplan.retime`), or None for the swarm's own time law."""

    @property
    def feasible(self) -> bool:
        return self.violation == 0.0

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = dict(self.objectives)
        out.update(violation=self.violation, body_torque_integral=self.body_torque_integral,
                   shaft_energy_j=self.shaft_energy_j, certified=None if self.certificate is None
                   else self.certificate.ok)
        if self.certificate is not None:  # the exported figures are the exact ones; the surrogates kept beside
            for name, value in self.certificate.exact_objectives().items():
                out.update({name: value, f"{name}_surrogate": self.objectives[name]})
            if self.certificate.aging is not None:
                out.update(aging_damage=self.certificate.aging.damage.to_dict())
        return out


@dataclass
class PlanResult:
    """scipy-style result of :func:`minimize`."""

    success: bool
    status: Status
    message: str
    pareto_set: list[Solution]
    selected: Solution | None
    history: History
    seed: int
    settings: dict[str, Any]
    n_evaluations: int
    wall_time_s: float
    ideal: Array
    nadir: Array
    problem: MissionProblem = field(repr=False)
    decomposition: WorstCaseDecomposition = field(repr=False)
    timings_s: dict[str, float] = field(default_factory=dict)
    """Wall time by phase: setup, seeding, swarm (of which evaluation), selection (dense certification)."""
    archive_x: Array = field(default_factory=lambda: np.empty((0, 0)), repr=False)
    """(A, n) decision vectors of the external non-dominated archive (see :attr:`archive`)."""
    _evaluator: Evaluator | None = field(default=None, repr=False, compare=False)
    _archive: list[Solution] | None = field(default=None, repr=False, compare=False)
    _retimed: dict[tuple[int, tuple[float, ...]], Solution | None] = field(default_factory=dict, repr=False,
                                                                          compare=False)

    @property
    def archive(self) -> list[Solution]:
        """The run's front: every feasible candidate the swarm evaluated that no other dominates in the five
        objectives, at most ``DecompositionPSO.archive_size`` of them (pruned by crowding distance). Built on
        first access (objectives, trajectories); not certified (:func:`uavplan.certificate.certify` each member)."""
        if self._archive is None:
            if self._evaluator is None or self.archive_x.shape[0] == 0:
                self._archive = []
            else:
                self._archive = _solutions(self._evaluator, self.archive_x)
        return self._archive

    def select(self, weighting: Weighting | None = None, *, certified: bool = True) -> Solution:
        """The Pareto-set member best for ``weighting`` (default: the problem's), feasible first; with
        ``certified`` the first in that order that passes the dense certification, retimed when the settings
        ask it (:attr:`PlannerSettings.retime`). Raises InfeasibleError."""
        lam = np.asarray((weighting or self.problem.weighting).preference)
        dec = self.decomposition
        norm = Normaliser(len(OBJECTIVES))
        norm.ideal, norm.nadir = self.ideal, self.nadir
        f = np.array([[s.objectives[k] for k in OBJECTIVES] for s in self.pareto_set])
        g = dec(norm(f), lam)
        viol = np.array([s.violation for s in self.pareto_set])
        order = np.lexsort((g, viol > 0))
        for i in order:
            sol = self.pareto_set[i]
            if not sol.feasible:
                break
            if not certified:
                return sol
            if self.settings["planner"].get("retime", False):
                key = (int(i), tuple(float(v) for v in lam))
                if key not in self._retimed:
                    self._retimed[key] = retimed_choice(
                        sol, self.problem, dec, norm.ideal, norm.nadir, lam,
                        Resolution(**self.settings["planner"]["resolution"]))
                if self._retimed[key] is not None:
                    return self._retimed[key]  # type: ignore[return-value]
            if sol.certificate is None:
                sol = _with_certificate(sol, self.problem, Resolution(**self.settings["planner"]["resolution"]))
                self.pareto_set[i] = sol
            if sol.certificate is not None and sol.certificate.ok:
                return sol
        shown = tuple(round(float(v), 3) for v in lam)
        raise InfeasibleError(f"{self.problem.name}: no member of the Pareto set for weighting {shown} is "
                              f"{'certified' if certified else 'feasible'}")


def _solutions(evaluator: Evaluator, x: Array, weights: Array | None = None) -> list[Solution]:
    """Solutions (objectives, constraint figures, trajectory) of decision vectors x (B, n)."""
    ev = evaluator.evaluate(x)
    trajectories = evaluator.trajectories(x)
    return [Solution(
        x=x[i].copy(),
        objectives={k: float(ev.objectives[i, j]) for j, k in enumerate(OBJECTIVES)},
        violation=float(ev.violation[i]),
        violation_parts={k: float(ev.parts[i, j]) for j, k in enumerate(evaluator.columns)},
        body_torque_integral=float(ev.body_torque_integral[i]),
        shaft_energy_j=float(ev.shaft_energy_j[i]),
        trajectory=trajectories[i],
        weights=None if weights is None else tuple(float(w) for w in weights[i]),
    ) for i in range(len(ev))]


def _with_certificate(sol: Solution, problem: MissionProblem, resolution: Resolution) -> Solution:
    from dataclasses import replace

    return replace(sol, certificate=certify(sol.trajectory, problem, resolution=resolution))


class MissionSwarmProblem:
    """Adapts a MissionProblem + Evaluator to the swarm's interface (objectives are the relaxed z)."""

    def __init__(self, problem: MissionProblem, evaluator: Evaluator) -> None:
        self.problem, self.evaluator = problem, evaluator
        self.lower, self.upper = evaluator.space.lower, evaluator.space.upper

    def evaluate_batch(self, x: Array) -> tuple[Array, Array]:
        ev = self.evaluator.evaluate(x)
        return ev.relaxed, ev.violation

    def initial_guesses(self) -> Array:
        return initial_guesses(self.problem, self.evaluator)


AUTO_SAMPLES = (96, 512)
"""Bounds on the sample count that :func:`swarm_sampling` chooses."""
ROUTE_FACTOR = 1.2
"""Assumed ratio of a flown route to its shortest-path bound (the swarm's routes end at <= 1.17 on the
benchmark suite), which also absorbs a path parameter that is not quite arc length."""


def seed_legs(problem: MissionProblem, inflation_m: float) -> SeedRoutes:
    """Candidate routes for the swarm's initial guesses (:func:`uavplan.seeding.seed_routes`) and the length (m) of
    the shortest, the route length the sample count is chosen for."""
    return seed_routes(problem, inflation_m)


def swarm_sampling(problem: MissionProblem, planner: PlannerSettings, route_bound_m: float | None = None
                   ) -> tuple[int, float, int]:
    """Samples per candidate, clearance margin (m) for the swarm, and the count the chord rule alone asks.

    A straight chord of length ds between two samples that both clear every obstacle by D = r + m stays at
    least sqrt(D^2 - ds^2 / 4) from each obstacle point (each point of an obstacle is >= D from both ends), so
    the chord keeps the safety radius r whenever ds <= 2 sqrt(2 r m + m^2) (0.22 m for r = 0.3 m, m = 2 cm).
    The samples are even in tau, so they are furthest apart at the time law's peak rate:
    ds = peak_rate * L / (M - 1), with L the flown length, taken as ROUTE_FACTOR x the shortest-path bound
    ``route_bound_m`` (default: the straight route). With ``planner.n_samples`` None, M is the smallest count
    meeting the bound, clamped to AUTO_SAMPLES; where the clamp leaves ds too large, the margin is raised to
    sqrt(r^2 + ds^2 / 4) - r instead. An explicit ``n_samples`` is kept, and so is a margin already large
    enough. (The arc leaves its chord by the sagitta ds^2 / (8 R) at curvature radius R, under 1 mm for
    ds = 0.22 m and R >= 6 m; the dense certificate checks the rest.)
    """
    r, m = problem.safety_radius_m, planner.clearance_margin_m
    if route_bound_m is None:
        route_bound_m = float(np.sum(np.linalg.norm(np.diff(problem.route[:, :3], axis=0), axis=1)))
    length = ROUTE_FACTOR * route_bound_m * planner.law().peak_rate
    n = planner.n_samples
    ds_max = 2.0 * np.sqrt(2.0 * r * m + m * m)
    chord = int(np.ceil(length / ds_max) + 1) if ds_max > 0 else AUTO_SAMPLES[1]
    if n is None:
        n = int(np.clip(chord, *AUTO_SAMPLES))
        ds = length / (n - 1)
        m = max(m, float(np.sqrt(r * r + 0.25 * ds * ds) - r))
    return n, m, chord


def initial_guesses(problem: MissionProblem, evaluator: Evaluator, legs: SeedRoutes | None = None) -> Array:
    """Decision vectors from each candidate route (:func:`seed_legs`: around the obstacles' horizontal sections,
    over or under them in vertical sections, and the straight legs), each at a few t_f: the free knots between
    two fixed knots (start, via points, goal) sit evenly along that leg's route. ``legs``: :func:`seed_legs` at
    the evaluator's clearance, if already computed."""
    space = evaluator.space
    if legs is None:
        legs = seed_legs(problem, problem.safety_radius_m + evaluator.clearance_margin_m)
    out = []
    v_xy = min(problem.v_max_mps[0], problem.v_max_mps[1])
    fixed = space.fixed_index
    for route in legs.candidates:
        wp = space.base.copy()
        length = 0.0
        for j, poly in enumerate(route):  # free knots between fixed knots j and j + 1, evenly along the leg
            inner = np.arange(fixed[j] + 1, fixed[j + 1])
            frac = (inner - fixed[j]) / (fixed[j + 1] - fixed[j])
            if inner.size:
                wp[inner, :3] = resample_polyline(poly, frac)
            length += float(np.sum(np.linalg.norm(np.diff(poly[:, :2], axis=0), axis=1)))
        t_nom = max(length, 1e-3) * evaluator.time_law.peak_rate / v_xy
        for factor in (1.15, 1.4, 2.0):
            if evaluator.adaptive:
                # at 1.0, 1.2 and 1.7 x t_v: warped, with ramps of 30 % of t_f and of 1.5 s (about what the
                # minimum-time OCP's ramps to 2 m/s last on the Table 1 airframe); and the cruise law itself
                # (30 %, no warp) at the t_f the cruise law's own guesses take
                k = factor ** 1.5 * 0.85
                for rho in (0.3, float(np.clip(1.5 / max(t_nom, 1e-3), 0.01, 0.5))):
                    out.append(np.clip(space.encode(wp[space.free_index], k, (np.log(rho), 1.0)), space.lower,
                                       space.upper))
                out.append(np.clip(space.encode(wp[space.free_index], factor, (np.log(0.3), 0.0)), space.lower,
                                   space.upper))
                if factor == 2.0:  # and the slowest cruise-law plan, where the harshness corner lies
                    out.append(np.clip(space.encode(wp[space.free_index], space.upper[-1], (np.log(0.3), 0.0)),
                                       space.lower, space.upper))
                continue
            else:
                x = space.encode(wp[space.free_index], float(np.clip(t_nom * factor, space.lower[-1],
                                                                      space.upper[-1])))
            out.append(np.clip(x, space.lower, space.upper))
    return np.asarray(out)


REFINE_ROUNDS = (((0.75, 1.0, 1.33), (0.92, 0.96, 1.0)), ((0.88, 1.0, 1.14), (0.97, 0.985, 1.0, 1.015)))
"""The adaptive laws' refinement grid per round: factors on the ramp fraction rho and on the time factor k."""


def refine_time_laws(swarm_problem: MissionSwarmProblem, outcome: SwarmOutcome, weights: Array,
                     decomposition: WorstCaseDecomposition, archive_size: int) -> SwarmOutcome:
    """Each subproblem's best with its adaptive law refined: a small grid of ramp fractions and time factors
    around it (REFINE_ROUNDS, the second round around the first's best), every candidate evaluated in one batch
    per round and the best for that subproblem kept (feasible first, then its g under the swarm's final
    normalisation). The swarm's waypoints stay; what a particle swarm finds slowly in these two coordinates
    (how close to the limits, how long the ramps) a grid finds in two batches. Feasible candidates also enter
    the front."""
    ev = swarm_problem.evaluator
    space = ev.space
    i_rho, i_k = space.n_dims - 1 - space.n_law, space.n_dims - 1
    norm = Normaliser(len(OBJECTIVES))
    norm.ideal, norm.nadir = outcome.ideal, outcome.nadir
    x, f, v = outcome.x.copy(), outcome.objectives.copy(), outcome.violation.copy()
    m = x.shape[0]
    new_x, new_f = [outcome.archive_x], [outcome.archive_objectives]
    for rho_f, k_f in REFINE_ROUNDS:
        # (G, 2): ln-rho offset, k factor; not (1, 1), the incumbent itself (evaluated again in another batch it
        # could differ in the last bit and enter the front as a near-duplicate)
        grid = np.array([(np.log(a), b) for a in rho_f for b in k_f if (a, b) != (1.0, 1.0)])
        cand = np.repeat(x, grid.shape[0], axis=0)
        cand[:, i_rho] += np.tile(grid[:, 0], m)
        cand[:, i_k] *= np.tile(grid[:, 1], m)
        cand = np.clip(cand, space.lower, space.upper)
        cf, cv = swarm_problem.evaluate_batch(cand)
        ok = cv == 0
        new_x.append(cand[ok])
        new_f.append(cf[ok])
        if np.any(ok):  # as in the swarm: the ideal point moves with what is found (|f - o*| in g)
            norm.observe(cf[ok])
        g = decomposition(norm(cf), np.repeat(weights, grid.shape[0], axis=0))
        for j in range(m):
            sl = slice(j * grid.shape[0], (j + 1) * grid.shape[0])
            key = np.where(cv[sl] == 0, g[sl], np.inf)
            best = int(np.argmin(key)) if np.isfinite(key).any() else int(np.argmin(cv[sl]))
            g_old = float(decomposition(norm(f[j:j + 1]), weights[j:j + 1])[0])
            if (cv[sl][best] == 0 and (v[j] > 0 or key[best] < g_old)) or (v[j] > 0 and cv[sl][best] < v[j]):
                x[j], f[j], v[j] = cand[sl][best], cf[sl][best], cv[sl][best]
    archive = NondominatedArchive(archive_size, space.n_dims, len(OBJECTIVES))
    archive.update(np.vstack(new_x), np.vstack(new_f))
    norm.set_nadir(f[v == 0] if np.any(v == 0) else f)
    return replace(outcome, x=x, objectives=f, violation=v, archive_x=archive.x.copy(),
                   archive_objectives=archive.f.copy(), ideal=norm.ideal.copy(), nadir=norm.nadir.copy())


def make_evaluator(problem: MissionProblem, planner: PlannerSettings, legs: SeedRoutes | None = None) -> Evaluator:

    """The swarm's objective function for ``problem`` under ``planner`` (samples and margin by
    :func:`swarm_sampling`, with the shortest-path bound of ``legs`` (default: computed) as the route)."""
    if legs is None and planner.n_samples is None:
        legs = seed_legs(problem, problem.safety_radius_m + planner.clearance_margin_m)
    n, margin, chord = swarm_sampling(problem, planner, None if legs is None else legs[2])
    return Evaluator(problem, planner.path_model(len(problem.via)), planner.law(), n_waypoints=planner.n_waypoints,
                     n_samples=n, clearance_margin_m=margin, limit_margin=planner.limit_margin,
                     chord_samples=chord if planner.n_samples is None else None,
                     search_scale=planner.search_scale, search_include=None if legs is None else legs.points())


def minimize(problem: MissionProblem, algorithm: DecompositionPSO | None = None,
             termination: Termination | None = None, *, seed: int = 0,
             planner: PlannerSettings | None = None) -> PlanResult:
    """Plan ``problem``: returns the approximate Pareto set, the solution selected for the problem's weighting
    (certified on a dense grid), the convergence history, the seed and settings. Same seed, same plan."""
    t0 = time.perf_counter()
    algorithm = algorithm or DecompositionPSO()
    termination = termination or MaxIterations()
    planner = planner or PlannerSettings()
    check_params("minimize", {"seed": seed}, {"seed": Interval(int, 0, None)})
    path = planner.path_model(len(problem.via))
    weights = subproblem_weights(algorithm.n_subproblems, problem.weighting.preference)
    decomposition = WorstCaseDecomposition(problem.weighting.alpha)
    rng = np.random.default_rng(seed)
    t1 = time.perf_counter()
    legs = seed_legs(problem, problem.safety_radius_m + planner.clearance_margin_m)
    t_legs = time.perf_counter()
    evaluator = make_evaluator(problem, planner, legs)
    swarm_problem = MissionSwarmProblem(problem, evaluator)
    t1 += time.perf_counter() - t_legs  # the evaluator is setup, the legs are seeding
    guesses = initial_guesses(problem, evaluator, legs)
    swarm_problem.initial_guesses = lambda: guesses  # type: ignore[method-assign]
    t2 = time.perf_counter()
    # One BLAS thread in the swarm: its products are thin ((5 M, n_knots) @ (n_knots, 4 B)) and memory bound, so
    # extra threads only contend (on 2 shared cores a 213-sample swarm took 2.6 s threaded, 1.2 s on one).
    with threadpool_limits(1, user_api="blas"):
        outcome = algorithm.run(swarm_problem, weights, decomposition, termination, rng)
        if evaluator.adaptive and np.any(outcome.violation == 0):
            outcome = refine_time_laws(swarm_problem, outcome, weights, decomposition, algorithm.archive_size)
    t3 = time.perf_counter()
    swarm_eval = evaluator.eval_time_s

    pareto = _solutions(evaluator, outcome.x, weights)
    settings = {"algorithm": algorithm.settings(), "termination": asdict(termination),  # type: ignore[call-overload]
                "planner": asdict(planner), "path": path.settings(), "weights": weights.tolist(),
                "sampling": {"n_samples": evaluator.n_samples, "clearance_margin_m": evaluator.clearance_margin_m},
                "alpha": decomposition.alpha, "aging": problem.aging.settings()}
    result = PlanResult(
        success=False, status=Status.INFEASIBLE, message="", pareto_set=pareto, selected=None,
        history=outcome.history, seed=seed, settings=settings, n_evaluations=evaluator.evaluations,
        wall_time_s=0.0, ideal=outcome.ideal, nadir=outcome.nadir, problem=problem, decomposition=decomposition,
        archive_x=outcome.archive_x, _evaluator=evaluator,
    )
    if any(s.feasible for s in pareto):
        try:
            result.selected = result.select()
            result.success, result.status = True, Status.CERTIFIED
        except InfeasibleError:
            result.status = Status.NOT_CERTIFIED
    t4 = time.perf_counter()
    result.message = result.status.message
    if result.status is Status.NOT_CERTIFIED:
        reasons = sorted({r for s in result.pareto_set if s.certificate is not None for r in s.certificate.reasons})
        result.message += f" ({'; '.join(reasons)})"
    elif not result.success:
        from .diagnosis import binding

        worst = min(pareto, key=lambda s: s.violation)
        parts = ", ".join(f"{k} {v:.3g}" for k, v in worst.violation_parts.items() if v > 0)
        clause = binding(problem, evaluator, worst.trajectory, worst.violation_parts, worst.shaft_energy_j)
        result.message += f": {clause} (least-violating candidate: {parts})"
    result.wall_time_s = time.perf_counter() - t0
    result.timings_s = {"setup": t1 - t0, "seeding": t2 - t1, "swarm": t3 - t2, "swarm_evaluation": swarm_eval,
                        "selection_certification": t4 - t3}
    return result


def retimed_choice(sol: Solution, problem: MissionProblem, decomposition: WorstCaseDecomposition,
                   ideal: Array, nadir: Array, preference: Array, resolution: Resolution,
                   settings: RetimeSettings | None = None) -> Solution | None:
    """The selected member ``sol`` retimed (:func:`uavplan.retime.retime`), as a certified :class:`Solution` with its
    objectives recomputed, or None when the original should stay.

    The retimed plans and the original are scored on one grid (:class:`uavplan.scoring.TrajectoryScorer`) and
    compared by the worst-case decomposition g for ``preference`` under the run's normalisation (its ideal
    point and nadir moved to cover them): a retimed plan flies faster and usually on less energy, but harsher
    and with more rotor wear, and a weighting that values those may keep the original. A quick retiming (the
    first kernel, no growth) is compared first, and only when it wins does the full one run (every kernel,
    growth) and the better of the two by g count. The winner is certified densely; when the original wins or
    the winner fails the certificate, None (the caller certifies the original as before)."""
    from .scoring import TrajectoryScorer

    orig = sol.trajectory
    cfg = settings or RetimeSettings()
    scorer = TrajectoryScorer(problem, n_samples=SCORE_SAMPLES)

    def g_of(trajs: list[Trajectory]) -> tuple[Array, Evaluation]:
        ev = scorer.score(trajs)
        norm = Normaliser(ev.objectives.shape[1])
        norm.ideal = np.minimum(np.asarray(ideal, float), ev.objectives.min(axis=0))
        norm.nadir = np.maximum(np.asarray(nadir, float), ev.objectives.max(axis=0))  # the span covers all
        return decomposition(norm(ev.objectives), preference), ev

    # a quick retiming first (one kernel, no growth): when even that does not beat the original, stop there
    quick = retime(orig, problem, replace(cfg, kernels=cfg.kernels[:1], grow_passes=0))
    if quick.trajectory is None or not quick.t_f_s < orig.t_f:
        return None
    g, _ = g_of([orig, quick.trajectory])
    if not g[1] < g[0]:
        return None
    full = retime(orig, problem, cfg)
    options = [quick] + ([full] if full.trajectory is not None and full.t_f_s < quick.t_f_s else [])
    g, ev = g_of([orig] + [r.trajectory for r in options])  # type: ignore[misc]
    best = int(np.argmin(g))
    if best == 0:
        return None
    rt = options[best - 1]
    fast = rt.trajectory
    assert fast is not None
    cert = certify(fast, problem, resolution=resolution)
    if not cert.ok:
        return None
    names = list(sol.objectives)
    return replace(sol, trajectory=fast, objectives={k: float(ev.objectives[best, j]) for j, k in enumerate(names)},
                   violation=0.0, violation_parts={k: 0.0 for k in sol.violation_parts},
                   body_torque_integral=float(ev.body_torque_integral[best]),
                   shaft_energy_j=float(ev.shaft_energy_j[best]), certificate=cert,
                   retiming=replace(rt, screening=None))
