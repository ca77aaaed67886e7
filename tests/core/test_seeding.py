"""Visibility-graph shortest paths (used for the swarm's initial guesses and the planner's lower bound) against
closed-form shortest paths around a square and a disk."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from uavplan import Sphere, VerticalCylinder, World
from uavplan.seeding import inflated_sections, resample_polyline, visibility_shortest_path


def test_around_a_square():
    square = shapely.Polygon([(-1, -1), (1, -1), (1, 1), (-1, 1)])
    path, length = visibility_shortest_path([square], (-3.0, 0.0), (3.0, 0.0))
    # over two corners: (-3, 0) -> (-1, +-1) -> (1, +-1) -> (3, 0)
    assert length == pytest.approx(2 * math.sqrt(5) + 2, rel=1e-12)
    np.testing.assert_allclose(path[[0, -1]], [[-3.0, 0.0], [3.0, 0.0]])
    np.testing.assert_allclose(np.abs(path[1:-1]), [[1.0, 1.0], [1.0, 1.0]], atol=1e-12)
    assert np.linalg.norm(np.diff(path, axis=0), axis=1).sum() == pytest.approx(length, rel=1e-12)


def test_free_line_of_sight():
    off = shapely.Polygon([(5, 5), (6, 5), (6, 6)])
    path, length = visibility_shortest_path([off], (0.0, 0.0), (3.0, 4.0))
    assert length == pytest.approx(5.0, rel=1e-15) and path.shape == (2, 2)


def test_unreachable_goal():
    ring = shapely.Point(0, 0).buffer(3.0).difference(shapely.Point(0, 0).buffer(2.0))
    path, length = visibility_shortest_path([ring], (0.0, 0.0), (5.0, 0.0))
    assert math.isinf(length) and path.shape == (0, 2)


@pytest.mark.parametrize("quad_segs", [8, 32])
def test_around_a_disk_inscribed_polygon_is_a_tight_lower_bound(quad_segs):
    """Tangent - arc - tangent around a disk of radius r from two points at distance d on opposite sides:
    L = 2 sqrt(d^2 - r^2) + r (pi - 2 acos(r / d)). The inscribed polygon gives at most L, and at least the
    same path around the polygon's inscribed circle of radius r cos(pi / (4 quad_segs))."""
    r, d, safety = 1.0, 3.0, 0.25
    world = World.of([VerticalCylinder("c", (0.0, 0.0), r - safety)])
    polys = inflated_sections(world, 0.0, safety, quad_segs=quad_segs, circumscribe=False)
    _, length = visibility_shortest_path(polys, (-d, 0.0), (d, 0.0))

    def exact(rad):
        return 2 * math.sqrt(d * d - rad * rad) + rad * (math.pi - 2 * math.acos(rad / d))

    assert length <= exact(r) + 1e-12
    # the buffer of a 64-gon by `safety` is inscribed in the true disk; its own inscribed circle is at least
    # (r - safety) cos(pi / 256) + safety cos(pi / (4 quad_segs)) from the centre
    r_in = (r - safety) * math.cos(math.pi / 256) + safety * math.cos(math.pi / (4 * quad_segs))
    assert length >= exact(r_in) - 1e-12


def test_circumscribed_sections_contain_the_inflated_obstacle():
    """With circumscribe=True the seeding keeps its guesses outside the true inflated boundary."""
    world = World.of([Sphere("s", (1.0, 2.0, 2.0), 0.8), VerticalCylinder("c", (4.0, 0.0), 0.6)])
    for poly, obs in zip(inflated_sections(world, 2.3, 0.3), world.obstacles, strict=True):
        xy = np.asarray(poly.exterior.coords)
        d = obs.signed_distance(np.column_stack([xy, np.full(len(xy), 2.3)]))
        # every edge lies outside the inflated disk: vertices are, and so are edge midpoints
        mid = 0.5 * (xy[1:] + xy[:-1])
        dm = obs.signed_distance(np.column_stack([mid, np.full(len(mid), 2.3)]))
        assert d.min() >= 0.3 - 1e-9 and dm.min() >= 0.3 - 1e-9


def test_resample_polyline_by_arc_length():
    poly = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]])  # 3 m then 4 m
    pts = resample_polyline(poly, np.array([0.0, 3 / 7, 0.5, 1.0]))
    np.testing.assert_allclose(pts, [[0.0, 0.0], [3.0, 0.0], [3.0, 0.5], [3.0, 4.0]], atol=1e-12)


def test_small_obstacle_off_centre_is_not_missed():
    """A small square near the goal: the straight segment crosses it away from its midpoint and quarter points."""
    sq = shapely.Polygon([(1.9, -0.1), (2.1, -0.1), (2.1, 0.1), (1.9, 0.1)])
    _, length = visibility_shortest_path([sq], (-3.0, 0.0), (3.0, 0.0))
    expected = math.hypot(4.9, 0.1) + 0.2 + math.hypot(0.9, 0.1)  # over the two near corners
    assert length == pytest.approx(expected, rel=1e-12)
