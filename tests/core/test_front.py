"""External non-dominated archive: dominance filter against brute force, bound, extremes, a known front."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavplan import DecompositionPSO, MaxIterations, PlannerSettings, minimize
from uavplan.decomposition import WorstCaseDecomposition, subproblem_weights
from uavplan.front import NondominatedArchive, crowding_distance, nondominated_mask
from uavplan.problem import OBJECTIVES
from uavplan.scenarios import paper_problem


def dominates(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(a <= b) and np.any(a < b))


def brute_front(f: np.ndarray) -> list[int]:
    """Indices of rows no other row dominates, first of duplicates: the definition, one pair at a time."""
    out = []
    for j in range(len(f)):
        if any(dominates(f[i], f[j]) for i in range(len(f))):
            continue
        if any(np.array_equal(f[i], f[j]) for i in range(j)):
            continue
        out.append(j)
    return out


def test_nondominated_mask_matches_the_definition(rng):
    f = rng.integers(0, 4, size=(60, 3)).astype(float)  # small integers: ties and duplicates on purpose
    assert np.flatnonzero(nondominated_mask(f)).tolist() == brute_front(f)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 12))
def test_archive_holds_mutually_non_dominated_members_within_its_bound(seed, capacity):
    rng = np.random.default_rng(seed)
    arch = NondominatedArchive(capacity, n_dim=2, n_obj=3)
    offered = []
    for _ in range(6):
        x = rng.random((10, 2))
        f = np.column_stack([x[:, 0], x[:, 1], 2.0 - x[:, 0] - x[:, 1] + 0.3 * rng.random(10)])
        arch.update(x, f)
        offered.append(f)
        assert 1 <= len(arch) <= capacity
        assert nondominated_mask(arch.f).all()
    allf = np.vstack(offered)
    for fa in arch.f:  # every member was offered (a pruned point may dominate a later member: the bound's cost)
        assert any(np.array_equal(fa, g) for g in allf)


def test_unbounded_archive_is_the_front_of_everything_offered(rng):
    arch = NondominatedArchive(10**6, n_dim=1, n_obj=2)
    offered = []
    for _ in range(5):
        f = rng.random((30, 2))
        arch.update(f[:, :1], f)
        offered.append(f)
    allf = np.vstack(offered)
    expect = allf[brute_front(allf)]
    assert sorted(map(tuple, arch.f)) == sorted(map(tuple, expect))


def test_pruning_keeps_each_objectives_extremes(rng):
    w = rng.dirichlet(np.ones(3), size=200)  # points on the simplex: all mutually non-dominated
    arch = NondominatedArchive(12, n_dim=3, n_obj=3)
    arch.update(w, w)
    assert len(arch) == 12
    for j in range(3):  # crowding distance is infinite at both ends of every objective
        assert arch.f[:, j].min() == w[:, j].min() and arch.f[:, j].max() == w[:, j].max()


def test_crowding_distance_of_an_even_front_is_uniform_inside():
    t = np.linspace(0.0, 1.0, 9)
    d = crowding_distance(np.column_stack([t, 1.0 - t]))
    assert np.isinf(d[[0, -1]]).all()
    np.testing.assert_allclose(d[1:-1], 2 * 2 * 0.125)  # two objectives, each gap 2 x 1/8 of the range


class Schaffer:
    """min (x^2, (x - 2)^2) for x in [-4, 4], feasible only for x <= 1.5: front x in [0, 1.5]."""

    lower, upper = np.array([-4.0]), np.array([4.0])

    def evaluate_batch(self, x):
        return np.column_stack([x[:, 0] ** 2, (x[:, 0] - 2.0) ** 2]), np.maximum(x[:, 0] - 1.5, 0.0)

    def initial_guesses(self):
        return np.empty((0, 1))


def test_swarm_archive_lies_on_the_known_front_and_spans_it():
    w = subproblem_weights(4, (0.5, 0.5))
    out = DecompositionPSO(n_particles=16, n_subproblems=4, archive_size=20).run(
        Schaffer(), w, WorstCaseDecomposition(0.05), MaxIterations(60), np.random.default_rng(3))
    x = out.archive_x[:, 0]
    assert 10 <= x.size <= 20
    assert np.all(x <= 1.5)  # infeasible candidates never enter
    # x < 0 is dominated by (x, 0], so it survives only until the swarm samples there: near 0 at the end
    assert np.all(x > -0.05)
    assert x.min() < 0.05 and x.max() > 1.45  # and to both of its ends
    np.testing.assert_allclose(out.archive_objectives, Schaffer().evaluate_batch(out.archive_x)[0])


def test_paper_archive_covers_the_subproblem_bests():
    res = minimize(paper_problem(), DecompositionPSO(n_particles=24, n_subproblems=4, archive_size=100000),
                   MaxIterations(30), seed=1, planner=PlannerSettings())
    arch = np.array([[s.objectives[k] for k in OBJECTIVES] for s in res.archive])
    assert all(s.feasible for s in res.archive)
    assert nondominated_mask(arch).all()
    # unbounded, the archive weakly dominates every feasible candidate ever evaluated, so each feasible best
    for s in res.pareto_set:
        if s.feasible:
            f = np.array([s.objectives[k] for k in OBJECTIVES])
            assert np.any(np.all(arch <= f * (1 + 1e-9), axis=1))
    assert len(res.archive) > len(res.pareto_set)


def test_default_archive_is_bounded_and_select_still_works(paper_plan):
    assert 1 <= len(paper_plan.archive) <= DecompositionPSO().archive_size
    f = np.array([[s.objectives[k] for k in OBJECTIVES] for s in paper_plan.archive])
    assert nondominated_mask(f).all() and all(s.feasible for s in paper_plan.archive)
    assert paper_plan.select().certificate.ok
