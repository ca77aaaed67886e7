"""The swarm's sample count and clearance margin chosen from the route (PlannerSettings n_samples=None)."""

from __future__ import annotations

import numpy as np
import pytest

from uavplan import MissionProblem, PlannerSettings
from uavplan.errors import ParameterError
from uavplan.obstacles import Box, World
from uavplan.planner import AUTO_SAMPLES, initial_guesses, make_evaluator, seed_legs, swarm_sampling
from uavplan.scenarios import paper_problem


def chord_spacing_bound(r: float, m: float) -> float:
    return 2.0 * np.sqrt(2.0 * r * m + m * m)


def test_chord_rule_holds_for_point_obstacles(rng):
    """Two ends >= D from a point keep the whole chord >= sqrt(D^2 - ds^2 / 4) from it (the rule's premise)."""
    for _ in range(200):
        p = rng.normal(size=3)
        a, b = rng.normal(size=3), rng.normal(size=3)
        d_ends = min(np.linalg.norm(a - p), np.linalg.norm(b - p))
        ds = np.linalg.norm(b - a)
        s = np.linspace(0.0, 1.0, 2001)[:, None]
        d_chord = np.min(np.linalg.norm(a + s * (b - a) - p, axis=1))
        assert d_chord >= np.sqrt(max(d_ends**2 - ds**2 / 4, 0.0)) - 1e-6


def test_paper_scenario_keeps_96_samples_and_the_2_cm_margin():
    prob = paper_problem()
    legs = seed_legs(prob, prob.safety_radius_m + 0.02)
    assert swarm_sampling(prob, PlannerSettings(), legs[2]) == (96, 0.02)
    assert make_evaluator(prob, PlannerSettings()).n_samples == 96


def corridor(length_m: float) -> MissionProblem:
    """A straight route past a row of boxes (fixed altitude), so the route bound is the straight line."""
    xs = np.arange(2.0, length_m - 1.0, 3.0)
    boxes = [Box(name=f"b{i}", center_m=(x, 1.0, 1.5), size_m=(0.5, 0.5, 3.0)) for i, x in enumerate(xs)]
    world = World.of(boxes, (-1.0, -3.0, 0.0), (length_m + 1.0, 3.0, 4.0))
    return MissionProblem(start=(0.0, 0.0, 1.5, 0.0), goal=(length_m, 0.0, 1.5, 0.0), world=world,
                          safety_radius_m=0.3, t_max_s=10 * length_m, fixed_altitude=True, name="corridor")


@pytest.mark.parametrize("length_m", [23.0, 40.0])
def test_long_route_samples_meet_the_spacing_bound(length_m):
    prob = corridor(length_m)
    planner = PlannerSettings()
    ev = make_evaluator(prob, planner)
    assert AUTO_SAMPLES[0] < ev.n_samples <= AUTO_SAMPLES[1] and ev.clearance_margin_m == 0.02
    # the straight guess flown at its cruise law: the largest gap between consecutive samples
    x = initial_guesses(prob, ev)
    d, _ = ev.derivatives(x)
    gaps = np.linalg.norm(np.diff(d[0, :3], axis=-1), axis=0)  # (B, M - 1)
    assert gaps.max() <= chord_spacing_bound(prob.safety_radius_m, 0.02)


def test_beyond_the_sample_cap_the_margin_grows_by_the_chord_rule():
    prob = corridor(120.0)
    n, m = swarm_sampling(prob, PlannerSettings())
    assert n == AUTO_SAMPLES[1] and m > 0.02
    ds = 1.2 * 120.0 * PlannerSettings().law().peak_rate / (n - 1)
    np.testing.assert_allclose(m, np.sqrt(0.3**2 + ds**2 / 4) - 0.3, rtol=1e-12)
    assert np.sqrt((0.3 + m) ** 2 - ds**2 / 4) == pytest.approx(0.3)  # the chord keeps exactly the safety radius


def test_explicit_sample_count_is_kept_and_checked():
    prob = corridor(40.0)
    assert swarm_sampling(prob, PlannerSettings(n_samples=96, clearance_margin_m=0.06)) == (96, 0.06)
    with pytest.raises(ParameterError, match="'n_samples' parameter of PlannerSettings must be an int in the range"):
        PlannerSettings(n_samples=4)
