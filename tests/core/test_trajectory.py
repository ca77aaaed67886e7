"""Time laws, path models and their composition F(t) = P(s(t / t_f))."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate
from numpy.polynomial import Polynomial

from uavplan import BSplinePath, CruiseTimeLaw, LinearTimeLaw, ParameterError, SVRPath, SVRTrajectory, Trajectory
from uavplan.trajectory import compose

RHOS = [0.1, 0.3, 0.5]


# ---- time laws ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("rho", RHOS)
def test_cruise_law_ends(rho):
    law = CruiseTimeLaw(rho)
    d = law.derivatives(np.array([0.0, 1.0]))
    np.testing.assert_allclose(d[0], [0.0, 1.0], atol=1e-15)  # closed-form integral: round-off only
    np.testing.assert_array_equal(d[1:], 0.0)  # rest to rest: s', s'', s''', s'''' vanish exactly


@pytest.mark.parametrize("rho", RHOS)
def test_cruise_law_position_is_the_integral_of_its_rate(rho):
    law = CruiseTimeLaw(rho)
    tau = np.linspace(0.0, 1.0, 23)
    integral = [scipy.integrate.quad(lambda u: law.derivatives(u)[1], 0.0, x, epsabs=1e-13, epsrel=1e-13,
                                     points=[rho, 1 - rho])[0] for x in tau]
    np.testing.assert_allclose(law.derivatives(tau)[0], integral, atol=1e-12)  # adaptive quadrature to 1e-13


@pytest.mark.parametrize("rho", RHOS)
def test_cruise_law_derivatives_match_finite_differences(rho):
    law = CruiseTimeLaw(rho)
    # cell midpoints: no sample within h of the joins 0, rho, 1 - rho, 1 where s^(5) jumps (s is only C^4)
    tau = np.linspace(0.0, 1.0, 201)[:-1] + 0.0025
    h = 1e-6
    d, up, dn = law.derivatives(tau), law.derivatives(tau + h), law.derivatives(tau - h)
    for k in range(1, 5):
        fd = (up[k - 1] - dn[k - 1]) / (2 * h)
        # s^(j) = O(840 rho^(1-j)); central difference: truncation h^2 |s^(k+2)| / 6 ~ 1e-12 840 rho^(-1-k),
        # round-off 1e-16 |s^(k-1)| / h ~ 1e-10 840 rho^(2-k): relative 1e-7 of the scale of s^(k) is ample
        scale = 840.0 * rho ** (1 - k)
        np.testing.assert_allclose(fd, d[k], atol=1e-7 * scale, err_msg=f"order {k}")


@pytest.mark.parametrize("rho", RHOS)
def test_cruise_law_holds_at_one_after_the_end(rho):
    d = CruiseTimeLaw(rho).derivatives(np.array([1.01, 1.5]))
    np.testing.assert_array_equal(d[1:], 0.0)  # the law claims rest after the end ...
    np.testing.assert_allclose(d[0], 1.0, atol=1e-15)  # ... so s must stay at 1


def test_cruise_law_holds_at_zero_before_the_start():
    d = CruiseTimeLaw(0.3).derivatives(np.array([-0.5, -0.01]))
    np.testing.assert_array_equal(d, 0.0)


@pytest.mark.parametrize("rho", RHOS)
def test_cruise_law_is_monotone_with_the_declared_peak_rate(rho):
    law = CruiseTimeLaw(rho)
    tau = np.linspace(0.0, 1.0, 2001)
    d = law.derivatives(tau)
    assert np.all(np.diff(d[0]) >= 0.0) and np.all(d[1] >= 0.0)
    np.testing.assert_allclose(law.peak_rate, 1.0 / (1.0 - rho), rtol=1e-15)
    np.testing.assert_allclose(d[1].max(), 1.0 / (1.0 - rho), rtol=1e-12)  # the plateau is on the grid
    assert np.all(d[1] <= law.peak_rate * (1 + 1e-12))


def test_cruise_law_validates_rho():
    with pytest.raises(ParameterError, match=r"The 'accel_fraction' parameter of CruiseTimeLaw must be a float in "
                                             r"the range \(0\.0, 0\.5\]\. Got 0\.6 instead\."):
        CruiseTimeLaw(0.6)
    with pytest.raises(ParameterError, match="Got 0.0 instead"):
        CruiseTimeLaw(0.0)


def test_linear_time_law():
    law = LinearTimeLaw()
    tau = np.linspace(0.0, 1.0, 11)
    d = law.derivatives(tau)
    np.testing.assert_array_equal(d[0], tau)
    np.testing.assert_array_equal(d[1], 1.0)
    np.testing.assert_array_equal(d[2:], 0.0)
    assert law.peak_rate == 1.0 and not law.rest_to_rest and CruiseTimeLaw().rest_to_rest


# ---- composition ----------------------------------------------------------------------------------------------
def test_compose_is_the_chain_rule_on_polynomials():
    """P and s polynomials: F(t) = P(s(t / t_f)) is a polynomial whose derivatives numpy computes exactly."""
    p = Polynomial([0.3, -1.0, 2.0, 0.5, -0.7, 1.1])
    s = Polynomial([0.0, 0.4, 0.9, -0.3, 0.2])
    t_f = np.array([2.0, 3.5])
    tau = np.linspace(0.0, 1.0, 9)
    path = np.stack([p.deriv(k)(s(tau)) if k else p(s(tau)) for k in range(5)])[:, None, None, :]
    path = np.broadcast_to(path, (5, 1, 2, 9))  # (5, D=1, B=2, M)
    law = np.stack([s.deriv(k)(tau) if k else s(tau) for k in range(5)])
    out = compose(path, law, t_f)
    for b, tf in enumerate(t_f):
        f = p(s(Polynomial([0.0, 1.0 / tf])))
        for k in range(5):
            expected = f.deriv(k)(tau * tf) if k else f(tau * tf)
            np.testing.assert_allclose(out[k, 0, b], expected, rtol=1e-12, atol=1e-12)  # polynomial round-off


# ---- path models and trajectories -----------------------------------------------------------------------------
def knot_values(n_waypoints: int, seed: int = 0) -> np.ndarray:
    r = np.random.default_rng(seed)
    v = np.column_stack([r.uniform(-3, 3, (n_waypoints + 2, 3)), r.uniform(-1, 1, n_waypoints + 2)])
    return v


PATHS = [lambda n: SVRPath(n), lambda n: SVRPath(n, sigma_rel=1.0), lambda n: BSplinePath(n)]


@pytest.mark.parametrize("make_path", PATHS, ids=["svr", "svr-narrow", "bspline"])
@pytest.mark.parametrize("n_wp", [1, 3, 6])
def test_trajectory_starts_and_ends_at_rest_on_the_knots(make_path, n_wp):
    vals = knot_values(n_wp, seed=n_wp)
    traj = Trajectory(make_path(n_wp), CruiseTimeLaw(0.3), vals, 7.0)
    d = traj.derivatives([0.0, 7.0])
    # exact by construction (interpolating fit, s' ... s'''' = 0 at the ends): round-off of a linear solve
    np.testing.assert_allclose(d[0, 0], vals[0], atol=1e-9)
    np.testing.assert_allclose(d[0, 1], vals[-1], atol=1e-9)
    np.testing.assert_allclose(d[1:], 0.0, atol=1e-9)


@pytest.mark.parametrize("make_path", PATHS, ids=["svr", "svr-narrow", "bspline"])
def test_path_interpolates_its_knots(make_path):
    path = make_path(4)
    vals = knot_values(4, seed=9)
    p = path.evaluate(vals[None], path.knots, orders=1)[0, :, 0, :].T  # (n_knots, 4)
    np.testing.assert_allclose(p, vals, atol=1e-9)  # interpolating spline / KKT solve: round-off


def test_bspline_natural_end_conditions():
    path = BSplinePath(3)
    vals = knot_values(3, seed=4)
    w3, w4 = path.weights(np.array([0.0, 1.0]), 3), path.weights(np.array([0.0, 1.0]), 4)
    np.testing.assert_allclose(w3 @ vals, 0.0, atol=1e-9)  # imposed boundary conditions, solved exactly
    np.testing.assert_allclose(w4 @ vals, 0.0, atol=1e-9)
    assert np.abs(path.weights(np.array([0.0, 1.0]), 2) @ vals).max() > 1e-3  # s'' is not forced to zero


def test_bspline_reproduces_a_straight_line():
    """A line meets the natural end conditions, so the interpolating spline through points on it is the line."""
    path = BSplinePath(5)
    s = np.linspace(0.0, 1.0, 33)
    line = 2.0 - 3.0 * path.knots
    np.testing.assert_allclose(path.weights(s, 0) @ line, 2.0 - 3.0 * s, atol=1e-12)
    np.testing.assert_allclose(path.weights(s, 1) @ line, -3.0, atol=1e-10)


@pytest.mark.parametrize("make_path", PATHS, ids=["svr", "svr-narrow", "bspline"])
@pytest.mark.parametrize("law", [CruiseTimeLaw(0.3), CruiseTimeLaw(0.5), LinearTimeLaw()], ids=str)
def test_trajectory_derivatives_match_finite_differences(make_path, law):
    vals = knot_values(3, seed=2)
    t_f = 6.0
    path = make_path(3)
    traj = Trajectory(path, law, vals, t_f)
    t = np.linspace(0.01, t_f - 0.01, 157)
    h = 1e-5
    d, up, dn = traj.derivatives(t), traj.derivatives(t + h), traj.derivatives(t - h)
    # F = P(s(t / t_f)) is C^4 with a jumping 5th derivative where s crosses a spline knot (quintic spline) or
    # tau crosses rho, 1 - rho (cruise law): a central difference of F''' is only O(h) there, skip those samples
    rho = getattr(law, "accel_fraction", None)
    s_up, s_dn = law.derivatives((t + h) / t_f)[0], law.derivatives((t - h) / t_f)[0]
    near = np.zeros(t.size, bool)
    if isinstance(path, BSplinePath):
        near |= np.any((s_dn[:, None] <= path.knots[None]) & (path.knots[None] <= s_up[:, None]), axis=1)
    if rho is not None:
        near |= np.any(np.abs(t[:, None] / t_f - np.array([rho, 1 - rho])[None]) <= h / t_f, axis=1)
    assert near.sum() < 10
    for k in range(1, 5):
        fd = (up[k - 1] - dn[k - 1]) / (2 * h)
        keep = ~near if k == 4 else np.ones(t.size, bool)
        scale = np.abs(d[k]).max() + np.abs(d[k - 1]).max()
        # central difference: truncation ~ h^2 |F^(k+2)|, round-off ~ 1e-16 |F^(k-1)| / h: relative 1e-6
        np.testing.assert_allclose(fd[keep], d[k][keep], atol=1e-6 * scale, err_msg=f"order {k}")


@pytest.mark.parametrize("make_path", PATHS, ids=["svr", "svr-narrow", "bspline"])
def test_trajectory_equals_path_at_the_time_law(make_path):
    """F(t) = P(s(t / t_f)) evaluated directly from the path model and the law, and the chain rule for F'."""
    vals, t_f = knot_values(3, seed=5), 4.0
    path, law = make_path(3), CruiseTimeLaw(0.25)
    traj = Trajectory(path, law, vals, t_f)
    t = np.linspace(0.0, t_f, 41)
    s = law.derivatives(t / t_f)
    direct = path.weights(s[0], 0) @ vals
    np.testing.assert_allclose(traj.derivatives(t)[0], direct, atol=1e-12)  # same linear map
    vel = (path.weights(s[0], 1) @ vals) * (s[1] / t_f)[:, None]
    np.testing.assert_allclose(traj.derivatives(t)[1], vel, atol=1e-12)


def test_update_has_rotorpy_keys_and_values():
    vals = knot_values(3, seed=1)
    traj = Trajectory(SVRPath(3), CruiseTimeLaw(), vals, 5.0)
    out = traj.update(2.0)
    d = traj.derivatives([2.0])[:, 0]
    assert set(out) == {"x", "x_dot", "x_ddot", "x_dddot", "x_ddddot", "yaw", "yaw_dot", "yaw_ddot"}
    for k, key in enumerate(["x", "x_dot", "x_ddot", "x_dddot", "x_ddddot"]):
        np.testing.assert_array_equal(out[key], d[k, :3])
    assert (out["yaw"], out["yaw_dot"], out["yaw_ddot"]) == (d[0, 3], d[1, 3], d[2, 3])
    fo = traj.flat_outputs([2.0])
    np.testing.assert_array_equal(fo.snap[0], d[4, :3])
    np.testing.assert_array_equal(fo.yaw_jerk[0], d[3, 3])


def test_svr_path_with_active_box_falls_back_to_qp():
    """A small C makes the closed form invalid; the path then is the QP fit and no longer interpolates."""
    path = SVRPath(3, C=0.5)
    vals = knot_values(3, seed=3) * 3.0
    p = path.evaluate(vals[None], path.knots, orders=1)[0, :, 0, :].T
    beta, bias = path.engine.fit(np.moveaxis(vals[None], 1, 2).reshape(4, -1))
    assert np.abs(beta).max() <= 0.5 * (1 + 1e-9)  # the box holds
    k = np.exp(-((path.knots[:, None] - path.knots[None, :]) ** 2) / (2 * path.sigma**2))
    np.testing.assert_allclose(p, (k @ beta.T) + bias[None, :], atol=1e-12)  # same linear algebra
    assert np.abs(p - vals).max() > 1e-2


def test_bad_trajectory_settings():
    with pytest.raises(ParameterError, match=r"Trajectory: t_f must be > 0 s, got -1\.0"):
        Trajectory(SVRPath(3), CruiseTimeLaw(), knot_values(3), -1.0)
    with pytest.raises(ParameterError, match=r"The 'n_waypoints' parameter of SVRPath must be an int in the range "
                                             r"\[1, 50\]\. Got 0 instead\."):
        SVRPath(0)
    with pytest.raises(ParameterError, match=r"The 'degree' parameter of BSplinePath must be odd \(3 or 5\)\. "
                                             r"Got 4 instead\."):
        BSplinePath(3, degree=4)


def test_svr_path_qp_fallback_maps_every_candidate_and_output():
    """A batch (B = 3 candidates, D = 4 outputs) that needs the QP: each (candidate, output) curve equals the
    reference SVRTrajectory fitted alone on the same knots, for every derivative order."""
    path = SVRPath(3, C=0.5)
    vals = np.random.default_rng(0).uniform(-3.0, 3.0, (3, 5, 4))
    s = np.linspace(0.0, 1.0, 11)
    out = path.evaluate(vals, s)
    for b in range(3):
        for d in range(4):
            ref = SVRTrajectory(C=0.5, sigma_s=path.sigma).fit(path.knots, vals[b, :, d])
            for k in range(5):
                # two OSQP solves (warm-started vs fresh) at eps 1e-9; the k-th derivative scales as sigma^-k
                np.testing.assert_allclose(out[k, d, b], ref.predict(s, k), atol=1e-6 * path.sigma ** (-k))
