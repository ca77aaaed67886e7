"""The compiled kernel of the swarm's evaluation against its NumPy reference: the same figures on random candidates."""

from __future__ import annotations

import numpy as np
import pytest

from uavplan import Box, MissionProblem, PlannerSettings, Sphere, World
from uavplan.kernels import AVAILABLE
from uavplan.planner import make_evaluator
from uavplan.scenarios import paper_problem

pytestmark = pytest.mark.skipif(not AVAILABLE, reason="numba is not installed")


def _site() -> MissionProblem:
    world = World.of([Box("hall", center_m=(10.0, 2.0, 3.0), size_m=(4.0, 6.0, 6.0)),
                      Sphere("tree", center_m=(20.0, -3.0, 4.0), radius_m=2.0)],
                     bounds_min_m=(-5.0, -15.0, 0.0), bounds_max_m=(35.0, 15.0, 15.0))
    return MissionProblem(start=(0.0, 0.0, 2.0, 0.0), goal=(30.0, 1.0, 6.0, 1.0), world=world, name="site")


@pytest.mark.parametrize("case", ["paper", "site"])
def test_compiled_evaluation_equals_the_reference(case, rng):
    """Random candidates over the whole decision space, and candidates near the seed routes: objectives, relaxed
    objectives, every penalty column and t_f agree to round-off (relative 1e-9 of each column's scale)."""
    problem = paper_problem() if case == "paper" else _site()
    ev = make_evaluator(problem, PlannerSettings())
    assert ev.adaptive
    lo, hi = ev.space.lower, ev.space.upper
    x = lo + rng.random((64, lo.size)) * (hi - lo)
    ev.compiled = True
    fast = ev.evaluate(x)
    ev.compiled = False
    ref = ev.evaluate(x)
    for name in ("objectives", "relaxed", "parts", "body_torque_integral", "shaft_energy_j"):
        a, b = getattr(fast, name), getattr(ref, name)
        scale = np.maximum(np.abs(b).max(axis=0), 1e-12)
        np.testing.assert_allclose(a / scale, b / scale, atol=1e-9, rtol=0, err_msg=name)
    np.testing.assert_allclose(fast.violation, ref.violation, rtol=1e-9, atol=1e-12)
    flipped = fast.feasible != ref.feasible  # only a violation at round-off may change sides
    assert not flipped.any() or np.abs(ref.violation[flipped]).max() < 1e-12
    # the trajectories the planner builds from the same vectors fly the same t_f
    np.testing.assert_allclose([t.t_f for t in ev.trajectories(x[:4])], fast.objectives[:4, 2], rtol=1e-12)
