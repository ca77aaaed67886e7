"""A particle swarm that solves all subproblems of a decomposition jointly, in one vectorised swarm.

Update (Shi & Eberhart 1998, as in [2]): v <- w v + c1 r1 (p_best - x) + c2 r2 (g_best - x), x <- x + v,
|v| clamped per dimension to ``velocity_clamp`` x the search range, w decreasing linearly over the run.
Each particle belongs to one subproblem (round robin). A subproblem's g_best is the best personal best of the
*whole* swarm under that subproblem's scalar objective, so subproblems share what any particle finds.
Constraints: feasibility first (Deb 2000): a candidate with zero violation beats any with violation; two with
violation compare by violation; two feasible ones by the subproblem's g.
Beside the swarm, every feasible candidate evaluated is offered to an external non-dominated archive
(:class:`uavplan.front.NondominatedArchive`, bounded by crowding distance), the run's approximation of the front.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass
from typing import Any, ClassVar, Protocol

import numpy as np
from numpy.typing import NDArray

from ._validation import Interval, check_params
from .decomposition import Normaliser, WorstCaseDecomposition
from .errors import ParameterError
from .front import NondominatedArchive

Array = NDArray[np.float64]


class SwarmProblem(Protocol):
    """What the swarm needs of a problem: a box, a batched evaluation, optional initial guesses."""

    lower: Array
    upper: Array

    def evaluate_batch(self, x: Array) -> tuple[Array, Array]:
        """x (B, n) -> objectives (B, k) and violation (B,) (0 when feasible)."""
        ...

    def initial_guesses(self) -> Array:
        """(K, n) candidate starting points (K may be 0)."""
        ...


class Termination(ABC):
    @abstractmethod
    def max_iterations(self, n_particles: int) -> int: ...


@dataclass(frozen=True)
class MaxIterations(Termination):
    n: int = 100

    _constraints: ClassVar[dict[str, Interval]] = {"n": Interval(int, 0, None)}

    def __post_init__(self) -> None:
        check_params("MaxIterations", {"n": self.n}, self._constraints)

    def max_iterations(self, n_particles: int) -> int:
        return self.n


@dataclass(frozen=True)
class MaxEvaluations(Termination):
    """Stop after about ``n`` objective evaluations (the initial swarm included)."""

    n: int = 10000

    def __post_init__(self) -> None:
        check_params("MaxEvaluations", {"n": self.n}, {"n": Interval(int, 1, None)})

    def max_iterations(self, n_particles: int) -> int:
        return max(0, self.n // n_particles - 1)


@dataclass(frozen=True)
class History:
    """Per iteration (the initial swarm is row 0)."""

    evaluations: Array  # (I,) cumulative objective evaluations
    best_g: Array  # (I, m) each subproblem's best scalar cost under that iteration's normalisation
    best_objectives: Array  # (I, m, k) objectives of each subproblem's best
    best_violation: Array  # (I, m)
    feasible_share: Array  # (I,) share of personal bests with zero violation


@dataclass(frozen=True)
class SwarmOutcome:
    x: Array  # (m, n) each subproblem's best decision vector
    objectives: Array  # (m, k)
    violation: Array  # (m,)
    all_x: Array  # (P, n) final personal bests
    all_objectives: Array
    all_violation: Array
    ideal: Array
    nadir: Array
    history: History
    archive_x: Array  # (A, n) the non-dominated feasible candidates met during the run
    archive_objectives: Array  # (A, k)


@dataclass(frozen=True)
class DecompositionPSO:
    """Decomposition-based PSO.

    Parameters
    ----------
    n_particles : int, default 48
    n_subproblems : int, default 8 (m-bar)
    inertia : (start, end), default (0.9, 0.4)
    c1, c2 : cognitive and social coefficients, default 1.5 each
    velocity_clamp : float, default 0.25 (fraction of each dimension's range)
    guess_share : float, default 0.25. Share of particles started at (or near) the problem's initial guesses.
    guess_spread : float, default 0.02. Std of the noise around guesses, as a fraction of the range.
    archive_size : int, default 48. Bound on the external non-dominated archive; as many as particles by
        default, so that the front is compared with a population-based peer's at equal set size.
    """

    n_particles: int = 48
    n_subproblems: int = 8
    inertia: tuple[float, float] = (0.9, 0.4)
    c1: float = 1.5
    c2: float = 1.5
    velocity_clamp: float = 0.25
    guess_share: float = 0.25
    guess_spread: float = 0.02
    archive_size: int = 48
    _constraints: ClassVar[dict[str, Interval]] = {
        "n_particles": Interval(int, 2, 100000), "n_subproblems": Interval(int, 1, 1000),
        "c1": Interval(float, 0.0, 4.0), "c2": Interval(float, 0.0, 4.0),
        "velocity_clamp": Interval(float, 0.0, 1.0, closed="right"), "guess_share": Interval(float, 0.0, 1.0),
        "guess_spread": Interval(float, 0.0, 1.0), "archive_size": Interval(int, 1, 100000)}

    def __post_init__(self) -> None:
        check_params("DecompositionPSO", {k: getattr(self, k) for k in self._constraints}, self._constraints)
        if self.n_subproblems > self.n_particles:
            raise ParameterError(f"n_subproblems ({self.n_subproblems}) must not exceed n_particles "
                             f"({self.n_particles})")

    def settings(self) -> dict[str, Any]:
        return asdict(self)

    def run(self, problem: SwarmProblem, weights: Array, decomposition: WorstCaseDecomposition,
            termination: Termination, rng: np.random.Generator) -> SwarmOutcome:
        lo, hi = np.asarray(problem.lower, float), np.asarray(problem.upper, float)
        span = hi - lo
        n_dim, n_p = lo.size, self.n_particles
        m = weights.shape[0]
        sub = np.arange(n_p) % m
        lam = weights[sub]  # (P, k) each particle's own subproblem weights
        n_iter = termination.max_iterations(n_p)

        x = lo + rng.random((n_p, n_dim)) * span
        guesses = np.atleast_2d(problem.initial_guesses())
        n_guess = int(round(self.guess_share * n_p)) if guesses.size else 0
        for i in range(n_guess):
            g = guesses[i % guesses.shape[0]]
            noise = 0.0 if i < guesses.shape[0] else rng.normal(0.0, self.guess_spread, n_dim) * span
            x[i] = np.clip(g + noise, lo, hi)
        vmax = self.velocity_clamp * span
        v = (rng.random((n_p, n_dim)) * 2.0 - 1.0) * 0.1 * vmax

        f, viol = problem.evaluate_batch(x)
        evals = n_p
        norm = Normaliser(f.shape[1])
        norm.observe(f[viol == 0] if np.any(viol == 0) else f)
        norm.set_nadir(f)
        pb_x, pb_f, pb_v = x.copy(), f.copy(), viol.copy()
        archive = NondominatedArchive(self.archive_size, n_dim, f.shape[1])
        archive.update(x[viol == 0], f[viol == 0])

        hist_e, hist_g, hist_f, hist_v, hist_s = [], [], [], [], []

        def subproblem_bests() -> tuple[NDArray[np.intp], Array]:
            g_all = decomposition(norm(pb_f)[:, None, :], weights[None, :, :])  # (P, m)
            feas = pb_v == 0
            key = np.where(feas[:, None], g_all, np.inf)
            idx = np.argmin(key, axis=0)
            none = ~np.isfinite(key[idx, np.arange(m)])
            if np.any(none):
                idx[none] = int(np.argmin(pb_v))
            return idx, g_all[idx, np.arange(m)]

        def record(idx: NDArray[np.intp], g: Array) -> None:
            hist_e.append(evals)
            hist_g.append(g)
            hist_f.append(pb_f[idx])
            hist_v.append(pb_v[idx])
            hist_s.append(float(np.mean(pb_v == 0)))

        gb_idx, gb_g = subproblem_bests()
        record(gb_idx, gb_g)
        w0, w1 = self.inertia
        for it in range(n_iter):
            w = w0 + (w1 - w0) * (it / max(n_iter - 1, 1))
            gb = pb_x[gb_idx][sub]
            r1, r2 = rng.random((n_p, n_dim)), rng.random((n_p, n_dim))
            v = w * v + self.c1 * r1 * (pb_x - x) + self.c2 * r2 * (gb - x)
            np.clip(v, -vmax, vmax, out=v)
            x = x + v
            out = (x < lo) | (x > hi)
            x = np.clip(x, lo, hi)
            v[out] = 0.0

            f, viol = problem.evaluate_batch(x)
            evals += n_p
            feas_new = viol == 0
            if np.any(feas_new):
                norm.observe(f[feas_new])
                archive.update(x[feas_new], f[feas_new])
            elif not np.any(pb_v == 0):
                norm.observe(f)
            g_new = decomposition(norm(f), lam)
            g_old = decomposition(norm(pb_f), lam)
            better = np.where(
                feas_new & (pb_v == 0), g_new < g_old,
                np.where(feas_new, True, np.where(pb_v == 0, False, viol < pb_v)),
            )
            pb_x[better], pb_f[better], pb_v[better] = x[better], f[better], viol[better]
            gb_idx, gb_g = subproblem_bests()
            feas_best = pb_v[gb_idx] == 0
            norm.set_nadir(pb_f[gb_idx][feas_best] if np.any(feas_best) else pb_f[gb_idx])
            record(gb_idx, gb_g)

        return SwarmOutcome(
            x=pb_x[gb_idx].copy(), objectives=pb_f[gb_idx].copy(), violation=pb_v[gb_idx].copy(),
            all_x=pb_x, all_objectives=pb_f, all_violation=pb_v, ideal=norm.ideal.copy(),
            nadir=norm.nadir.copy(),
            history=History(np.asarray(hist_e), np.asarray(hist_g), np.asarray(hist_f), np.asarray(hist_v),
                            np.asarray(hist_s)),
            archive_x=archive.x.copy(), archive_objectives=archive.f.copy(),
        )
