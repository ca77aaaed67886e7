"""Worst-case decomposition (eq. 19-21): hand computations, Pareto dominance, and the subproblem weights."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavplan import ParameterError, WorstCaseDecomposition, subproblem_weights
from uavplan.decomposition import Normaliser, das_dennis

N_OBJ = 5
unit = st.floats(0.0, 10.0, allow_nan=False, allow_infinity=False)
vec = st.lists(unit, min_size=N_OBJ, max_size=N_OBJ).map(np.array)
# lambda bounded away from 0 and increments of at least 1e-3 on one objective: the strict gain in g is then
# >= (1 - alpha) lambda_i 1e-6 >= 1e-11, well above the round-off of g (<= 5e-14 for g <= 500)
lam_s = st.lists(st.floats(1e-3, 1.0), min_size=N_OBJ, max_size=N_OBJ).map(np.array)


@settings(max_examples=300, deadline=None)
@given(ideal=vec, a_off=vec, inc=vec, bump=st.integers(0, N_OBJ - 1), lam=lam_s, alpha=st.floats(0.0, 0.99))
def test_strict_pareto_dominance_is_respected(ideal, a_off, inc, bump, lam, alpha):
    a = ideal + a_off
    inc = inc.copy()
    inc[bump] = max(inc[bump], 1e-3)
    b = a + inc  # b >= a componentwise, b != a: a dominates b
    g = WorstCaseDecomposition(alpha)
    assert g(a, lam, ideal) < g(b, lam, ideal)


@settings(max_examples=200, deadline=None)
@given(ideal=vec, a_off=vec, inc=vec, lam=st.lists(st.floats(0.0, 1.0), min_size=N_OBJ, max_size=N_OBJ),
       alpha=st.floats(0.0, 1.0))
def test_weak_dominance_for_any_alpha_and_weights(ideal, a_off, inc, lam, alpha):
    a = ideal + a_off
    g = WorstCaseDecomposition(alpha)
    assert g(a, np.array(lam), ideal) <= g(a + inc, np.array(lam), ideal)


def test_alpha_one_is_the_weighted_chebyshev_distance():
    f, o, lam = np.array([3.0, 1.0, 4.0]), np.array([1.0, 2.0, 0.5]), np.array([0.2, 0.5, 0.3])
    # |f - o| = (2, 1, 3.5); lambda |f - o| = (0.4, 0.5, 1.05)
    assert WorstCaseDecomposition(1.0)(f, lam, o) == pytest.approx(1.05, rel=1e-15)
    # alpha = 0: sum lambda |f - o|^2 = 0.2 * 4 + 0.5 * 1 + 0.3 * 12.25 = 4.975
    assert WorstCaseDecomposition(0.0)(f, lam, o) == pytest.approx(4.975, rel=1e-15)
    assert WorstCaseDecomposition(0.25)(f, lam, o) == pytest.approx(0.25 * 1.05 + 0.75 * 4.975, rel=1e-15)


def test_broadcasts_particles_against_subproblems(rng):
    f = rng.random((7, 1, N_OBJ))
    w = rng.random((1, 3, N_OBJ))
    g = WorstCaseDecomposition(0.5)(f, w)
    assert g.shape == (7, 3)
    for i in range(7):
        for j in range(3):
            dev = f[i, 0]
            hand = 0.5 * np.max(w[0, j] * dev) + 0.5 * np.sum(w[0, j] * dev**2)
            assert g[i, j] == pytest.approx(hand, rel=1e-14)


def test_alpha_is_validated():
    with pytest.raises(ParameterError, match=r"The 'alpha' parameter of WorstCaseDecomposition must be a float in "
                                             r"the range \[0\.0, 1\.0\]\. Got 1\.5 instead\."):
        WorstCaseDecomposition(1.5)


# ---- subproblem weights ----------------------------------------------------------------------------------------
prefs = st.lists(st.floats(0.0, 10.0), min_size=N_OBJ, max_size=N_OBJ).filter(lambda v: sum(v) > 1e-3)


@settings(max_examples=60, deadline=None)
@given(m=st.integers(1, 60), pref=prefs)
def test_subproblem_weights_are_distinct_simplex_points(m, pref):
    w = subproblem_weights(m, pref)
    assert w.shape == (m, N_OBJ)
    assert np.all(w >= 0)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)  # normalised, round-off only
    p = np.asarray(pref) / np.sum(pref)
    np.testing.assert_allclose(w[0], p, rtol=1e-15, atol=1e-17)
    d = np.linalg.norm(w[:, None] - w[None], axis=-1) + np.eye(m)
    assert d.min() > 1e-9  # no duplicate subproblem


def test_subproblem_weights_cover_every_corner():
    w = subproblem_weights(8, [0.2] * 5)
    # after the preference, one near-corner vector per objective: 0.96 on it, 0.01 elsewhere
    for i in range(5):
        corner = np.full(5, 0.01)
        corner[i] = 0.96
        assert np.min(np.linalg.norm(w - corner, axis=1)) < 1e-12
    assert np.all(w[1:] > 0)  # strictly positive lambdas beyond the preference: strict Pareto dominance


def test_two_objective_weights():
    w = subproblem_weights(5, [1.0, 3.0])
    np.testing.assert_allclose(w[0], [0.25, 0.75], rtol=1e-15)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)
    assert len({tuple(r) for r in w.round(12)}) == 5


def test_das_dennis_counts():
    # number of compositions of `divisions` into n_obj non-negative parts: C(div + n - 1, n - 1)
    from math import comb

    for n, div in [(2, 4), (3, 5), (5, 3)]:
        pts = das_dennis(n, div)
        assert pts.shape == (comb(div + n - 1, n - 1), n)
        np.testing.assert_allclose(pts.sum(axis=1), 1.0, atol=1e-15)
        assert len({tuple(r) for r in pts}) == pts.shape[0]


def test_normaliser_maps_ideal_to_zero_and_nadir_to_one():
    norm = Normaliser(3)
    f = np.array([[1.0, 10.0, 5.0], [3.0, 20.0, 5.0], [2.0, 30.0, 5.0]])
    norm.observe(f)
    norm.set_nadir(f)
    out = norm(f)
    np.testing.assert_allclose(out[:, 0], [0.0, 1.0, 0.5], atol=1e-15)
    np.testing.assert_allclose(out[:, 1], [0.0, 0.5, 1.0], atol=1e-15)
    # a constant objective has no span: it is scaled by its own size instead of dividing by zero
    np.testing.assert_allclose(out[:, 2], 0.0, atol=1e-15)
    assert np.all(np.isfinite(out))


def test_single_objective_weights_are_the_preference():
    np.testing.assert_array_equal(subproblem_weights(1, [1.0]), [[1.0]])


@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_zero_preference_is_rejected():
    with pytest.raises(ParameterError, match="preference"):
        subproblem_weights(3, [0.0, 0.0, 0.0, 0.0, 0.0])
