"""The departure-delay prototype of ``python -m tools.bench delays`` against known optima."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.fleet.test_separation import Line
from tools.bench.delays import Delayed, find_delays
from uavplan.fleet.separation import separation
from uavplan.fleet.site import FLEET_RESOLUTION

R, MARGIN = 0.3, 0.5  # radii and margin: centres 1.1 m apart


@pytest.mark.parametrize(("step", "expected"), [(1.0, 2.0), (0.1, 1.6)])
def test_two_crossing_vehicles_get_the_shortest_delay_that_parts_them(step, expected):
    """A and B both pass the origin at t = 10 s at 1 m/s at right angles. Delayed by d, B is at its closest
    d / sqrt(2) from A, so it needs d >= 1.1 sqrt(2) = 1.556 s: the grid's next delay."""
    a = Line([-10, 0, 5], [10, 0, 5], 20.0)
    b = Line([0, -10, 5], [0, 10, 5], 20.0)
    fleet = [("a", a, R), ("b", b, R)]
    got = find_delays(fleet, {"a": 0, "b": 1}, MARGIN, 30.0, step)  # type: ignore[arg-type]
    assert got.unresolved == []
    assert got.delays_s[0] == 0.0 and got.delays_s[1] == pytest.approx(expected)
    assert expected >= 2 * R + MARGIN and (expected - step) / math.sqrt(2) < 2 * R + MARGIN
    rep = separation([(vid, Delayed(t, float(d)), r) for (vid, t, r), d in zip(fleet, got.delays_s, strict=True)],
                     MARGIN, FLEET_RESOLUTION, with_fcl=False)  # type: ignore[misc]
    assert rep.conflicts == () and rep.min_margin_m == pytest.approx(expected / math.sqrt(2) - 1.1, abs=0.02)


def test_a_vehicle_starting_where_another_ends_is_not_separable_by_a_delay():
    """B starts on A's goal and flies A's route back: A arrives there at t = 20 s and hovers, so B meets A
    head-on if it leaves before and waits beside it if it leaves later. The lower-ranked one is named."""
    a = Line([-10, 0, 5], [10, 0, 5], 20.0)
    b = Line([10, 0, 5], [-10, 0, 5], 20.0)
    got = find_delays([("a", a, R), ("b", b, R)], {"a": 0, "b": 1}, MARGIN, 30.0, 1.0)  # type: ignore[arg-type]
    assert got.unresolved == ["b"]


def test_each_vehicle_is_delayed_against_the_higher_ranked_ones_as_delayed():
    """Three vehicles through the origin at t = 10 s: the second waits for the first, the third for both, and
    the delayed fleet passes the separation certificate."""
    lines = [Line([-10, 0, 5], [10, 0, 5], 20.0), Line([0, -10, 5], [0, 10, 5], 20.0),
             Line([-7.07, -7.07, 5], [7.07, 7.07, 5], 20.0)]
    fleet = [(f"v{k}", t, R) for k, t in enumerate(lines)]
    got = find_delays(fleet, {"v0": 0, "v1": 1, "v2": 2}, MARGIN, 30.0, 0.5)  # type: ignore[arg-type]
    assert got.unresolved == [] and got.delays_s[0] == 0.0 and got.delays_s[1] > 0
    assert got.delays_s[2] > 0 and not np.isclose(got.delays_s[2], got.delays_s[1])
    rep = separation([(vid, Delayed(t, float(d)), r) for (vid, t, r), d in zip(fleet, got.delays_s, strict=True)],
                     MARGIN, FLEET_RESOLUTION, with_fcl=False)  # type: ignore[misc]
    assert rep.conflicts == ()
