"""Fleet deconfliction: separation is enforced, certified, and independent of the worker count."""

from __future__ import annotations

import numpy as np
import pytest

from uavplan import DecompositionPSO, MissionProblem, PlannerSettings, World, minimize
from uavplan.fleet.deconflict import plan_fleet
from uavplan.fleet.separation import separation
from uavplan.fleet.site import FLEET_RESOLUTION, build_site
from uavplan.fleet.task import VehicleTask

ALGO = DecompositionPSO(n_particles=32, n_subproblems=4)


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("UAVPLAN_CACHE", str(tmp_path / "cache"))


def _head_on():
    world = World.of([], (-10.0, -6.0, 0.5), (10.0, 6.0, 8.0))
    a = MissionProblem(start=(-7.0, 0.0, 3.0), goal=(7.0, 0.0, 3.0), world=world, name="a")
    b = MissionProblem(start=(7.0, 0.0, 3.0), goal=(-7.0, 0.0, 3.0), world=world, name="b")
    settings = PlannerSettings(resolution=FLEET_RESOLUTION)
    specs = [VehicleTask("a", 0, 1, a, settings, ALGO, 40, 3), VehicleTask("b", 1, 0, b, settings, ALGO, 40, 3)]
    return world, specs


def test_head_on_course_is_deconflicted():
    world, specs = _head_on()
    # planned independently, the two swap ends along the same line and meet
    ta = minimize(specs[0].problem, ALGO, seed=1, planner=specs[0].planner).selected.trajectory
    tb = minimize(specs[1].problem, ALGO, seed=1, planner=specs[1].planner).selected.trajectory
    t = np.linspace(0.0, max(ta.t_f, tb.t_f), 4000)
    gap = np.linalg.norm(ta.positions(t) - tb.positions(t), axis=-1)
    required = 0.3 + 0.3 + 0.5
    assert gap.min() < required
    res = plan_fleet(build_site(world), specs, separation_margin_m=0.5, max_rounds=3)
    assert res.success and all(p.certified for p in res.plans.values())
    assert res.conflicts_resolved >= 1 and res.min_separation_m >= 0.0
    # checked again here, on a grid of our own: centre distance >= r_a + r_b + margin at every instant
    pa, pb = res.plans["a"].trajectory, res.plans["b"].trajectory
    t = np.linspace(0.0, max(pa.t_f, pb.t_f), 20000)
    gap = np.linalg.norm(pa.positions(t) - pb.positions(t), axis=-1)
    assert gap.min() >= required - 1e-9
    # the higher-priority vehicle keeps its first plan; the other one gave way
    assert res.plans["a"].round == 0 and res.plans["b"].round >= 1


def test_separation_reports_the_closest_pair():
    world, specs = _head_on()
    ta = minimize(specs[0].problem, ALGO, seed=1, planner=specs[0].planner).selected.trajectory
    tb = minimize(specs[1].problem, ALGO, seed=1, planner=specs[1].planner).selected.trajectory
    rep = separation([("a", ta, 0.3), ("b", tb, 0.3)], 0.5, FLEET_RESOLUTION)
    t = np.linspace(0.0, max(ta.t_f, tb.t_f), 20000)
    exact = np.min(np.linalg.norm(ta.positions(t) - tb.positions(t), axis=-1)) - 1.1
    assert rep.closest == ("a", "b") and rep.conflicts and (rep.conflicts[0].i, rep.conflicts[0].j) == (0, 1)
    # both sample the same smooth gap; 2 cm covers the grids' offset
    assert rep.min_margin_m == pytest.approx(exact, abs=0.02)


def test_results_do_not_depend_on_worker_count():
    world, specs = _head_on()
    site = build_site(world)
    one = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, workers=1)
    two = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, workers=2)
    for vid in ("a", "b"):
        np.testing.assert_array_equal(one.plans[vid].trajectory.values, two.plans[vid].trajectory.values)
        assert one.plans[vid].trajectory.t_f == two.plans[vid].trajectory.t_f


def test_time_favouring_plans_are_retimed_and_deconflicted_as_retimed():
    """With a time preference each vehicle's minimize returns its retimed plan, and deconfliction works on those:
    every plan in the fleet result flies the retimed law (a tabulated spline), is certified, and the pair keeps
    its separation on a grid of our own."""
    from dataclasses import replace

    from uavplan import Weighting

    world, specs = _head_on()
    fast = Weighting.favouring("time")
    specs = [replace(s, problem=replace(s.problem, weighting=fast)) for s in specs]
    res = plan_fleet(build_site(world), specs, separation_margin_m=0.5, max_rounds=3)
    assert res.success and all(p.certified for p in res.plans.values())
    assert {p.trajectory.time_law.name for p in res.plans.values()} == {"retimed"}
    pa, pb = res.plans["a"].trajectory, res.plans["b"].trajectory
    t = np.linspace(0.0, max(pa.t_f, pb.t_f), 20000)
    assert np.linalg.norm(pa.positions(t) - pb.positions(t), axis=-1).min() >= 0.3 + 0.3 + 0.5 - 1e-9
