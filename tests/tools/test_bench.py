"""The benchmark's own parts (minimum snap, scoring, hypervolume) against independent results, and a smoke run of
``python -m tools.bench --quick`` that checks physical properties of what it reports."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uavplan import MissionProblem, Resolution, World
from uavplan.certificate import certify

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

pytest.importorskip("ompl")
pytest.importorskip("pymoo")

from tools.bench import minsnap  # noqa: E402
from tools.bench.scoring import TrajectoryScorer, hypervolume  # noqa: E402

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')


def test_one_segment_min_snap_is_the_degree7_smoothstep():
    """Rest to rest with v = a = j = 0 at both ends fixes a degree-7 polynomial: the smoothstep."""
    a, b = np.array([0.0, 1.0, 2.0, 0.0]), np.array([3.0, -1.0, 2.5, 0.4])
    tr = minsnap.fit(np.stack([a, b]), np.array([2.5]))
    t = np.linspace(0.0, 2.5, 41)
    u = t / 2.5
    s = 35 * u**4 - 84 * u**5 + 70 * u**6 - 20 * u**7
    np.testing.assert_allclose(tr.derivatives(t)[0], a + s[:, None] * (b - a), atol=1e-10)


def test_min_snap_optimum_is_c6_and_passes_through_the_waypoints(rng):
    """Imposing continuity up to snap only, the optimum is still C^6 (Euler-Lagrange for the snap integral), so
    it equals the solution that imposes C^6: a wrong KKT solve or cost matrix breaks this."""
    wp = np.column_stack([rng.uniform(-3, 3, (5, 3)), np.zeros(5)])
    T = rng.uniform(0.5, 2.0, 4)
    c4 = minsnap.solve_min_snap(wp, T, continuity=4)
    c6 = minsnap.solve_min_snap(wp, T, continuity=6)
    np.testing.assert_allclose(c4, c6, atol=1e-7 * np.abs(c6).max())
    tr = minsnap.MinSnapTrajectory(c4, T, wp)
    knots = np.concatenate([[0.0], np.cumsum(T)])
    np.testing.assert_allclose(tr.derivatives(knots)[0], wp, atol=1e-9)
    ends = tr.derivatives([0.0, tr.t_f])
    np.testing.assert_allclose(ends[1:4], 0.0, atol=1e-8)  # at rest: v, a, j
    eps = 1e-7
    before, after = tr.derivatives(knots[1:-1] - eps), tr.derivatives(knots[1:-1] + eps)
    np.testing.assert_allclose(before[1:5], after[1:5], atol=1e-4 * np.abs(before[1:5]).max() + 1e-6)


def test_repair_times_a_right_angle_within_the_limits():
    problem = MissionProblem(start=(0.0, 0.0, 2.0), goal=(4.0, 4.0, 2.0),
                             world=World.of([], (-2.0, -2.0, 0.0), (6.0, 6.0, 4.0)), fixed_altitude=True)
    path = np.array([[0.0, 0.0, 2.0], [4.0, 0.0, 2.0], [4.0, 4.0, 2.0]])
    out = minsnap.min_snap_with_repair(path, problem, clearance_m=0.3)
    assert out.within_limits and out.clear
    cert = certify(out.trajectory, problem, resolution=Resolution(dt_s=2e-3))
    assert cert.ok, cert.reasons
    # the bisection stops within 1 % of the limit: 5 % slower than found would not be the smallest factor
    assert not minsnap._limits_ok(out.trajectory.scaled(0.95), problem, 0.01, 0.01)
    assert out.trajectory.t_f >= 8.0 / 2.0  # 8 m of path at no more than 2 m/s per axis


def test_scorer_reproduces_the_planner_objectives():
    """On the planner's own grid the scorer (trajectory derivatives) equals the Evaluator (decision vector)."""
    from uavplan import DecompositionPSO, MaxIterations, PlannerSettings, minimize
    from uavplan.problem import OBJECTIVES
    from uavplan.scenarios import paper_problem

    algo = DecompositionPSO(n_particles=24, n_subproblems=4)
    # the fixed cruise law samples on the same uniform 96-point grid as the scorer: equal to round-off
    res = minimize(paper_problem(), algo, MaxIterations(30), seed=3, planner=PlannerSettings(time_law="cruise"))
    ev = TrajectoryScorer(paper_problem(), n_samples=96).score([res.selected.trajectory])
    np.testing.assert_allclose(ev.objectives[0], [res.selected.objectives[k] for k in OBJECTIVES], rtol=1e-9)
    # the adaptive law samples its own 64-point grid (dense in the ramps): the scorer's 1000 uniform samples agree
    # to the two quadratures' error, and the aging surrogate's cycle count on the samples (0.5 %)
    res = minimize(paper_problem(), algo, MaxIterations(30), seed=3)
    ev = TrajectoryScorer(paper_problem()).score([res.selected.trajectory])
    np.testing.assert_allclose(ev.objectives[0], [res.selected.objectives[k] for k in OBJECTIVES], rtol=5e-3)


@pytest.mark.parametrize("index", [10, 18])  # 2-D meshes; 3-D cylinders, boxes and meshes of finite height
def test_ompl_validity_distance_is_the_world_distance(index, rng, tmp_path, monkeypatch):
    """OMPL's per-state checker (pure Python) sees exactly the distances the swarm sees."""
    from tools.bench import peers, suite

    monkeypatch.setenv("UAVPLAN_CACHE", str(tmp_path))
    prob = suite.generated(index).problem
    lo, hi = prob.waypoint_bounds()
    pts = lo + rng.random((2000, 3)) * (hi - lo)
    funcs = peers._scalar_distance(prob)
    ours = np.array([[f(*p) for f in funcs] for p in pts])
    np.testing.assert_allclose(ours, prob.world.signed_distances(pts), atol=1e-9)


def test_hypervolume_of_known_sets():
    assert hypervolume(np.zeros((1, 5))) == pytest.approx(1.0)  # the ideal point dominates the whole box
    assert hypervolume(np.ones((1, 3))) == pytest.approx(0.1**3 / 1.1**3)
    two = np.array([[0.0, 0.5], [0.5, 0.0]])  # union of two rectangles 1.1 x 0.6 minus their 0.6 x 0.6 overlap
    assert hypervolume(two) == pytest.approx((2 * 1.1 * 0.6 - 0.6 * 0.6) / 1.21)
    assert hypervolume(np.empty((0, 5))) == 0.0


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    env = {**os.environ, "UAVPLAN_CACHE": str(out / "cache"), "MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-m", "tools.bench", "--quick", "--out", str(out)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return out, json.loads((out / "results.json").read_text()), (out / "results.md").read_text()


def test_quick_benchmark_reports_every_method_on_every_problem(quick_run):
    out, data, md = quick_run
    problems = data["problems"]
    assert [p["name"] for p in problems] == ["paper", "site10"]
    for p in problems:
        assert set(p["runs"]) == {"svr", "bspline", "rrtstar_med", "bitstar_med", "nsga2", "nsga3", "agemoea2",
                                  "smsemoa"}
        assert p["limit"]["ran"] is False  # the OCP never runs in --quick
        assert [r["seed"] for r in p["time_weighted"]] == [0] and p["time_weighted"][0]["certified"]
        for m, recs in p["runs"].items():
            assert len(recs) == 1 and recs[0]["wall_s"] > 0
            assert f"| {p['name']} |" in md and any(line.startswith(f"| {p['name']} |") and m in _label(line)
                                                     for line in md.splitlines())
    for png in ("paths.png", "convergence.png", "pareto.png"):
        assert (out / png).stat().st_size > 1000


def _label(line: str) -> str:
    from tools.bench.run import LABELS

    cell = line.split("|")[4].strip()
    return next(k for k, v in LABELS.items() if v == cell)


def test_quick_benchmark_respects_the_physical_limits(quick_run):
    _, data, _ = quick_run
    for p in data["problems"]:
        assert all(r["certified"] for r in p["runs"]["svr"]), p["runs"]["svr"][0]["reasons"]
        lb = p["lower_bound_m"]
        assert lb is not None and lb >= p["straight_m"] - 1e-9
        for m, recs in p["runs"].items():
            for r in recs:
                if not r.get("certified"):
                    continue
                c = r["certificate"]
                assert c["min_clearance_m"] >= 0 and max(c["max_speed_mps"]) <= 2.0
                assert c["rotor_torque_nm"][0] >= 0.0 and c["rotor_torque_nm"][1] <= 0.05
                # no flyable path is shorter than the shortest path around the inflated obstacles; 1e-4 covers
                # the 1000-sample quadrature of the length
                assert r["objectives"]["length"] >= lb * (1 - 1e-4), (m, r["objectives"]["length"], lb)
                assert r["objectives"]["time"] >= r["objectives"]["length"] / (2.0 * np.sqrt(2.0))
                if m in ("svr", "bspline", "nsga2", "nsga3", "agemoea2", "smsemoa"):
                    assert 0.0 <= r["hypervolume"] <= 1.0
    b4 = data["summary"]["hypervolume"]["best_of_pymoo"]
    assert b4["peers"] == ["nsga2", "nsga3", "agemoea2", "smsemoa"] and b4["problems"] == 2
    for row in b4["per_problem"]:  # the best of the four is at least each of them
        assert row["best_peer_hv"] >= max(p["runs"][k][0]["hypervolume"] for p in data["problems"]
                                          if p["name"] == row["problem"] for k in b4["peers"]) - 1e-12


def test_ocp_on_an_open_route_respects_the_rest_to_rest_bound_and_is_certified():
    """A tiny minimum-time OCP (20 intervals, a few seconds): 6 m along x with nothing in the way. No
    trajectory can beat L / v + v / a (a: the thrust-limited acceleration g sqrt(TW^2 - 1)) with per-axis speed
    2 m/s; the OCP's certified t_f must respect that bound and beat the (feasible) plan it started from."""
    pytest.importorskip("casadi")
    import math

    from tools.bench import ocp
    from uavplan import DecompositionPSO, MaxIterations, Weighting, minimize

    prob = MissionProblem(start=(0.0, 0.0, 2.0), goal=(6.0, 0.0, 2.0), world=World.of([], (-1.0, -2.0, 0.0),
                                                                                        (7.0, 2.0, 4.0)),
                          fixed_altitude=True, weighting=Weighting.favouring("time"))
    warm = minimize(prob, DecompositionPSO(n_particles=24, n_subproblems=4), MaxIterations(20), seed=0)
    res = ocp.solve(prob, warm.selected.trajectory, n_intervals=20)
    af = prob.airframe
    bound = 6.0 / 2.0 + 2.0 / (af.gravity_mps2 * math.sqrt(af.thrust_to_weight**2 - 1.0))
    assert res.converged and res.certified, (res.status, res.reasons)
    assert bound <= res.t_f_s < warm.selected.trajectory.t_f
    assert res.t_f_s == pytest.approx(res.t_f_optimum_s * res.stretch, rel=1e-12)
    cert = certify(res.trajectory, prob)  # the stretched trajectory is the one reported (1 ms by default)
    assert cert.ok and cert.boundary_velocity_error_mps < 1e-6
