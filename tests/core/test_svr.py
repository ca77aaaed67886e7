"""SVR trajectory: the same dual QP as scikit-learn's SVR, analytic derivatives, the KKT fast path (eq. 26)."""

from __future__ import annotations

import re

import numpy as np
import pytest
import sklearn.svm

from uavplan import ParameterError, SVRTrajectory
from uavplan.svr import SharedKernelSVR, rbf_features

F32_EPS = float(np.finfo(np.float32).eps)


def dataset(seed: int, n: int = 9, spread: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """Random knot times on [0, 8] s at least 0.3 s apart and random values in [-spread, spread]."""
    r = np.random.default_rng(seed)
    t = np.cumsum(0.3 + r.uniform(0.0, 1.2, n))
    t = 8.0 * (t - t[0]) / (t[-1] - t[0])
    return t, r.uniform(-spread, spread, n)


def sklearn_fit(t, f, C, epsilon, sigma):
    return sklearn.svm.SVR(kernel="rbf", C=C, epsilon=epsilon, gamma=1.0 / (2.0 * sigma**2), tol=1e-10,
                           shrinking=False).fit(t[:, None], f)


def ref_beta(ref, n):
    beta = np.zeros(n)
    beta[ref.support_] = ref.dual_coef_[0]
    return beta


def kkt_solve(t, f, sigma):
    """[[K, 1], [1^T, 0]] [beta; b] = [f; 0], built here from the Gaussian kernel."""
    n = t.size
    k = np.exp(-((t[:, None] - t[None, :]) ** 2) / (2 * sigma**2))
    m = np.zeros((n + 1, n + 1))
    m[:n, :n], m[:n, n], m[n, :n] = k, 1.0, 1.0
    sol = np.linalg.solve(m, np.append(f, 0.0))
    return sol[:n], sol[n]


def kernel_predict(tq, t, beta, b, sigma):
    return np.exp(-((tq[:, None] - t[None, :]) ** 2) / (2 * sigma**2)) @ beta + b


# (C, epsilon, sigma_s, what the case exercises); the case label is checked on scikit-learn's own solution
CASES = [
    (10.0, 0.05, 1.0, "tube"),
    (0.5, 0.0, 1.0, "boxes"),
    (1.0, 0.3, 0.7, "boxes+tube"),
    (0.2, 0.1, 1.5, "boxes+tube"),
    (1e3, 0.0, 0.8, "free"),
]


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize(("C", "epsilon", "sigma", "kind"), CASES)
def test_matches_sklearn_svr(seed, C, epsilon, sigma, kind):
    t, f = dataset(seed)
    ours = SVRTrajectory(C=C, epsilon=epsilon, sigma_s=sigma).fit(t, f)
    ref = sklearn_fit(t, f, C, epsilon, sigma)
    beta = ref_beta(ref, t.size)
    at_box = np.isclose(np.abs(beta), C, rtol=1e-6)
    if "boxes" in kind:
        assert at_box.any()  # the case really has active box constraints
    if kind == "free":
        assert not at_box.any()
    tq = np.linspace(-1.0, 9.0, 201)
    # both solve the same QP (OSQP to 1e-9); libsvm keeps kernel columns in float32, so its predictions carry
    # an error up to about float32 eps * sum |beta| (a few 1e-6 for these data)
    tol = 1e-7 + F32_EPS * np.abs(beta).sum()
    np.testing.assert_allclose(ours.predict(tq), ref.predict(tq[:, None]), atol=tol)
    # the dual is unique (K > 0) and solves K beta = f - b - eps sgn(beta) on the support set: its error is the
    # prediction error amplified by at most cond(K)
    cond = np.linalg.cond(rbf_features(t, t, sigma))
    np.testing.assert_allclose(ours.dual_coef_[:, 0], beta, atol=cond * tol)


@pytest.mark.parametrize("seed", [3, 4])
def test_multi_output_equals_columnwise(seed):
    t, f1 = dataset(seed)
    _, f2 = dataset(seed + 100)
    both = SVRTrajectory(C=2.0, epsilon=0.1).fit(t, np.column_stack([f1, f2]))
    tq = np.linspace(0.0, 8.0, 50)
    for j, f in enumerate((f1, f2)):
        one = SVRTrajectory(C=2.0, epsilon=0.1).fit(t, f)
        np.testing.assert_allclose(both.predict(tq)[:, j], one.predict(tq), atol=1e-12)  # same QP per column


@pytest.mark.parametrize("order", [1, 2, 3, 4])
@pytest.mark.parametrize(("C", "epsilon"), [(1e3, 0.0), (1.0, 0.2)])
def test_analytic_derivatives_match_finite_differences(order, C, epsilon):
    t, f = dataset(7, spread=1.0)
    svr = SVRTrajectory(C=C, epsilon=epsilon, sigma_s=1.0).fit(t, f)
    tq = np.linspace(-0.5, 8.5, 97)
    h = 1e-4
    fd = (svr.predict(tq + h, order - 1) - svr.predict(tq - h, order - 1)) / (2 * h)
    exact = svr.predict(tq, order)
    scale = np.abs(exact).max()
    assert scale > 1e-3
    # central difference: truncation h^2/6 |f^(order+2)| ~ 1e-8 relative for sigma = 1 s; round-off 1e-16 / h
    np.testing.assert_allclose(fd, exact, atol=1e-6 * scale)


def test_rbf_features_orders_against_finite_differences():
    t, knots, sigma = np.linspace(-2, 2, 41), np.array([-0.5, 0.3, 1.1]), 0.6
    h = 1e-5
    for k in range(1, 5):
        fd = (rbf_features(t + h, knots, sigma, k - 1) - rbf_features(t - h, knots, sigma, k - 1)) / (2 * h)
        scale = sigma ** (-k)  # |d^k exp(-u^2/2)| is of order sigma^-k
        np.testing.assert_allclose(rbf_features(t, knots, sigma, k), fd, atol=1e-6 * scale)
    with pytest.raises(ParameterError, match="order must be in 0..4, got 5"):
        rbf_features(t, knots, sigma, 5)


@pytest.mark.parametrize("seed", [0, 5, 6])
def test_closed_form_equals_qp_and_kkt_system(seed):
    """epsilon = 0 and C large enough that no box is active: the dual QP's optimum is the KKT linear system."""
    t, f = dataset(seed, n=7, spread=2.0)
    sigma = 0.8
    beta_k, b_k = kkt_solve(t, f, sigma)
    C = 10.0 * np.abs(beta_k).max()  # no box constraint active, by construction
    engine = SharedKernelSVR(t, C=C, epsilon=0.0, sigma=sigma)
    assert engine.is_linear_for(f[None]).all()
    beta, bias = engine.fit(f[None])
    # closed form from a precomputed inverse vs numpy's solve of the same system: conditioning x eps
    cond = np.linalg.cond(engine.K)
    np.testing.assert_allclose(beta[0], beta_k, atol=cond * 1e-14 * np.abs(beta_k).max())
    np.testing.assert_allclose(bias[0], b_k, atol=cond * 1e-14 * np.abs(beta_k).max())
    # exact interpolation (eq. 26) at every knot
    np.testing.assert_allclose(kernel_predict(t, t, beta[0], bias[0], sigma), f, atol=1e-10)
    qp = SVRTrajectory(C=C, epsilon=0.0, sigma_s=sigma).fit(t, f)
    tq = np.linspace(-1.0, 9.0, 101)
    # OSQP at tolerance 1e-9 on a problem whose coefficients are ~ |beta|: relative 1e-7
    np.testing.assert_allclose(qp.predict(tq), kernel_predict(tq, t, beta_k, b_k, sigma),
                               atol=1e-7 * np.abs(beta_k).sum())
    np.testing.assert_allclose(qp.predict(t), f, atol=1e-7 * np.abs(beta_k).sum())


def test_tube_property_with_epsilon():
    """Without an active box, every residual lies in the tube, and the free support vectors sit on its edge."""
    t, f = dataset(11, n=10)
    eps = 0.25
    svr = SVRTrajectory(C=1e4, epsilon=eps, sigma_s=1.0).fit(t, f)
    beta = svr.dual_coef_[:, 0]
    assert np.abs(beta).max() < 1e4 * (1 - 1e-6)  # premise: no active box
    r = f - svr.predict(t)
    assert np.all(np.abs(r) <= eps + 1e-7)  # KKT to solver tolerance
    sv = np.abs(beta) > 1e-5
    assert sv.any() and (~sv).any()
    np.testing.assert_allclose(np.abs(r[sv]), eps, atol=1e-6)  # on the tube's edge
    np.testing.assert_array_equal(np.sign(r[sv]), np.sign(beta[sv]))  # beta > 0 only above the model


@pytest.mark.parametrize("seed", [0, 1])
def test_shared_kernel_small_C_falls_back_to_qp_and_matches_sklearn(seed):
    t, f = dataset(seed)
    sigma, C = 1.0, 0.5
    engine = SharedKernelSVR(t, C=C, epsilon=0.0, sigma=sigma)
    assert not engine.is_linear_for(f[None]).any()  # the closed form would violate the box
    beta, bias = engine.fit(f[None])
    assert np.abs(beta).max() <= C * (1 + 1e-9)
    ref = sklearn_fit(t, f, C, 0.0, sigma)
    tq = np.linspace(-1.0, 9.0, 101)
    tol = 1e-7 + F32_EPS * np.abs(ref_beta(ref, t.size)).sum()  # as in test_matches_sklearn_svr
    np.testing.assert_allclose(kernel_predict(tq, t, beta[0], bias[0], sigma), ref.predict(tq[:, None]), atol=tol)


def test_shared_kernel_batch_mixes_closed_form_and_qp_rows():
    t, _ = dataset(2, n=6)
    rows = np.stack([dataset(s, n=6, spread=a)[1] for s, a in [(1, 0.01), (2, 5.0), (3, 0.02), (4, 5.0)]])
    engine = SharedKernelSVR(t, C=5.0, epsilon=0.0, sigma=1.0)
    linear = engine.is_linear_for(rows)
    assert linear.any() and (~linear).any()  # both paths are exercised
    beta, bias = engine.fit(rows)
    for i, f in enumerate(rows):
        one = SVRTrajectory(C=5.0, epsilon=0.0, sigma_s=1.0).fit(t, f)
        # closed form vs OSQP at 1e-9 on coefficients of order C
        np.testing.assert_allclose(beta[i], one.dual_coef_[:, 0], atol=1e-6)
        np.testing.assert_allclose(bias[i], one.intercept_[0], atol=1e-6)


def test_flat_outputs_of_a_four_output_fit():
    t = np.linspace(0.0, 6.0, 6)
    r = np.random.default_rng(3)
    wp = np.column_stack([r.uniform(-2, 2, (6, 3)), r.uniform(-1, 1, 6)])
    svr = SVRTrajectory(C=1e4, sigma_s=1.0).fit(t, wp)
    tq = np.linspace(0.0, 6.0, 13)
    fo = svr.flat_outputs(tq)
    np.testing.assert_allclose(fo.pos, svr.predict(tq)[:, :3], rtol=0, atol=0)
    np.testing.assert_allclose(fo.snap, svr.predict(tq, 4)[:, :3], rtol=0, atol=0)
    np.testing.assert_allclose(fo.yaw_acc, svr.predict(tq, 2)[:, 3], rtol=0, atol=0)
    np.testing.assert_allclose(fo.yaw_jerk, svr.predict(tq, 3)[:, 3], atol=1e-12)
    np.testing.assert_allclose(svr.predict(t), wp, atol=1e-6)  # interpolates (no active box at C = 1e4)


# ---- bad input ------------------------------------------------------------------------------------------------
def test_non_increasing_times_are_rejected():
    with pytest.raises(ParameterError, match=re.escape("SVRTrajectory.fit: times must be strictly increasing, "
                                                       "got t[1] = 2 s then t[2] = 2 s")):
        SVRTrajectory().fit([0.0, 2.0, 2.0, 3.0], [0.0, 1.0, 2.0, 3.0])
    with pytest.raises(ParameterError, match="strictly increasing"):
        SVRTrajectory().fit([0.0, 3.0, 1.0], [0.0, 1.0, 2.0])
    with pytest.raises(ParameterError, match="SharedKernelSVR: times must be strictly increasing"):
        SharedKernelSVR([1.0, 0.0], C=1.0, epsilon=0.0, sigma=1.0)


@pytest.mark.parametrize(("kw", "msg"), [
    ({"C": -1.0}, "The 'C' parameter of SVRTrajectory must be a float in the range (0.0, inf). Got -1.0 instead."),
    ({"C": 0.0}, "The 'C' parameter of SVRTrajectory must be a float in the range (0.0, inf). Got 0.0 instead."),
    ({"epsilon": -0.1},
     "The 'epsilon' parameter of SVRTrajectory must be a float in the range [0.0, inf). Got -0.1 instead."),
    ({"sigma_s": 0.0},
     "The 'sigma_s' parameter of SVRTrajectory must be a float in the range (0.0, inf). Got 0.0 instead."),
    ({"tol": 1.0}, "The 'tol' parameter of SVRTrajectory must be a float in the range (0.0, 1.0). Got 1.0 instead."),
])
def test_bad_settings_are_named_at_fit(kw, msg):
    est = SVRTrajectory(**kw)  # the constructor only stores (scikit-learn style)
    with pytest.raises(ParameterError, match="^" + re.escape(msg) + "$"):
        est.fit([0.0, 1.0, 2.0], [0.0, 1.0, 0.0])


def test_other_bad_input():
    with pytest.raises(ParameterError, match=r"waypoints must have shape \(N,\) or \(N, D\) with N = len\(t\) = 3, "
                                             r"got \(2,\)"):
        SVRTrajectory().fit([0.0, 1.0, 2.0], [0.0, 1.0])
    with pytest.raises(ParameterError, match="waypoints must be finite"):
        SVRTrajectory().fit([0.0, 1.0, 2.0], [0.0, np.nan, 1.0])
    with pytest.raises(ParameterError, match="times must be finite"):
        SVRTrajectory().fit([0.0, np.inf, 2.0], [0.0, 1.0, 1.0])
    with pytest.raises(ParameterError, match=r"at least 2 values, got shape \(1,\)"):
        SVRTrajectory().fit([0.0], [1.0])
    with pytest.raises(ParameterError, match="call fit first"):
        SVRTrajectory().predict([0.0])
    with pytest.raises(ParameterError, match=r"needs 4 outputs \(x, y, z, yaw\), got 2"):
        SVRTrajectory().fit([0.0, 1.0, 2.0], np.zeros((3, 2))).flat_outputs([0.5])


def test_qp_fallback_is_a_pure_picklable_function_of_the_values(rng):
    """A fit that needed the QP gives the same numbers whatever was solved before, in this process or in
    another one after a pickle round trip (regression: the engine kept its OSQP solver, which pickles neither
    by pickle nor by Dask, and a reused solver carried rho and iterates over from the previous solve)."""
    import pickle

    from uavplan.trajectory import CruiseTimeLaw, SVRPath, Trajectory

    path = SVRPath(9)  # 11 knots: values of +-60 m leave the closed form (|beta| > C) for most rows
    values = rng.uniform(-60.0, 60.0, (11, 4))
    flat = values.T
    assert not path.engine.is_linear_for(flat).all()  # this case does use the QP fallback
    traj = Trajectory(path, CruiseTimeLaw(), values, 30.0)
    t = np.linspace(0.0, 30.0, 7)
    first = traj.derivatives(t)
    other = rng.uniform(-60.0, 60.0, (20, 11))
    path.engine.fit(other)  # solve other QPs in between
    copy = pickle.loads(pickle.dumps(traj))
    assert copy.path.engine._solved == {}  # the cache does not travel
    np.testing.assert_array_equal(copy.derivatives(t), first)
    fresh = SVRPath(9)
    np.testing.assert_array_equal(Trajectory(fresh, CruiseTimeLaw(), values, 30.0).derivatives(t), first)
