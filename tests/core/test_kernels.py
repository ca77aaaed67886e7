"""The compiled kernels of the swarm's evaluation (uavplan.kernels) against their NumPy references: kernel by kernel
on random inputs, and the whole Evaluation of random candidates of several problems, compiled against reference.

Tolerances: the kernels evaluate the references' formulas term by term, in the same order where the order is
visible; what differs is the order of a few sums (numpy sums pairwise, BLAS with FMA) and x**3 as a product
against libm's pow, each a few ulp. Relative 1e-9 of each figure's scale leaves three orders of magnitude for
their growth through the flatness chain (snap enters the body torques over |t| ~ g)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from uavplan import Box, MissionProblem, PlannerSettings, Sphere, World, kernels
from uavplan.aging import AgingParameters, PhysicalAging, _fatigue_surrogate
from uavplan.airframe import TABLE1
from uavplan.flatness import state_components
from uavplan.obstacles import VerticalCylinder
from uavplan.planner import initial_guesses, make_evaluator
from uavplan.problem import MovingObstacle
from uavplan.scenarios import paper_problem
from uavplan.trajectory import (
    _FALLING,
    WARP_RATE_BOUNDS,
    AdaptiveTimeLaw,
    SVRPath,
    Trajectory,
    WarpFitter,
    _warp_monomials,
    adaptive_derivatives,
    compose,
    hermite_rows,
)

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")
RTOL = 1e-9


def _close(a, b, name, rtol=RTOL, floor=1e-300):
    """a and b agree to rtol of b's scale (its largest magnitude, per column for 2-D figures, at least floor)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, name
    scale = np.maximum(np.abs(b).max(axis=0) if b.ndim == 2 else np.abs(b).max(initial=0.0), floor)
    np.testing.assert_allclose(a / scale, b / scale, rtol=0, atol=rtol, err_msg=name)


# ---- problems ------------------------------------------------------------------------------------------------------
def _site() -> MissionProblem:
    world = World.of([Box("hall", center_m=(10.0, 2.0, 3.0), size_m=(4.0, 6.0, 6.0), yaw_rad=0.3),
                      Sphere("tree", center_m=(20.0, -3.0, 4.0), radius_m=2.0),
                      VerticalCylinder("mast", center_xy_m=(15.0, 4.0), radius_m=0.8, z_min_m=0.0, z_max_m=7.0)],
                     bounds_min_m=(-5.0, -15.0, 0.0), bounds_max_m=(35.0, 15.0, 15.0))
    return MissionProblem(start=(0.0, 0.0, 2.0, 0.0), goal=(30.0, 1.0, 6.0, 1.0), world=world, name="site")


def _fenced() -> MissionProblem:
    """A geofence with an exclusion zone, an energy budget and another vehicle's plan across the route."""
    from uavplan.geofence import ExclusionZone, Geofence

    zone = ExclusionZone("no-fly", ((8.0, -2.0), (12.0, -2.0), (12.0, 2.0), (8.0, 2.0)))
    fence = Geofence(((-3.0, -10.0), (25.0, -10.0), (25.0, 10.0), (-3.0, 10.0)), floor_m=0.5, ceiling_m=12.0,
                     exclusions=(zone,))
    world = World.of([Sphere("tree", center_m=(15.0, 3.0, 3.0), radius_m=1.5)], (-3.0, -10.0, 0.0),
                     (25.0, 10.0, 12.0), fence)
    knots = np.array([[10.0, -8.0, 3.0, 0.0], [10.0, -3.0, 3.0, 0.0], [10.0, 3.0, 3.0, 0.0], [10.0, 6.0, 3.0, 0.0],
                      [10.0, 8.0, 3.0, 0.0]])
    crossing = Trajectory(SVRPath(3), AdaptiveTimeLaw(0.3, (0.0,) * 8), knots, 40.0)  # slow: the swarm meets it
    return MissionProblem(start=(0.0, 0.0, 3.0, 0.0), goal=(22.0, 1.0, 4.0, 0.5), world=world, name="fenced",
                          energy_budget_j=1700.0, moving_obstacles=(MovingObstacle("other", crossing, 0.8),))


def _meshed() -> MissionProblem:
    """A mesh obstacle (the fleet's signed distance grid) and a capped cylinder."""
    trimesh = pytest.importorskip("trimesh")
    from uavplan.fleet.world import MeshObstacle

    m = trimesh.creation.box((3.0, 4.0, 5.0))
    m.apply_translation((8.0, 0.5, 2.5))
    world = World.of([MeshObstacle("block", m.vertices, m.faces, pitch_m=0.25, cache=False),
                      VerticalCylinder("pole", center_xy_m=(13.0, -1.0), radius_m=0.5, z_min_m=0.0, z_max_m=4.0)],
                     (-3.0, -8.0, 0.0), (20.0, 8.0, 10.0))
    return MissionProblem(start=(0.0, 0.0, 2.0, 0.0), goal=(17.0, 0.0, 3.0, 0.0), world=world, name="meshed")


PROBLEMS = {"paper": paper_problem, "site": _site, "fenced": _fenced, "meshed": _meshed}


@pytest.mark.parametrize(("case", "settings"), [
    ("paper", {}), ("site", {}), ("fenced", {}), ("meshed", {}),
    ("site", {"method": "bspline"}),  # adaptive laws on a path that is not tabulated
    ("paper", {"svr_C": 100.0}),  # the QP path (active box constraints): evaluated directly
    ("paper", {"time_law": "cruise"}), ("site", {"time_law": "cruise"}),  # one law for every candidate
])
def test_compiled_evaluation_equals_the_reference(case, settings, rng):
    """Random candidates over the whole decision space and candidates around the seed routes: objectives, relaxed
    objectives, every penalty column, the violation, the body torque and shaft energy integrals, the clearance
    and t_f agree to round-off (relative 1e-9 of each figure's scale)."""
    problem = PROBLEMS[case]()
    ev = make_evaluator(problem, PlannerSettings(**settings))
    lo, hi = ev.space.lower, ev.space.upper
    guesses = initial_guesses(problem, ev)
    near = guesses[rng.integers(0, len(guesses), 24)] + rng.normal(0.0, 0.02, (24, lo.size)) * (hi - lo)
    x = np.vstack([lo + rng.random((40, lo.size)) * (hi - lo), np.clip(near, lo, hi)])
    ev.compiled = True
    fast = ev.evaluate(x)
    ev.compiled = False
    ref = ev.evaluate(x)
    for name in ("objectives", "relaxed", "body_torque_integral", "shaft_energy_j"):
        _close(getattr(fast, name), getattr(ref, name), name)
    # the penalties are mean violations relative to their limits (the boundary's in m of a route of metres): their
    # scale is at least 1 even where every candidate of a batch keeps a column near 0 (the QP path's end error of
    # nanometres moves by 1e-11 m with the warp's round-off)
    _close(fast.parts, ref.parts, "parts", floor=1.0)
    _close(fast.violation, ref.violation, "violation", floor=1.0)
    assert np.array_equal(np.isinf(fast.min_clearance_m), np.isinf(ref.min_clearance_m))
    finite = np.isfinite(ref.min_clearance_m)
    np.testing.assert_allclose(fast.min_clearance_m[finite], ref.min_clearance_m[finite], rtol=0, atol=1e-9)
    flipped = fast.feasible != ref.feasible  # only a violation at round-off may change sides
    assert not flipped.any() or np.abs(ref.violation[flipped]).max() < 1e-12
    if ev.adaptive:  # the trajectories the planner builds from the same vectors fly the same t_f
        ev.compiled = True
        np.testing.assert_allclose([t.t_f for t in ev.trajectories(x[:4])], fast.objectives[:4, 2], rtol=1e-12)
    if case == "fenced":  # the fence, the budget and the other vehicle are all measured here
        cols = [ev.columns.index(c) for c in ("geofence", "energy_budget", "separation")]
        assert np.all((ref.parts[:, cols] > 0).any(axis=0))


def test_the_qp_case_is_the_untabulated_path(rng):
    ev = make_evaluator(paper_problem(), PlannerSettings(svr_C=100.0))
    x = ev.space.lower + rng.random((40, ev.space.n_dims)) * (ev.space.upper - ev.space.lower)
    vals, _ = ev.space.knots(x)
    assert not ev.path.engine.is_linear_for(np.moveaxis(vals[:, :, :2], 1, 2).reshape(-1, vals.shape[1])).all()


# ---- kernel by kernel ----------------------------------------------------------------------------------------------
def _flight_inputs(rng, b=12, m=40):
    """Path derivatives (5, 4, B, M) of the size of real ones, laws (5, B, M) with s' > 0, t_f, dt."""
    p = rng.normal(0.0, 1.0, (5, 4, b, m)) * np.array([10.0, 15.0, 40.0, 150.0, 600.0])[:, None, None, None]
    p[0, 3] = rng.uniform(-np.pi, np.pi, (b, m))
    p[1:, 3] *= 0.05
    law = rng.normal(0.0, 1.0, (5, b, m))
    law[1] = rng.uniform(0.2, 2.0, (b, m))
    t_f = rng.uniform(5.0, 40.0, b)
    dt = rng.uniform(0.01, 0.1, (b, m))
    return p, law, t_f, dt


def test_flight_equals_compose_and_state_components(rng):
    p, law, t_f, dt = _flight_inputs(rng)
    p[:, 3, :3] = p[:, 3, :1]  # a fixed heading on some candidates: one cosine for all their samples
    p[1:, 3, :3] = 0.0
    af = TABLE1
    d_ref = compose(p, law, t_f)
    st = state_components(tuple(d_ref[2, :3]), tuple(d_ref[3, :3]), tuple(d_ref[4, :3]), d_ref[0, 3], d_ref[1, 3],
                          d_ref[2, 3], af)
    tau_ref = np.stack(st.rotor_thrusts_n) * af.torque_ratio_m
    speeds = np.sqrt(np.maximum(tau_ref / af.torque_ratio_m, 0.0) / af.thrust_coef_ns2)
    shaft_ref = np.sum(np.sum(tau_ref * speeds, axis=0) * dt, axis=-1)
    m_sq = np.sum((st.torques[0] ** 2 + st.torques[1] ** 2 + st.torques[2] ** 2) * dt, axis=-1)
    d, tau, shaft, torque = kernels.flight(p, law, t_f, dt, af)
    for k in range(5):
        _close(d[k], d_ref[k], f"derivative {k}")
    _close(tau, tau_ref, "rotor torques")
    _close(shaft, shaft_ref, "shaft energy")
    _close(torque, m_sq, "body torque integral")
    # law None: the path already holds the time derivatives, which come back as they are
    d2, tau2, shaft2, torque2 = kernels.flight(d_ref, None, t_f, dt, af)
    assert d2 is d_ref or np.array_equal(d2, d_ref)
    _close(tau2, tau_ref, "rotor torques, composed")
    _close(shaft2, shaft_ref, "shaft energy, composed")


def test_law_and_path_equal_adaptive_derivatives_and_hermite_rows(rng):
    b, m, g, n_modes = 9, 50, 65, 8
    rho = rng.uniform(0.01, 0.5, b)
    warp = rng.normal(0.0, 0.1, (b, n_modes))
    tau = np.sort(rng.uniform(-0.05, 1.05, (b, m)), axis=1)  # beyond both ends too: at rest there
    vary = np.array([0, 2, 3])
    table = rng.normal(0.0, 1.0, (6, g, b, vary.size))  # (orders + 1, G, B, Dv), as hermite_rows reads it
    const = rng.normal(0.0, 5.0, (4, b))
    v_lim = np.array([1.5, 2.0, 0.7])
    mono = _warp_monomials(warp)
    falling = np.ascontiguousarray(_FALLING[:, :mono.shape[1]])
    law, path, peak = kernels.law_and_path(tau, rho, mono, falling, np.ascontiguousarray(table.transpose(2, 3, 0, 1)),
                                           5, vary, const, v_lim)
    law_ref = adaptive_derivatives(tau, rho, warp)
    for k in range(5):
        _close(law[k], law_ref[k], f"law derivative {k}")
    path_ref = hermite_rows(table, law_ref[0], 5)  # (5, B, M, Dv)
    for j, a in enumerate(vary):
        for k in range(5):
            _close(path[k, a], path_ref[k, :, :, j], f"path axis {a} derivative {k}")
    assert np.array_equal(path[0, 1], np.broadcast_to(const[1][:, None], (b, m)))  # the fixed axis holds its value
    assert not path[1:, 1].any()
    rate = np.abs(path_ref[1, :, :, :2] * law_ref[1][:, :, None]) / v_lim[[0, 2]]  # the varying axes x and z
    _close(peak, rate.max(axis=(1, 2)), "peak rate")
    by_candidate = np.ascontiguousarray(table.transpose(2, 3, 0, 1))
    law1, path1, peak1 = kernels.law_and_path(tau, rho, mono, falling, by_candidate, 1, vary, const, v_lim)
    _close(law1[0], adaptive_derivatives(tau, rho, warp, orders=1)[0], "law, orders 1")
    _close(path1[0, 0], path_ref[0, :, :, 0], "positions, orders 1")
    assert not peak1.any()


def test_dynamics_grid_equals_the_reference(rng):
    ev = make_evaluator(paper_problem(), PlannerSettings())
    rho = rng.uniform(0.01, 0.5, 20)
    ev.compiled = False
    tau, w = ev._dynamics_grid(rho)
    ev.compiled = True
    tau_c, w_c = ev._dynamics_grid(rho)
    np.testing.assert_array_equal(tau_c, tau)  # the same operations on the same numbers
    np.testing.assert_array_equal(w_c, w)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, rtol=1e-14)  # trapezoid weights of [0, 1]


def test_warp_fit_equals_the_reference(rng):
    """Paths of random candidates of the 3-D site (the fitter's real inputs) and random ones: the same warps."""
    fitter = WarpFitter(n_grid=65)
    ev = make_evaluator(_site(), PlannerSettings())
    lo, hi = ev.space.lower, ev.space.upper
    vals, _ = ev.space.knots(lo + rng.random((30, lo.size)) * (hi - lo))
    table = ev.path.evaluate(vals[:, :, :3], fitter.grid, orders=3)  # (3, 3, B, G)
    v_max = np.array([2.0, 2.0, 1.0])
    # speeds along the path varying over e^+-2: warps that hit both rate bounds (WARP_RATE_BOUNDS), and shrink
    g = fitter.grid
    speed = np.exp(2.0 * np.sin(2 * np.pi * (g * rng.uniform(0.5, 2.0, (30, 1)) + rng.uniform(0.0, 1.0, (30, 1)))))
    varied = (np.stack([speed, 0.3 * speed, 0.1 * speed]), rng.normal(0.0, 1.0, (3, 30, 65)))
    for d1, d2 in ((table[1], table[2]), (rng.normal(0, 3, (3, 30, 65)), rng.normal(0, 30, (3, 30, 65))), varied):
        a_lat = rng.uniform(2.0, 10.0, 30)
        strength = rng.uniform(0.5, 1.0, 30)
        ref = fitter.fit(d1, d2, v_max, a_lat, strength)
        _close(fitter.fit(d1, d2, v_max, a_lat, strength, compiled=True), ref, "warp terms")
        assert np.abs(ref).max() > 0.01  # warps that do something
    rate = ref @ fitter._slope.T + 1.0  # w' of the last (varied) set on the fine grid
    assert np.isclose(rate.max(axis=1), WARP_RATE_BOUNDS[1]).any() and np.isclose(rate.min(axis=1),
                                                                                   WARP_RATE_BOUNDS[0]).any()


def test_fatigue_surrogate_equals_the_reference(rng):
    x = np.cumsum(rng.normal(0.0, 1.0, (300, 80)), axis=1) + 5.0  # thrust-like histories
    x[:50] = np.abs(x[:50])
    _close(kernels.fatigue_surrogate(x, 3.0), _fatigue_surrogate(x, 3.0), "surrogate")
    _close(kernels.fatigue_surrogate(x, 4.2), _fatigue_surrogate(x, 4.2), "surrogate, m = 4.2")
    # integer histories with flat stretches, repeated maxima, nested excursions and zeros: every sum is exact, so
    # the run scan and the array form must agree bit for bit
    h = rng.integers(0, 7, (2000, 30)).astype(float)
    h[:, 10:15] = h[:, 10:11]
    h[::7, :3] = 0.0
    h[::11] = np.repeat(h[::11, :1], 30, axis=1)  # constant histories
    np.testing.assert_array_equal(kernels.fatigue_surrogate(h, 3.0), _fatigue_surrogate(h, 3.0))


@pytest.mark.parametrize("exponent", [3.0, 10.0 / 3.0])  # ball and roller bearings (ISO 281)
def test_aging_objective_equals_the_reference(exponent, rng):
    model = PhysicalAging(parameters=replace(AgingParameters(), bearing_life_exponent=exponent))
    f = TABLE1.hover_thrust_per_rotor_n * (1.0 + 0.3 * np.cumsum(rng.normal(0.0, 0.1, (4, 16, 70)), axis=-1))
    f[:, :2, :5] = -0.1  # negative thrust: no speed, no bearing load
    dt = rng.uniform(0.05, 0.2, (16, 70))
    ref = model.objective(f, dt, TABLE1)
    _close(model.compiled_objective(f, dt, TABLE1), ref, "f5")
    brg, energy = kernels.bearing_and_energy(f, dt, 1.0 / TABLE1.thrust_coef_ns2, exponent, TABLE1.torque_ratio_m,
                                             1.0 / model.parameters.drive_efficiency,
                                             model.parameters.avionics_power_w)
    brg_ref, energy_ref = model._bearing_and_energy(f, dt, TABLE1)
    _close(brg * model._bearing_scale(), brg_ref, "bearing damage")
    _close(energy, energy_ref, "electrical energy")


@pytest.mark.parametrize("obstacle", [
    Sphere("s", center_m=(1.0, -2.0, 3.0), radius_m=1.2),
    VerticalCylinder("c", center_xy_m=(0.5, 1.0), radius_m=0.7),
    VerticalCylinder("capped", center_xy_m=(0.5, 1.0), radius_m=0.7, z_min_m=1.0, z_max_m=4.0),
    Box("b", center_m=(0.0, 0.5, 2.0), size_m=(2.0, 3.0, 1.5), yaw_rad=0.7),
])
def test_penetration_kernels_equal_the_distance_functions(obstacle, rng):
    x, y, z = (rng.uniform(-4.0, 5.0, (20, 60)) for _ in range(3))
    pen, low = obstacle.penetration_xyz(x, y, z, 0.9, compiled=True)
    d = obstacle.distance_xyz(x, y, z)  # the signed distance itself
    np.testing.assert_allclose(pen, np.maximum(0.9 - d, 0.0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(low, d.min(axis=-1), rtol=0, atol=1e-12)
    assert (pen > 0).any() and (pen == 0).any()


def test_grid_penetration_is_trilinear_interpolation(rng):
    """Against scipy's trilinear interpolation of the same grid: inside the grid's box the interpolated distance,
    outside no penetration; each row's least distance, at most the band."""
    from scipy.interpolate import RegularGridInterpolator

    grid = rng.normal(1.0, 1.0, (9, 7, 6)).astype(np.float32)
    origin, pitch, band = np.array([-1.0, 2.0, 0.5]), 0.3, 3.0
    upper = origin + (np.array(grid.shape) - 1) * pitch
    axes = [origin[i] + pitch * np.arange(grid.shape[i]) for i in range(3)]
    x, y, z = (rng.uniform(origin[i] - 0.3, upper[i] + 0.3, (15, 40)) for i in range(3))
    pen, low = kernels.grid_penetration(x, y, z, grid, origin, upper, pitch, 1.2, band)
    inside = np.all([(c >= origin[i]) & (c <= upper[i]) for i, c in enumerate((x, y, z))], axis=0)
    sd = RegularGridInterpolator(axes, grid.astype(float))(np.stack([x[inside], y[inside], z[inside]], axis=-1))
    np.testing.assert_allclose(pen[inside], np.maximum(1.2 - sd, 0.0), rtol=0, atol=1e-9)
    assert not pen[~inside].any()
    expect = np.full(15, band)
    np.minimum.at(expect, np.nonzero(inside)[0], sd)
    np.testing.assert_allclose(low, expect, rtol=0, atol=1e-9)
    assert inside.any() and (~inside).any()


def test_mesh_penetration_compiled_equals_the_reference(rng):
    problem = _meshed()
    block = problem.world.obstacles[0]
    lo, hi = block.penetration_box_m(0.5)
    x, y, z = (rng.uniform(lo[i] - 0.5, hi[i] + 0.5, (10, 50)) for i in range(3))
    pen, low = block.penetration_xyz(x, y, z, 0.5, compiled=True)
    pen_ref, low_ref = block.penetration_xyz(x, y, z, 0.5)
    np.testing.assert_allclose(pen, pen_ref, rtol=0, atol=1e-9)
    np.testing.assert_allclose(low, low_ref, rtol=0, atol=1e-9)
    assert (pen > 0).any() and math.isfinite(float(low.max()))


def test_rainflow_equals_the_package(rng):
    """The rainflow package's count (reversals, three-point rule, half cycles, equal ranges merged), bit for bit:
    short series, flats and ties (integer values), random walks, the padded thrust histories assess counts."""
    rainflow = pytest.importorskip("rainflow")

    def package(s, m):
        c = rainflow.count_cycles(s)
        return sum(n * r**m for r, n in c), float(sum(n for _, n in c)), max((r for r, _ in c), default=0.0)

    cases = [np.array([]), np.array([1.0]), np.array([1.0, 2.0]), np.array([1.0, 1.0]), np.array([2.0, 2.0, 2.0])]
    for n in (3, 4, 7, 40, 300):
        cases += [rng.integers(0, 5, n).astype(float) for _ in range(60)]
        cases += [np.cumsum(rng.normal(size=n)) for _ in range(20)]
    cases.append(np.concatenate(([0.0], 1.6 + np.cumsum(rng.normal(0.0, 0.01, 3000)), [0.0])))
    for s in cases:
        for m in (3.0, 4.1):
            assert kernels.rainflow(s, m) == package(s, m), s


def test_separation_penalty_with_many_movers_equals_every_mover_measured(rng):
    """Twelve other vehicles, some crossing the route at the swarm's time, some far away, some done early and
    hovering: the penalty (its time-window prescreen, compiled and array form) equals the mean shortfall against
    every mover measured directly (np.interp of each tabulated track at every sample's time, no prescreen)."""
    from uavplan.constraints import MOVER_DT_S, MOVER_WINDOW, Separation
    from uavplan.problem import SwarmSamples

    base = _site()
    movers = []
    for k in range(12):
        y0 = rng.uniform(-12.0, 12.0)
        far = 40.0 * (k % 3 == 0)  # every third keeps far from the route
        x0, x1 = rng.uniform(0.0, 30.0, 2)
        knots = np.array([[x0, y0 - 8.0, 2.0 + far, 0.0], [x0, y0 - 6.0, 2.0 + far, 0.0], [15.0, y0, 4.0 + far, 0.0],
                          [x1, y0 + 6.0, 5.0 + far, 0.0], [x1, y0 + 8.0, 5.0 + far, 0.0]])
        t_f = rng.uniform(2.0, 30.0)
        movers.append(MovingObstacle(f"m{k}", Trajectory(SVRPath(3), AdaptiveTimeLaw(0.3, (0.0,) * 8), knots, t_f),
                                     rng.uniform(0.8, 3.0)))
    problem = replace(base, moving_obstacles=tuple(movers))
    ev = make_evaluator(problem, PlannerSettings())
    caught = {}
    real = Separation.penalty

    def spy(self, s, prepared):
        caught["s"] = s
        return real(self, s, prepared)

    lo, hi = ev.space.lower, ev.space.upper
    x = lo + rng.random((48, lo.size)) * (hi - lo)
    try:
        Separation.penalty = spy
        ev.evaluate(x)
    finally:
        Separation.penalty = real
    s: SwarmSamples = caught["s"]
    sep = Separation()
    prepared = sep.prepare(problem, s.clearance_margin_m, s.limit_margin)
    # the window boxes kept with each track (tracks of different lengths) equal those of the padded tracks at once
    _, _, padded, _, boxes = prepared
    n, n_w = padded.shape[1], -(-padded.shape[1] // MOVER_WINDOW)
    ext = np.concatenate([padded, np.repeat(padded[:, -1:], n_w * MOVER_WINDOW + 1 - n, axis=1)], axis=1)
    win, after = ext[:, :-1].reshape(len(movers), n_w, MOVER_WINDOW, 3), ext[:, MOVER_WINDOW::MOVER_WINDOW]
    assert len({mo.trajectory.t_f for mo in movers}) == len(movers)
    np.testing.assert_array_equal(boxes[:, :, 0], np.minimum(win.min(axis=2), after))
    np.testing.assert_array_equal(boxes[:, :, 1], np.maximum(win.max(axis=2), after))
    t = s.t_f[:, None] * s.positions_tau
    pos = np.stack(s.positions, axis=-1)  # (B, M, 3)
    direct = np.zeros(s.t_f.size)
    goal = np.asarray(problem.goal[:3])
    for mo in movers:
        grid, track, suffix = mo.tabulate(goal, MOVER_DT_S)
        q = np.stack([np.interp(t, grid, track[:, k]) for k in range(3)], axis=-1)
        need = mo.separation_m + s.clearance_margin_m + 1e-3
        direct += np.maximum(need - np.linalg.norm(pos - q, axis=-1), 0.0).mean(axis=1) / mo.separation_m
        after = suffix[np.clip(np.ceil(s.t_f / MOVER_DT_S).astype(np.intp), 0, grid.size - 1)]
        direct += np.maximum(need - after, 0.0) / mo.separation_m
    assert (direct > 0).sum() > 5 and (direct == 0).sum() > 0  # both kinds of candidates are there
    for compiled in (True, False):
        got = sep.penalty(replace(s, compiled=compiled), prepared)[:, 0]
        np.testing.assert_allclose(got, direct, rtol=1e-12, atol=1e-15)
    # a fast mover near the candidates for a moment only: the mover along x at up to 6 m/s through the centre at
    # t = 8 s, the candidates' samples crossing its line there along y at 1 m/s
    centre = np.array([15.0, 0.0, 4.0])
    line = centre + np.linspace(-1.0, 1.0, 5)[:, None] * np.array([30.0, 0.0, 0.0])
    fast = MovingObstacle("fast", Trajectory(SVRPath(3), AdaptiveTimeLaw(0.3, (0.0,) * 8),
                                             np.column_stack([line, np.zeros(5)]), 16.0), 2.0)
    head_on = (np.full_like(t, centre[0]), centre[1] + 1.0 * (t - 8.0), np.full_like(t, centre[2]))
    held = replace(s, positions=head_on,
                   problem=replace(problem, moving_obstacles=(fast,)))
    grid, track, suffix = fast.tabulate(goal, MOVER_DT_S)
    q = np.stack([np.interp(t, grid, track[:, k]) for k in range(3)], axis=-1)
    need = 2.0 + s.clearance_margin_m + 1e-3
    direct = np.maximum(need - np.linalg.norm(np.stack(head_on, axis=-1) - q, axis=-1), 0.0).mean(axis=1)
    assert (direct > 0).all()  # every candidate meets it
    after = suffix[np.clip(np.ceil(s.t_f / MOVER_DT_S).astype(np.intp), 0, grid.size - 1)]
    direct = (direct + np.maximum(need - after, 0.0)) / 2.0
    prepared = sep.prepare(held.problem, s.clearance_margin_m, s.limit_margin)
    for compiled in (True, False):
        got = sep.penalty(replace(held, compiled=compiled), prepared)[:, 0]
        np.testing.assert_allclose(got, direct, rtol=1e-12, atol=1e-15)


def test_thin_arc_equals_the_reference(rng):
    """The certificate's thinning of its samples (every kept sample at most a step along the polyline after the
    previous one, gaps wider than the step kept): the compiled scan equals the search-sorted reference on random
    polylines, with repeated points and wide gaps."""
    from uavplan.resolution import thin_arc

    for trial in range(200):
        n = int(rng.integers(3, 400))
        d = rng.exponential(0.02, n - 1) * (rng.random(n - 1) < 0.9)
        if trial % 7 == 0:
            d[rng.integers(0, n - 1, 3)] = 0.5
        arc = np.concatenate([[0.0], np.cumsum(d)])
        step = float(rng.choice([0.01, 0.05, 0.1]))
        np.testing.assert_array_equal(kernels.thin_arc(arc, step), thin_arc(arc, step))
