"""The adaptive time law: rest to rest and C^4, fitted to each candidate's path, at the airframe's limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavplan import (
    DecompositionPSO,
    MaxIterations,
    MissionProblem,
    PlannerSettings,
    Weighting,
    World,
    minimize,
    vehicle_state,
)
from uavplan.decomposition import Normaliser
from uavplan.flatness import FlatOutputs
from uavplan.planner import make_evaluator
from uavplan.problem import OBJECTIVES
from uavplan.scenarios import paper_problem
from uavplan.trajectory import (
    WARP_RATE_BOUNDS,
    AdaptiveTimeLaw,
    SVRPath,
    Trajectory,
    WarpFitter,
    adaptive_derivatives,
    cruise_derivatives,
)

CASES = [(0.05, 0), (0.3, 1), (0.5, 2)]


def random_law(rho: float, seed: int) -> AdaptiveTimeLaw:
    """A law with warp terms drawn so that w' stays within its bounds (checked below, not assumed)."""
    rng = np.random.default_rng(seed)
    return AdaptiveTimeLaw(rho, tuple(rng.normal(0.0, 0.15, 8)))


@pytest.mark.parametrize(("rho", "seed"), CASES)
def test_adaptive_law_rests_at_both_ends(rho, seed):
    law = random_law(rho, seed)
    d = law.derivatives(np.array([0.0, 1.0]))
    np.testing.assert_allclose(d[0], [0.0, 1.0], atol=1e-14)
    np.testing.assert_array_equal(d[1:], 0.0)  # every tau-derivative carries a factor u^(j), zero at the ends
    after = law.derivatives(np.array([-0.2, 1.3]))  # held at rest outside [0, 1]
    np.testing.assert_allclose(after[0], [0.0, 1.0], atol=1e-14)
    np.testing.assert_array_equal(after[1:], 0.0)


@pytest.mark.parametrize(("rho", "seed"), CASES)
def test_adaptive_law_derivatives_match_finite_differences(rho, seed):
    law = random_law(rho, seed)
    # cell midpoints away from the joins rho, 1 - rho where the fifth derivative jumps (s is only C^4)
    tau = np.linspace(0.0, 1.0, 201)[:-1] + 0.0025
    h = 1e-6
    d, up, dn = law.derivatives(tau), law.derivatives(tau + h), law.derivatives(tau - h)
    for k in range(1, 5):
        fd = (up[k - 1] - dn[k - 1]) / (2 * h)
        scale = 3.0 * 840.0 * rho ** (1 - k)  # the cruise law's scale times w' <= 3
        np.testing.assert_allclose(fd, d[k], atol=1e-7 * scale, err_msg=f"order {k}")


@pytest.mark.parametrize(("rho", "seed"), CASES)
def test_adaptive_law_is_c4_at_the_ramp_joins(rho, seed):
    """Both one-sided limits of s, ..., s'''' agree at the joins rho and 1 - rho (and at the ends, with rest)."""
    law = random_law(rho, seed)
    for j in (rho, 1.0 - rho, 0.0, 1.0):
        eps = 1e-9
        left, right = law.derivatives(np.array([j - eps])), law.derivatives(np.array([j + eps]))
        scale = 3.0 * 840.0 * rho ** -3.0  # largest derivative scale: |s''''| <= 3 c R''' / rho^3 + ...
        np.testing.assert_allclose(left, right, atol=1e-5 * scale)


def test_zero_warp_is_the_cruise_law():
    tau = np.linspace(0.0, 1.0, 301)
    for rho in (0.1, 0.3, 0.5):
        np.testing.assert_allclose(AdaptiveTimeLaw(rho, (0.0,) * 8).derivatives(tau),
                                   cruise_derivatives(tau, rho), atol=1e-12)


def test_batched_laws_equal_single_laws(rng):
    tau = np.linspace(0.0, 1.0, 50)
    rho = rng.uniform(0.02, 0.5, 6)
    warp = rng.normal(0.0, 0.1, (6, 8))
    batch = adaptive_derivatives(tau, rho, warp)
    for b in range(6):
        np.testing.assert_allclose(batch[:, b], AdaptiveTimeLaw(rho[b], tuple(warp[b])).derivatives(tau), atol=1e-12)


def test_warp_fitter_evens_the_speed_of_a_badly_parametrised_path():
    """A straight path along x parametrised as x = L s^2 (speed ~ s): the warp should make the plateau speed
    nearly even, as an arc-length parametrisation would, and keep w' within its bounds."""
    fitter = WarpFitter()
    g = fitter.grid
    length = 20.0
    d1 = np.zeros((3, 1, g.size))
    d2 = np.zeros_like(d1)
    d1[0, 0] = length * (1.0 + 2.0 * g) / 2.0  # x = L (s + s^2) / 2: the speed per unit s triples along the path
    d2[0, 0] = length
    coef = fitter.fit(d1, d2, (2.0, 2.0, 2.0), [8.0])
    law = AdaptiveTimeLaw(0.2, tuple(coef[0]))
    tau = np.linspace(0.25, 0.75, 51)  # inside the plateau of a cruise law with rho = 0.2
    d = law.derivatives(tau)
    speed = length * (1.0 + 2.0 * d[0]) / 2.0 * d[1]  # |P'(s)| s'
    c = cruise_derivatives(tau, 0.2)
    plain = length * (1.0 + 2.0 * c[0]) / 2.0 * c[1]
    assert plain.max() / plain.min() > 1.8  # unwarped, the speed nearly doubles across the plateau
    assert speed.max() / speed.min() < 1.1, speed.max() / speed.min()
    slope = np.gradient(law.derivatives(np.linspace(0, 1, 2001))[0])  # w' > 0: the law never stops early
    assert np.all(slope > 0)
    u = np.linspace(0.0, 1.0, 1001)[:, None]
    j = np.arange(coef.shape[1])[None, :]
    # w(u) = u + sum_j a_j u^(j+1) (1 - u), differentiated by hand
    wprime = 1.0 + np.sum(coef[0] * ((j + 1) * u**j - (j + 2) * u ** (j + 1)), axis=1)
    assert np.all(wprime >= WARP_RATE_BOUNDS[0] - 1e-9) and np.all(wprime <= WARP_RATE_BOUNDS[1] + 1e-9)


def test_swarm_derivatives_equal_the_exact_trajectories(rng):
    """The swarm reads each candidate's path from a Hermite table of the path parameter; the trajectory it
    reports is evaluated exactly: they agree to 1e-5 of each derivative's scale."""
    prob = paper_problem()
    ev = make_evaluator(prob, PlannerSettings())
    x = ev.space.lower + rng.random((12, ev.space.n_dims)) * (ev.space.upper - ev.space.lower)
    a = ev._adaptive(x)
    for b, tr in enumerate(ev.trajectories(x)):
        tau, _ = ev._dynamics_grid(a.rho[b:b + 1])
        exact = tr.derivatives(tau[0] * tr.t_f)
        for k in range(5):
            got = np.moveaxis(a.derivatives[k, :, b], 0, 1)
            assert np.abs(got - exact[k]).max() <= 1e-5 * (np.abs(exact[k]).max() + 1e-12), k


@pytest.fixture(scope="module")
def time_weighted_paper():
    prob = paper_problem(Weighting(preference=(0.0, 0.0, 1.0, 0.0, 0.0)))  # t_f alone
    return prob, minimize(prob, seed=1, planner=PlannerSettings(retime=False))  # the swarm's own law


def test_time_weighted_plan_flies_at_a_limit_and_within_all_of_them(time_weighted_paper):
    prob, res = time_weighted_paper
    sel = res.selected
    assert sel is not None and sel.certificate is not None and sel.certificate.ok
    t = np.linspace(0.0, sel.trajectory.t_f, int(sel.trajectory.t_f / 1e-3) + 1)
    flat = sel.trajectory.flat_outputs(t)
    tau = vehicle_state(flat, prob.airframe).rotor_torques_nm
    v = np.abs(flat.vel).max(axis=0)
    assert np.all(v <= np.asarray(prob.v_max_mps)) and tau.min() >= 0.0 and tau.max() <= prob.airframe.tau_max_nm
    # at the limit: some axis within 3 % of its speed limit or some rotor within 3 % of tau_max (the swarm
    # tightens both by 1 %, the refinement's finest step in the time factor is 1.5 %), else the law would be
    # leaving time on the table
    speed_use = float(np.max(v / np.asarray(prob.v_max_mps)))
    torque_use = float(tau.max() / prob.airframe.tau_max_nm)
    assert max(speed_use, torque_use) >= 0.97, (speed_use, torque_use)
    # the ramps are the law's own, not a fixed 30 % of t_f
    assert sel.trajectory.time_law.name == "adaptive"


def straight_problem(length_m: float) -> MissionProblem:
    return MissionProblem(start=(0.0, 0.0, 2.0), goal=(length_m, 0.0, 2.0),
                          world=World.of([], (-1.0, -3.0, 0.0), (length_m + 1.0, 3.0, 4.0)), fixed_altitude=True,
                          weighting=Weighting(preference=(0.0, 0.0, 1.0, 0.0, 0.0)))


def best_cruise_time(problem: MissionProblem) -> tuple[float, float]:
    """Independent of the swarm: x(t) = L s(t / T) along the straight line with the cruise law, the shortest
    T over the ramp fraction rho that keeps |v| <= v_max and every rotor torque in [0, tau_max] on a 2 ms grid
    (bisection on T per rho). Returns (T, rho)."""
    length = problem.goal[0]
    af = problem.airframe

    def ok(rho: float, t_f: float) -> bool:
        t = np.linspace(0.0, t_f, int(t_f / 2e-3) + 1)
        d = cruise_derivatives(t / t_f, rho)
        z = np.zeros(t.size)
        x = [np.stack([length * d[k] / t_f**k, z, z + (2.0 if k == 0 else 0.0)], -1) for k in range(5)]
        flat = FlatOutputs(x[0], x[1], x[2], x[3], x[4], z, z, z, z)
        tau = vehicle_state(flat, af).rotor_torques_nm
        return bool(np.abs(flat.vel).max() <= 2.0 and tau.min() >= 0.0 and tau.max() <= af.tau_max_nm)

    best = (math.inf, 0.0)
    for rho in np.geomspace(0.02, 0.5, 25):
        lo, hi = length / 2.0, 3.0 * length / 2.0
        if not ok(rho, hi):
            continue
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if ok(rho, mid) else (mid, hi)
        best = min(best, (hi, float(rho)))
    return best


@pytest.mark.e2e
def test_long_straight_route_approaches_the_rest_to_rest_bound():
    """40 m along x at 2 m/s: no plan beats L / v + v / a (a: the thrust-limited acceleration g sqrt(TW^2 - 1));
    the best cruise-law profile of the straight line (found by bisection, independently of the swarm) is the
    reference the time-weighted plan must come within 3 % of, and that reference itself lies within 6 % of
    L / v (the ramps cost a couple of seconds, not the fixed law's 30 % share: 1 / 0.7 would be 43 % over)."""
    prob = straight_problem(40.0)
    af = prob.airframe
    a_max = af.gravity_mps2 * math.sqrt(af.thrust_to_weight**2 - 1.0)
    bound = 40.0 / 2.0 + 2.0 / a_max
    reference, rho = best_cruise_time(prob)
    res = minimize(prob, seed=0)
    t_f = res.selected.trajectory.t_f
    assert res.selected.certificate.ok
    assert t_f >= bound
    assert reference <= 1.10 * 20.0, reference
    assert t_f <= 1.03 * reference, (t_f, reference, rho)


def g_of(results: list, weighting: Weighting) -> list[float]:
    """The problem's decomposition of each run's selection for ``weighting``, under one normalisation: the
    ideal and nadir over every run's Pareto set."""
    f = np.array([[s.objectives[k] for k in OBJECTIVES] for r in results for s in r.pareto_set if s.feasible])
    norm = Normaliser(5)
    norm.ideal, norm.nadir = f.min(axis=0), f.max(axis=0)
    dec = results[0].decomposition
    lam = np.asarray(weighting.preference)
    out = []
    for r in results:
        sel = r.select(weighting)
        out.append(float(dec(norm(np.array([[sel.objectives[k] for k in OBJECTIVES]])), lam)[0]))
    return out


def test_balanced_and_slow_selections_are_not_worse_than_the_fixed_cruise_law():
    """On seeds 0..4 of the paper scenario, under one normalisation of both methods' Pareto sets: the median
    decomposition value of the balanced and of the harshness-favouring (slowest) selection at the new defaults
    is no worse than the old defaults' (the fixed cruise law, 8 subproblems, 100 iterations), within 5 % of
    the old median (seed noise: the five seeds' g spread by about 20 % either way)."""
    prob = paper_problem()
    new = [minimize(prob, seed=s) for s in range(5)]
    old = [minimize(prob, DecompositionPSO(n_subproblems=8), MaxIterations(100), seed=s,
                    planner=PlannerSettings(time_law="cruise")) for s in range(5)]
    for w in (prob.weighting, Weighting.favouring("harshness")):
        g = g_of(new + old, w)
        assert np.median(g[:5]) <= 1.05 * np.median(g[5:]), (w.preference, g)


def test_separation_is_checked_at_the_position_samples_own_times(rng):
    """Where the dynamics grid also carries the positions (the paper scenario), another vehicle's plan is compared
    at those samples' times: a vehicle hovering on the route is a violation, one far away is not."""
    from dataclasses import replace

    from uavplan.problem import MovingObstacle

    prob = paper_problem()
    hover_at = np.array([[3.0, 3.0, 2.0, 0.0]] * 5)  # a plan that stays put in the middle of the route
    other = Trajectory(SVRPath(3), AdaptiveTimeLaw(0.3, (0.0,) * 8), hover_at, 10.0)
    far = Trajectory(SVRPath(3), AdaptiveTimeLaw(0.3, (0.0,) * 8), hover_at + [50.0, 50.0, 0.0, 0.0], 10.0)
    straight = None
    for mover, expect in ((other, True), (far, False)):
        p = replace(prob, moving_obstacles=(MovingObstacle("other", mover, 0.8),))
        ev = make_evaluator(p, PlannerSettings())
        assert ev._positions_on_dynamics_grid
        if straight is None:  # the straight line through (3, 3): it must pass the hovering vehicle
            straight = ev.space.encode(np.array([[1.5, 1.5, 2.0, 0.0], [3.0, 3.0, 2.0, 0.0], [4.5, 4.5, 2.0, 0.0]]),
                                       1.5, (np.log(0.3), 1.0))
        parts = ev.evaluate(straight[None]).parts[0]
        assert (parts[7] > 0) == expect, parts
