"""Objectives f1..f5 and constraint violations of candidate trajectories, against hand computations and
physical bounds; obstacle signed distances against hand formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavplan import (
    OBJECTIVES,
    TABLE1,
    Box,
    BSplinePath,
    CruiseTimeLaw,
    MissionProblem,
    ParameterError,
    Sphere,
    SVRPath,
    VerticalCylinder,
    World,
)
from uavplan.objectives import VIOLATIONS, Evaluator
from uavplan.scenarios import paper_problem

START, GOAL = (0.0, 0.0, 1.0), (3.0, 4.0, 1.0)  # 5 m; the y axis is the binding one (4 m at 2 m/s: 2 s)
DIST = 5.0
RHO = 0.3
TAU_H = TABLE1.weight_n / 4 * TABLE1.drag_coef_nms2 / TABLE1.thrust_coef_ns2  # hover rotor torque


def line_problem(**kw) -> MissionProblem:
    kw.setdefault("t_max_s", 2000.0)
    return MissionProblem(start=START, goal=GOAL, **kw)


def evaluator(problem: MissionProblem, path=None, n_samples: int = 96, n_waypoints: int = 3) -> Evaluator:
    return Evaluator(problem, path or BSplinePath(n_waypoints), CruiseTimeLaw(RHO), n_waypoints=n_waypoints,
                     n_samples=n_samples)


def on_line(ev: Evaluator, t_f: float) -> np.ndarray:
    """Decision vector with every intermediate waypoint on the straight line, at uniform fractions."""
    frac = np.linspace(0.0, 1.0, ev.space.n_waypoints + 2)[1:-1]
    s, g = np.asarray(ev.problem.start), np.asarray(ev.problem.goal)
    return ev.space.encode(s[None] + frac[:, None] * (g - s)[None], t_f)[None]


def random_candidates(ev: Evaluator, n: int, seed: int) -> np.ndarray:
    r = np.random.default_rng(seed)
    return ev.space.lower + r.random((n, ev.space.n_dims)) * (ev.space.upper - ev.space.lower)


# ---- f1 length, f2 harshness, f3 time on the straight line ---------------------------------------------------
@pytest.mark.parametrize("t_f", [3.0, 15.0, 400.0])
def test_straight_line_length_time_and_harshness(t_f):
    ev = evaluator(line_problem(), n_samples=1001)
    e = ev.evaluate(on_line(ev, t_f))
    f = dict(zip(OBJECTIVES, e.objectives[0], strict=True))
    # the spline through collinear, uniformly spaced knots is the line itself, flown as D s(tau): the integral
    # of the speed is D (s(1) - s(0)); trapezoid error on the C^3 speed profile with h = 1e-3: < 1e-9
    np.testing.assert_allclose(f["length"], DIST, rtol=1e-9)
    assert f["time"] == t_f
    # |F'''| = D |s'''| / t_f^2 and the integral of |s'''| over one ramp is (c / rho) * 2 max R' with
    # max R' = R'(1/2) = 140 / 64: harshness = D / t_f^2 * 4 * 140 / 64 * c / rho. Trapezoid of a function
    # with kinks (sign changes of s'''), h = 1e-3 / rho in the ramp variable: O(h^2) ~ 1e-5 relative
    c = 1.0 / (1.0 - RHO)
    np.testing.assert_allclose(f["harshness"], DIST / t_f**2 * 4 * 140 / 64 * c / RHO, rtol=1e-4)


def test_harshness_and_length_scale_with_t_f():
    """Same geometry flown slower: length unchanged, jerk ~ 1/t_f^3 so its integral ~ 1/t_f^2 (yaw fixed)."""
    ev = evaluator(line_problem(), path=SVRPath(3))
    x = random_candidates(ev, 6, seed=1)
    x2 = x.copy()
    x2[:, -1] = 2.0 * x[:, -1]
    a, b = ev.evaluate(x).objectives, ev.evaluate(x2).objectives
    np.testing.assert_allclose(b[:, 0], a[:, 0], rtol=1e-12)  # the grid is in tau: exact up to round-off
    np.testing.assert_allclose(b[:, 1], a[:, 1] / 4.0, rtol=1e-12)
    np.testing.assert_array_equal(b[:, 2], x2[:, -1])


def test_length_is_at_least_the_straight_distance():
    """Any path from start to goal is at least as long as the segment joining them."""
    for path in (SVRPath(3), BSplinePath(3), SVRPath(5, sigma_rel=1.0)):
        ev = evaluator(line_problem(), path=path, n_waypoints=path.n_waypoints)
        f1 = ev.evaluate(random_candidates(ev, 64, seed=2)).objectives[:, 0]
        assert np.all(f1 >= DIST * (1 - 1e-6))  # quadrature (96 samples) can shave ~1e-8 off a near-straight path


# ---- f4 energy -----------------------------------------------------------------------------------------------
def test_energy_is_bounded_below_by_hover():
    """Rest to rest, sum_i tau_i^2 >= (sum_i tau_i)^2 / 4 = (k T)^2 / 4 and the integral of T is at least
    m g t_f (T >= m |a + g e3| and the accelerations integrate to zero), so by Cauchy-Schwarz
    f4 >= k^2 (m g)^2 t_f / 4 = 4 tau_h^2 t_f, equality only in hover. The discrete (trapezoid) version holds
    up to the quadrature error of the integral of a_z, which vanishes to O(h^4) for rest-to-rest laws."""
    for problem in (line_problem(), paper_problem()):
        for path in (SVRPath(3), BSplinePath(3)):
            ev = evaluator(problem, path=path)
            x = random_candidates(ev, 64, seed=3)
            f = ev.evaluate(x).objectives
            assert np.all(f[:, 3] >= 4 * TAU_H**2 * f[:, 2] * (1 - 1e-6))


def test_energy_tends_to_hover_energy_on_a_slow_flight():
    t_f = 1500.0  # accelerations ~ D / t_f^2 ~ 2e-6 m/s^2: rotor torques within ~1e-6 relative of hover
    ev = evaluator(line_problem())
    e = ev.evaluate(on_line(ev, t_f))
    np.testing.assert_allclose(e.objectives[0, 3], 4 * TAU_H**2 * t_f, rtol=1e-5)
    np.testing.assert_allclose(e.shaft_energy_j[0], 4 * TAU_H * math.sqrt(TABLE1.weight_n / 4 / TABLE1.thrust_coef_ns2)
                               * t_f, rtol=1e-5)  # 4 rotors at P_h = tau_h w_h
    assert e.body_torque_integral[0] < 1e-12 * t_f  # body torques ~ J alpha ~ 1e-8 N m
    weighted = evaluator(line_problem(torque_weights=(1.0, 2.0, 3.0, 4.0)))
    np.testing.assert_allclose(weighted.evaluate(on_line(weighted, t_f)).objectives[0, 3], 10 * TAU_H**2 * t_f,
                               rtol=1e-5)  # tau^T R tau with R = diag(1, 2, 3, 4) at equal torques


# ---- violations ----------------------------------------------------------------------------------------------
def test_safe_slow_candidate_has_exactly_zero_violation():
    ev = evaluator(line_problem(world=World.of([Sphere("ball", (1.5, -2.0, 1.0), 0.5)])))
    e = ev.evaluate(on_line(ev, 15.0))
    assert e.violation[0] == 0.0 and np.all(e.parts == 0.0) and e.feasible[0]
    np.testing.assert_array_equal(e.relaxed, e.objectives)  # nothing to relax


def test_candidate_through_an_obstacle_is_penalised_by_its_penetration():
    ball = Sphere("ball", (1.5, 2.0, 1.0), 0.5)  # centred on the segment
    prob = line_problem(world=World.of([ball]))
    ev = evaluator(prob)
    t_f = 15.0
    e = ev.evaluate(on_line(ev, t_f))
    s = CruiseTimeLaw(RHO).derivatives(np.linspace(0.0, 1.0, 96))[0]
    pos = np.asarray(START) + s[:, None] * (np.asarray(GOAL) - np.asarray(START))
    sd = np.linalg.norm(pos - np.array([1.5, 2.0, 1.0]), axis=1) - 0.5
    # eq. 11 as intended: mean penetration of the (safety + margin) sphere, normalised by obstacle + safety
    expected = np.mean(np.maximum(0.3 + 0.02 - sd, 0.0)) / (0.5 + 0.3)
    np.testing.assert_allclose(e.parts[0, VIOLATIONS.index("obstacle")], expected, rtol=1e-12)
    assert e.violation[0] == pytest.approx(expected, rel=1e-12)  # the only violated constraint, weight 1
    np.testing.assert_allclose(e.min_clearance_m[0], sd.min() - 0.3, atol=1e-12)
    np.testing.assert_allclose(e.relaxed[0, 0], e.objectives[0, 0] * (1 + 100.0 * expected), rtol=1e-12)


def test_too_fast_candidate_violates_the_speed_limit():
    ev = evaluator(line_problem())
    t_f = ev.t_f_floor_s  # peak speed exactly v_max on y, above the sampled limit 0.99 v_max
    np.testing.assert_allclose(t_f, 4.0 / 2.0 / (1 - RHO), rtol=1e-15)
    e = ev.evaluate(on_line(ev, t_f))
    rate = CruiseTimeLaw(RHO).derivatives(np.linspace(0.0, 1.0, 96))[1]
    for axis, d in zip("xyz", (3.0, 4.0, 0.0), strict=True):
        v = d / t_f * rate
        expected = np.mean(np.maximum(np.abs(v) / (2.0 * 0.99) - 1.0, 0.0))
        np.testing.assert_allclose(e.parts[0, VIOLATIONS.index(f"velocity_{axis}")], expected, atol=1e-12)
    assert e.parts[0, VIOLATIONS.index("velocity_y")] > 0 and e.violation[0] > 0
    # 4 m in 2.86 s rest to rest needs ~6 m/s^2 peaks: beyond thrust/weight 1.31, so torques are violated too
    assert e.parts[0, VIOLATIONS.index("torque")] > 0


def test_leaving_the_flight_volume_is_a_violation():
    prob = line_problem(world=World.of([], (-1.0, -1.0, 0.0), (4.0, 5.0, 3.0)))
    ev = evaluator(prob)
    frac = np.array([0.25, 0.5, 0.75])
    wp = np.asarray(START) + frac[:, None] * (np.asarray(GOAL) - np.asarray(START))
    wp[1, 2] = 3.5  # the middle knot 0.5 m above the ceiling
    e = ev.evaluate(ev.space.encode(wp, 15.0)[None])
    assert e.parts[0, VIOLATIONS.index("bounds")] > 0
    traj = ev.trajectory(ev.space.encode(wp, 15.0))
    z = traj.flat_outputs(np.linspace(0.0, 15.0, 96)).pos[:, 2]
    np.testing.assert_allclose(e.parts[0, VIOLATIONS.index("bounds")], np.mean(np.maximum(z - 3.0, 0.0)),
                               atol=1e-12)  # same samples, mean excess above z_max


# ---- contract over every objective ---------------------------------------------------------------------------
@pytest.mark.parametrize("path", [SVRPath(3), BSplinePath(3), SVRPath(3, C=0.5)], ids=["svr", "bspline", "svr-qp"])
def test_every_objective_is_finite_and_non_negative(path):
    assert OBJECTIVES == ("length", "harshness", "time", "energy", "aging")
    ev = evaluator(paper_problem(), path=path)
    x = random_candidates(ev, 40, seed=4)
    e = ev.evaluate(x)
    assert e.objectives.shape == (40, 5) and e.relaxed.shape == (40, 5) and e.parts.shape == (40, len(VIOLATIONS))
    assert np.all(np.isfinite(e.objectives)) and np.all(e.objectives >= 0)
    assert np.all(np.isfinite(e.violation)) and np.all(e.violation >= 0) and np.all(e.parts >= 0)
    np.testing.assert_array_equal(e.objectives[:, OBJECTIVES.index("time")], x[:, -1])
    np.testing.assert_allclose(e.violation, e.parts.sum(axis=1), rtol=1e-12)  # unit omega weights
    assert np.all(e.relaxed[:, 0] >= e.objectives[:, 0])
    np.testing.assert_array_equal(e.relaxed[:, 1:], e.objectives[:, 1:])
    # evaluating one candidate at a time gives the same numbers as the batch (up to summation order)
    for i in (0, 17):
        np.testing.assert_allclose(ev.evaluate(x[i:i + 1]).objectives[0], e.objectives[i], rtol=1e-12)


def test_decision_space_of_the_paper_problem():
    ev = evaluator(paper_problem())
    # fixed altitude and fixed yaw: x, y free per waypoint, then t_f
    assert ev.space.n_dims == 3 * 2 + 1
    np.testing.assert_array_equal(ev.space.lower[:-1], np.tile([-1.0, -1.0], 3))
    np.testing.assert_array_equal(ev.space.upper[:-1], np.tile([7.0, 7.0], 3))
    np.testing.assert_allclose(ev.space.lower[-1], 6.0 / 2.0 / (1 - RHO), rtol=1e-15)
    vals, t_f = ev.space.knots(random_candidates(ev, 3, seed=5))
    np.testing.assert_array_equal(vals[:, 0], np.tile([0.0, 0.0, 2.0, 0.0], (3, 1)))
    np.testing.assert_array_equal(vals[:, -1], np.tile([6.0, 6.0, 2.0, 0.0], (3, 1)))
    np.testing.assert_array_equal(vals[:, :, 2], 2.0)


# ---- obstacles -----------------------------------------------------------------------------------------------
def test_sphere_signed_distance():
    s = Sphere("s", (1.0, 2.0, 3.0), 1.0)
    pts = np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 4.0], [4.0, 6.0, 3.0], [1.5, 2.0, 3.0]])
    hand = np.linalg.norm(pts - [1.0, 2.0, 3.0], axis=1) - 1.0  # |p - c| - r
    np.testing.assert_allclose(s.signed_distance(pts), hand, atol=1e-15)
    np.testing.assert_allclose(hand, [-1.0, 0.0, 4.0, -0.5], atol=1e-15)


def test_infinite_cylinder_ignores_altitude():
    c = VerticalCylinder("c", (1.0, 1.0), 0.5)
    pts = np.array([[1.0, 1.0, -100.0], [1.5, 1.0, 3.0], [4.0, 5.0, 1e3]])
    np.testing.assert_allclose(c.signed_distance(pts), [-0.5, 0.0, 4.5], atol=1e-15)  # horizontal |.| - r


def test_finite_cylinder_signed_distance():
    c = VerticalCylinder("c", (1.0, 1.0), 0.5, z_min_m=0.0, z_max_m=3.0)
    pts = np.array([
        [1.0, 1.0, 1.5],  # deep inside: nearest is the side, -0.5
        [1.0, 1.0, 2.9],  # just under the top cap: -0.1
        [1.0, 1.0, 4.0],  # above the axis: 1.0 to the cap
        [2.0, 1.0, 4.0],  # beyond the rim: to the rim circle, sqrt(0.5^2 + 1^2)
        [1.5, 1.0, 1.0],  # on the side
        [1.2, 1.0, 0.0],  # on the bottom cap
        [1.0, 3.0, 1.5],  # beside: 2 - 0.5
    ])
    np.testing.assert_allclose(c.signed_distance(pts), [-0.5, -0.1, 1.0, math.sqrt(1.25), 0.0, 0.0, 1.5],
                               atol=1e-15)


def test_box_signed_distance_with_yaw():
    b = Box("b", (0.0, 0.0, 1.0), (2.0, 1.0, 2.0), yaw_rad=math.pi / 4)
    r = math.sqrt(0.5)
    pts = np.array([
        [0.0, 0.0, 1.0],  # centre: -min half size = -0.5
        [1.0, 1.0, 1.0],  # along the rotated long axis at sqrt(2): sqrt(2) - 1 outside
        [r, r, 1.0],  # on the end face (local x = 1)
        [-0.5 * r, 0.5 * r, 1.0],  # on the long face (local y = 0.5)
        [0.0, 0.0, 3.0],  # above: 1 m over the top face
        [2 * r, 2 * r, 3.0],  # local (2, 0, 2) -> corner region: sqrt(1^2 + 1^2)
    ])
    np.testing.assert_allclose(b.signed_distance(pts), [-0.5, math.sqrt(2) - 1, 0.0, 0.0, 1.0, math.sqrt(2)],
                               atol=1e-12)


@pytest.mark.parametrize("obstacle", [Sphere("s", (1.0, 2.0, 2.0), 0.8), VerticalCylinder("c", (1.0, 2.0), 0.6),
                                      Box("b", (1.0, 2.0, 2.0), (1.0, 2.0, 3.0), 0.4)], ids=str)
def test_cross_sections_lie_inside_the_obstacle(obstacle):
    """The horizontal sections (used for the seeding and the planner's lower bound) are inscribed: every vertex is
    on or inside the true surface."""
    sec = obstacle.cross_section(2.3)
    xy = np.asarray(sec.exterior.coords)
    d = obstacle.signed_distance(np.column_stack([xy, np.full(len(xy), 2.3)]))
    assert np.all(d <= 1e-12)
    assert np.abs(d).max() < 1e-12  # vertices on the surface, too
    assert obstacle.cross_section(10.0) is None or isinstance(obstacle, VerticalCylinder)


def test_world_clearance_and_bounds():
    w = World.of([Sphere("a", (0.0, 0.0, 0.0), 1.0), VerticalCylinder("b", (5.0, 0.0), 1.0)],
                 (-2.0, -2.0, -2.0), (8.0, 2.0, 2.0))
    pts = np.array([[2.5, 0.0, 0.0], [0.0, 0.0, 0.5], [9.0, 3.0, 0.0]])
    np.testing.assert_allclose(w.signed_distances(pts), [[1.5, 1.5], [-0.5, 4.0], [math.sqrt(90) - 1, 4.0]],
                               atol=1e-12)
    np.testing.assert_allclose(w.clearance(pts), [1.5, -0.5, 4.0], atol=1e-12)
    np.testing.assert_allclose(w.bounds_excess(pts), [0.0, 0.0, 1.0], atol=1e-15)  # max over axes of the excess
    assert np.all(np.isinf(World().clearance(pts)))


def test_obstacle_errors():
    with pytest.raises(ParameterError, match=r"obstacle 's': radius_m must be > 0 and finite, got -1\.0"):
        Sphere("s", (0.0, 0.0, 0.0), -1.0)
    with pytest.raises(ParameterError, match=r"obstacle 'c': center_xy_m must be 2 finite numbers"):
        VerticalCylinder("c", (0.0, 0.0, 1.0), 1.0)
    with pytest.raises(ParameterError, match=r"obstacle 'c': z_min_m must be < z_max_m, got 2\.0 and 1\.0"):
        VerticalCylinder("c", (0.0, 0.0), 1.0, z_min_m=2.0, z_max_m=1.0)
    with pytest.raises(ParameterError, match=r"obstacle 'b': size_m must be > 0 and finite, got 0\.0"):
        Box("b", (0.0, 0.0, 0.0), (1.0, 0.0, 1.0))
    with pytest.raises(ParameterError, match=r"obstacle names must be unique, \['a'\] appear more than once"):
        World.of([Sphere("a", (0.0, 0.0, 0.0), 1.0), Sphere("a", (5.0, 0.0, 0.0), 1.0)])
    with pytest.raises(ParameterError, match="bounds_min_m must be below bounds_max_m on every axis"):
        World.of([], (0.0, 0.0, 0.0), (1.0, 0.0, 1.0))


def test_paper_layout_blocks_the_straight_line():
    """The built-in paper scenario (the planner tests rely on it) needs a detour: the straight segment at z = 2
    comes closer than the safety radius to an obstacle."""
    prob = paper_problem()
    seg = np.linspace(prob.start[:3], prob.goal[:3], 2001)
    assert prob.world.clearance(seg).min() < prob.safety_radius_m


def test_world_of_accepts_array_bounds():
    w = World.of([], np.array([-1.0, -1.0, 0.0]), np.array([7.0, 7.0, 4.0]))
    assert w == World.of([], (-1.0, -1.0, 0.0), (7.0, 7.0, 4.0))
