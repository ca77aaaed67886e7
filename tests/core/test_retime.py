"""Retiming a planned path: the tabulated time law, the time-optimal profile, the screen, the planner's hook."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from uavplan import DecompositionPSO, MaxIterations, MissionProblem, PlannerSettings, Weighting, World, minimize
from uavplan.certificate import certify
from uavplan.errors import ParameterError
from uavplan.retime import RetimeSettings, _Profile, retime, snap_room, topp_times
from uavplan.scenarios import paper_problem
from uavplan.screening import screen
from uavplan.trajectory import CruiseTimeLaw, SplineTimeLaw, SVRPath, Trajectory


def straight(length_m: float = 20.0) -> tuple[MissionProblem, Trajectory]:
    """A straight leg along x at 2 m altitude, flown slowly by the cruise law (an SVR path through 5 knots)."""
    p = MissionProblem(start=(0, 0, 2, 0), goal=(length_m, 0, 2, 0), world=World(), fixed_altitude=True)
    vals = np.zeros((5, 4))
    vals[:, 0] = np.linspace(0.0, length_m, 5)
    vals[:, 2] = 2.0
    return p, Trajectory(SVRPath(3), CruiseTimeLaw(), vals, 2.0 * length_m)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_spline_law_derivatives_match_differences_and_rest_at_both_ends(seed):
    """Each derivative of s(tau) is the central difference of the one below it (an independent computation:
    step 1e-5 gives an error of order 1e-10 x the next derivative), s runs from 0 to 1, and every derivative
    from the first to the fourth is zero at both ends (to round-off of the peak)."""
    rates = np.random.default_rng(seed).uniform(0.0, 1.0, 40)
    law = SplineTimeLaw(rates)
    tau = (np.arange(2, 42) + 0.37) / 44  # between the knots (1 / 44 apart): s^(5) jumps at a knot
    h = 1e-5
    d, up, dn = law.derivatives(tau), law.derivatives(tau + h), law.derivatives(tau - h)
    for k in range(4):
        scale = np.abs(d[k + 1]).max()
        np.testing.assert_allclose((up[k] - dn[k]) / (2 * h), d[k + 1], atol=1e-6 * scale)
    ends = law.derivatives(np.array([0.0, 1.0]))
    np.testing.assert_allclose(ends[0], [0.0, 1.0], atol=1e-12)
    peak = np.abs(law.derivatives(np.linspace(0, 1, 2001))).max(axis=1)
    for k in range(1, 5):
        assert np.abs(ends[k]).max() <= 1e-6 * peak[k]
    assert np.all(np.diff(law.derivatives(np.linspace(0, 1, 501))[0]) >= 0)  # non-negative rates: monotone
    back = pickle.loads(pickle.dumps(law))
    np.testing.assert_array_equal(back.derivatives(tau), d)


def test_spline_law_rejects_negative_or_empty_rates():
    with pytest.raises(ParameterError, match=r"The 'rates' parameter of SplineTimeLaw must be finite, "
                                             r"non-negative numbers with a positive sum"):
        SplineTimeLaw(np.array([1.0, -0.5, 1.0]))
    with pytest.raises(ParameterError, match="positive sum"):
        SplineTimeLaw(np.zeros(5))


def test_topp_profile_is_the_sequential_forward_backward_integration():
    """The running-minimum form of the time-optimal profile equals the classic sequential sweep (u_k+1 =
    min(U_k+1, u_k + 2 a d sigma) forwards, then backwards), computed here by a plain loop, and its times are
    the integral of d sigma / sqrt(u) (exact per cell for u linear in sigma: checked on a 50 x finer grid)."""
    p, tr = straight(12.0)
    prof = _Profile(tr, p, RetimeSettings(grid=201))
    rng = np.random.default_rng(4)
    rate = prof.rate * rng.uniform(0.5, 1.0, prof.s.size)
    accel = 2.0 * rng.uniform(0.3, 1.0, prof.s.size)
    u, t = topp_times(prof.sigma[None], rate[None], accel[None])
    u_max = rate**2
    u_max[[0, -1]] = 0.0
    step = 0.5 * (2 * accel[1:] + 2 * accel[:-1]) * np.diff(prof.sigma)
    both = u_max.copy()
    for k in range(1, both.size):
        both[k] = min(both[k], both[k - 1] + step[k - 1])
    for k in range(both.size - 2, -1, -1):
        both[k] = min(both[k], both[k + 1] + step[k])
    np.testing.assert_allclose(u[0], both, atol=1e-12)
    sig = prof.sigma
    fine = np.linspace(sig[1], sig[-2], 200 * sig.size)  # the first and last cells hold the (integrable) poles
    mid = 0.5 * (fine[1:] + fine[:-1])
    approx = np.sum(np.diff(fine) / np.sqrt(np.interp(mid, sig, u[0])))
    exact = t[0, -2] - t[0, 1]
    assert approx == pytest.approx(exact, rel=1e-4)


def test_straight_leg_is_retimed_close_to_the_snap_limited_minimum():
    """On a straight 20 m leg the fastest flight with |snap| <= S (S the airframe's room at hover, the largest
    there is) ramps in 4 tau with tau = (v / 2 S)^(1/3) (snap +S, -S, -S, +S): t_f >= L / v + 4 tau, a strict
    lower bound (the room shrinks as thrust grows). The retimed plan certifies and is within 4 % of it."""
    p, tr = straight(20.0)
    rt = retime(tr, p)
    assert rt.ok
    cert = certify(rt.trajectory, p)
    assert cert.ok, cert.reasons
    s0 = float(snap_room(p.airframe, np.array([1.0, 0.0, 0.0]), np.array(0.0)))
    bound = 20.0 / 2.0 + 4.0 * (2.0 / (2.0 * s0)) ** (1.0 / 3.0)
    assert bound <= rt.t_f_s <= 1.04 * bound
    assert cert.max_rotor_torque_nm > 0.97 * p.airframe.tau_max_nm  # the torque limit is what binds


def test_snap_room_matches_the_rotor_torques_at_that_snap():
    """At the snap room the largest rotor torque reaches tau_max exactly (the torques are linear in snap)."""
    from uavplan.flatness import state_components

    af = paper_problem().airframe
    d = np.array([0.6, 0.8, 0.0])
    for a in (0.0, 2.0, 5.0):
        room = float(snap_room(af, d, np.array(a)))
        acc, s = a * d, room * d
        st = state_components(tuple(acc), (0.0, 0.0, 0.0), tuple(s), np.zeros(1), np.zeros(1), np.zeros(1), af)
        tau = np.array([f for f in st.rotor_thrusts_n]).ravel() * af.torque_ratio_m
        assert tau.max() == pytest.approx(af.tau_max_nm, rel=1e-9)


def test_screen_bounds_the_dense_maxima_and_fails_a_plan_flown_too_fast():
    """What passes the screen passes the dense certificate's speed and torque limits, the screen's bounds lie
    above the dense grid's maxima, and the same path flown 5 % faster fails the screen."""
    p, tr = straight(20.0)
    rt = retime(tr, p)
    scr = screen(rt.trajectory, p)
    assert scr.ok
    cert = certify(rt.trajectory, p)
    hover = p.airframe.hover_torque_nm
    dense_up = (cert.max_rotor_torque_nm - hover) / (p.airframe.tau_max_nm - hover)
    assert scr.torque_ratio.max() >= dense_up
    assert scr.speed_ratio.max() >= max(cert.max_speed_mps) / 2.0
    from dataclasses import replace

    fast = replace(rt.trajectory, t_f=rt.trajectory.t_f / 1.05)
    assert not screen(fast, p).ok
    assert not certify(fast, p).ok  # and the certificate agrees


def test_screen_finds_an_obstacle_between_samples():
    """A leg through a cylinder fails the screen's clearance, however coarse the step."""
    from uavplan.obstacles import VerticalCylinder

    p, tr = straight(20.0)
    blocked = MissionProblem(start=p.start, goal=p.goal, fixed_altitude=True,
                             world=World.of([VerticalCylinder("post", (10.0, 0.4), 0.2)]))
    for dt in (0.01, 0.1):
        scr = screen(tr, blocked, dt_s=dt)
        assert not scr.ok and scr.clearance_m.min() < 0
    assert screen(tr, p, dt_s=0.1).ok


@pytest.fixture(scope="module")
def time_plan():
    problem = paper_problem()
    from dataclasses import replace

    problem = replace(problem, weighting=Weighting.favouring("time"))
    kw = {"algorithm": DecompositionPSO(n_particles=24, n_subproblems=4), "termination": MaxIterations(30)}
    return (problem, minimize(problem, seed=3, **kw),
            minimize(problem, seed=3, planner=PlannerSettings(retime=False), **kw))


def test_planner_retimes_the_time_weighted_plan_and_certifies_it(time_plan):
    """With a time preference the selected plan is the retimed one: same path (knots), certified, faster than
    the swarm's own law; its objectives are the scorer's figures of the retimed trajectory."""
    from uavplan.scoring import TrajectoryScorer

    problem, res, plain = time_plan
    sel, old = res.selected, plain.selected
    assert sel.retiming is not None and old.retiming is None
    np.testing.assert_array_equal(sel.trajectory.values, old.trajectory.values)
    np.testing.assert_array_equal(sel.x, old.x)
    assert sel.certificate is not None and sel.certificate.ok
    assert certify(sel.trajectory, problem).ok
    assert sel.trajectory.t_f < old.trajectory.t_f
    ev = TrajectoryScorer(problem, n_samples=400).score([sel.trajectory])
    assert sel.objectives["time"] == pytest.approx(sel.trajectory.t_f)
    assert sel.objectives["energy"] == pytest.approx(float(ev.objectives[0, 3]))
    assert sel.objectives["aging"] == pytest.approx(float(ev.objectives[0, 4]))


def test_retimed_plan_pickles_and_is_deterministic(time_plan):
    problem, res, _ = time_plan
    back = pickle.loads(pickle.dumps(res.selected))
    t = np.linspace(0.0, back.trajectory.t_f, 50)
    np.testing.assert_array_equal(back.trajectory.derivatives(t), res.selected.trajectory.derivatives(t))
    again = minimize(problem, DecompositionPSO(n_particles=24, n_subproblems=4), MaxIterations(30), seed=3)
    np.testing.assert_array_equal(again.selected.trajectory.derivatives(t), res.selected.trajectory.derivatives(t))
