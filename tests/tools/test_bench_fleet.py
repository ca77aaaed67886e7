"""The fleet benchmark's generator: fleets of any size on the 20-mesh site, and a clear error past its capacity."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from tools.bench.fleet import HALF, FleetTooLarge, edge_slots, generate_site, generate_vehicles  # noqa: E402
from uavplan.fleet.site import build_site  # noqa: E402


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    import os

    os.environ["UAVPLAN_CACHE"] = str(tmp_path_factory.mktemp("cache"))
    return build_site(generate_site(0, 20, 50, 0.5))  # the 20 meshes, coarse: the generator only needs endpoints


def test_a_thousand_vehicles_on_crossing_routes(site):
    t0 = time.perf_counter()
    tasks = generate_vehicles(0, 1000, site)
    assert time.perf_counter() - t0 < 120
    assert len(tasks) == 1000 and len({t.id for t in tasks}) == 1000
    s = np.array([t.problem.start[:3] for t in tasks])
    g = np.array([t.problem.goal[:3] for t in tasks])
    for a, b in ((s, s), (g, g)):  # no two starts (and no two goals) closer than 2 m
        d = np.linalg.norm(a[:, None] - b[None], axis=-1) + np.eye(len(a)) * 1e9
        assert d.min() >= 2.0 - 1e-9
    # on the edges, to the opposite edge: |x| or |y| is HALF at both ends, on the same axis, opposite signs
    on_x = np.isclose(np.abs(s[:, 0]), HALF)
    assert np.all(on_x | np.isclose(np.abs(s[:, 1]), HALF))
    axis = np.where(on_x, 0, 1)
    rows = np.arange(len(s))
    assert np.allclose(g[rows, axis], -s[rows, axis])
    assert np.bincount(axis).min() >= 499  # both crossing directions, a quarter from each edge
    # every endpoint outside the meshes, within 3-30 m
    assert s[:, 2].min() >= 3.0 and max(s[:, 2].max(), g[:, 2].max()) <= 30.0


def test_same_seed_same_fleet(site):
    a, b = generate_vehicles(3, 50, site), generate_vehicles(3, 50, site)
    assert [t.problem.start for t in a] == [t.problem.start for t in b]


def test_a_fleet_past_the_capacity_is_a_clear_error_not_a_hang(site):
    capacity = 4 * len(edge_slots())
    t0 = time.perf_counter()
    with pytest.raises(FleetTooLarge, match=rf"{capacity + 1} vehicles do not fit: the four edges hold {capacity}"):
        generate_vehicles(0, capacity + 1, site)
    coarse = 4 * len(edge_slots(10.0))  # 12 x 3 slots per edge: the generator fills every one, then stops
    assert len(generate_vehicles(0, coarse, site, spacing_m=10.0)) == coarse == 144
    with pytest.raises(FleetTooLarge, match=r"145 vehicles do not fit"):
        generate_vehicles(0, coarse + 1, site, spacing_m=10.0)
    assert time.perf_counter() - t0 < 30
