"""Decomposition PSO on problems with known optima, written here; feasibility first; reproducibility."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import scipy.optimize

from uavplan import (
    DecompositionPSO,
    MaxEvaluations,
    MaxIterations,
    ParameterError,
    WorstCaseDecomposition,
    subproblem_weights,
)
from uavplan.decomposition import Normaliser

SEEDS = [0, 1, 2, 3, 4]


class BoxProblem:
    """A test problem in the swarm's interface: a box, batched objectives (B, k) and violation (B,)."""

    def __init__(self, objectives: Callable[[np.ndarray], np.ndarray], lower, upper,
                 violation: Callable[[np.ndarray], np.ndarray] | None = None, guesses=None) -> None:
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self._f, self._v = objectives, violation
        self._guesses = np.empty((0, self.lower.size)) if guesses is None else np.atleast_2d(guesses)
        self.n_calls = 0

    def evaluate_batch(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        assert np.all(x >= self.lower) and np.all(x <= self.upper)  # the swarm stays in the box
        self.n_calls += x.shape[0]
        f = self._f(x)
        f = f[:, None] if f.ndim == 1 else f
        v = np.zeros(x.shape[0]) if self._v is None else self._v(x)
        return f, v

    def initial_guesses(self) -> np.ndarray:
        return self._guesses


def sphere(x):
    return np.sum((x - 0.7) ** 2, axis=1)  # optimum 0 at x* = 0.7 (off the box centre)


def rosenbrock(x):
    return np.sum(100.0 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1.0 - x[:, :-1]) ** 2, axis=1)  # 0 at x* = 1


def run(problem, weights, iters, seed, n_particles=40, alpha=0.5, **kw):
    pso = DecompositionPSO(n_particles=n_particles, n_subproblems=weights.shape[0], **kw)
    return pso.run(problem, weights, WorstCaseDecomposition(alpha), MaxIterations(iters), np.random.default_rng(seed))


ONE = np.ones((1, 1))


@pytest.mark.parametrize("n", [2, 3, 4])
def test_sphere_optimum(n):
    for seed in SEEDS:
        out = run(BoxProblem(sphere, [-5.0] * n, [5.0] * n), ONE, 150, seed)
        # a convex bowl: 150 iterations of 40 particles contract far below 1e-10 (|x - x*| = sqrt(f) < 1e-5)
        assert out.objectives[0, 0] < 1e-10
        np.testing.assert_allclose(out.x[0], 0.7, atol=1e-5)
        assert out.violation[0] == 0.0


def test_rosenbrock_2d_optimum():
    for seed in SEEDS:
        out = run(BoxProblem(rosenbrock, [-2.0, -2.0], [2.0, 2.0]), ONE, 200, seed)
        assert out.objectives[0, 0] < 1e-6
        # in the curved valley f ~ (1 - x)^2 / 4 near x*: f < 1e-6 keeps x within a few 1e-3
        np.testing.assert_allclose(out.x[0], 1.0, atol=1e-2)


@pytest.mark.parametrize(("n", "particles", "iters"), [(3, 48, 400), (4, 64, 500)])
def test_rosenbrock_reaches_the_global_valley(n, particles, iters):
    """In 4-D Rosenbrock has a local minimum near (-0.78, 0.61, 0.38, 0.15) with f = 3.70: f < 0.1 means the
    swarm found the global valley and descended it towards f* = 0."""
    for seed in SEEDS:
        out = run(BoxProblem(rosenbrock, [-2.0] * n, [2.0] * n), ONE, iters, seed, n_particles=particles)
        assert out.objectives[0, 0] < 0.1
        assert np.all(out.x[0] > 0.5)  # on the x* = (1, ..., 1) side of the valley


def test_constrained_optimum_is_found_from_the_feasible_side():
    """min x^2 + y^2 subject to x + y >= 1 (through the violation): the optimum is (0.5, 0.5), f* = 0.5."""
    def violation(x):
        return np.maximum(1.0 - x[:, 0] - x[:, 1], 0.0)

    for seed in SEEDS:
        out = run(BoxProblem(lambda x: np.sum(x**2, axis=1), [-3.0, -3.0], [3.0, 3.0], violation), ONE, 200, seed)
        assert out.violation[0] == 0.0  # feasibility first: never trade feasibility for a lower objective
        assert out.x[0].sum() >= 1.0
        assert 0.5 <= out.objectives[0, 0] < 0.5 + 1e-3  # f* = 0.5 is a lower bound on any feasible point
        np.testing.assert_allclose(out.x[0], 0.5, atol=0.03)  # f - f* = |x - x*|^2 + ... < 1e-3


def test_infeasible_everywhere_returns_the_least_violating():
    prob = BoxProblem(lambda x: x[:, 0], [0.0], [1.0], violation=lambda x: 2.0 - x[:, 0])  # x >= 2 impossible
    out = run(prob, ONE, 60, 0)
    assert out.violation[0] > 0
    np.testing.assert_allclose(out.x[0], 1.0, atol=1e-6)  # the least violating point is the upper bound


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bi_objective_subproblem_bests_are_pareto_optimal(seed):
    """f1 = x^2, f2 = (x - 2)^2 on [-5, 5]: the Pareto set is [0, 2]; each subproblem's best should minimise
    its scalarisation under the swarm's final normalisation, computed here with scipy."""
    weights = subproblem_weights(6, [0.5, 0.5])
    prob = BoxProblem(lambda x: np.column_stack([x[:, 0] ** 2, (x[:, 0] - 2.0) ** 2]), [-5.0], [5.0])
    out = run(prob, weights, 100, seed, n_particles=30)
    x = out.x[:, 0]
    assert np.all(x >= -1e-6) and np.all(x <= 2 + 1e-6)  # a point outside [0, 2] is dominated by 0 or 2
    assert np.all(out.violation == 0)
    g = WorstCaseDecomposition(0.5)
    norm = Normaliser(2)
    norm.ideal, norm.nadir = out.ideal, out.nadir
    for i, lam in enumerate(weights):
        def scalar(t, lam=lam):
            return float(g(norm(np.array([[t * t, (t - 2.0) ** 2]])), lam)[0])

        best = scipy.optimize.minimize_scalar(scalar, bounds=(0.0, 2.0), method="bounded",
                                              options={"xatol": 1e-9}).x  # g is convex in x: unique minimum
        # the normalisation moves during the run; the last update shifts the optimum by far less than 1e-2
        assert abs(x[i] - best) < 1e-2, (lam, x[i], best)
    order = np.argsort(-weights[:, 0])  # more weight on f1 = x^2 pulls x towards 0
    assert np.all(np.diff(x[order]) > 0)
    assert x[0] == pytest.approx(1.0, abs=1e-3)  # the balanced preference: symmetric problem, optimum at 1


def test_same_seed_same_outcome():
    prob = BoxProblem(rosenbrock, [-2.0] * 3, [2.0] * 3)
    w = np.ones((3, 1))  # three identical single-objective subproblems
    a, b = run(prob, w, 30, 11), run(prob, w, 30, 11)
    for field in ("x", "objectives", "violation", "all_x", "all_objectives", "all_violation", "ideal", "nadir"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    np.testing.assert_array_equal(a.history.best_g, b.history.best_g)
    c = run(prob, w, 30, 12)
    assert not np.array_equal(a.all_x, c.all_x)


def test_history_is_monotone_and_counts_evaluations():
    prob = BoxProblem(sphere, [-5.0] * 3, [5.0] * 3)
    out = DecompositionPSO(n_particles=20, n_subproblems=1).run(prob, ONE, WorstCaseDecomposition(0.5),
                                                                 MaxEvaluations(400), np.random.default_rng(0))
    h = out.history
    assert h.evaluations[-1] == prob.n_calls == 400  # 20 initial + 19 iterations x 20
    np.testing.assert_array_equal(h.evaluations, 20 * np.arange(1, 21))
    best_f = h.best_objectives[:, 0, 0]
    assert np.all(np.diff(best_f) <= 0)  # a personal best never gets worse, so neither does the swarm's best
    np.testing.assert_array_equal(h.feasible_share, 1.0)


def test_initial_guess_is_used():
    x_star = np.full(3, 0.7)
    prob = BoxProblem(sphere, [-5.0] * 3, [5.0] * 3, guesses=x_star)
    out = run(prob, ONE, 0, 0)  # no iterations: only the initial swarm, which contains the guess verbatim
    assert out.objectives[0, 0] == 0.0
    np.testing.assert_array_equal(out.x[0], x_star)


def test_bad_settings():
    with pytest.raises(ParameterError, match=r"n_subproblems \(10\) must not exceed n_particles \(5\)"):
        DecompositionPSO(n_particles=5, n_subproblems=10)
    with pytest.raises(ParameterError, match=r"The 'n_particles' parameter of DecompositionPSO must be an int in "
                                             r"the range \[2, 100000\]\. Got 1 instead\."):
        DecompositionPSO(n_particles=1, n_subproblems=1)
    with pytest.raises(ParameterError, match=r"The 'velocity_clamp' parameter of DecompositionPSO must be a float "
                                             r"in the range \(0\.0, 1\.0\]\. Got 0\.0 instead\."):
        DecompositionPSO(velocity_clamp=0.0)
