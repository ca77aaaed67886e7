"""Exact clearance by FCL, asked only where it can matter: the same figure as FCL on every point."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uavplan.fleet.mission import load_mission
from uavplan.fleet.site import site_of

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def site():
    return site_of(load_mission(ROOT / "missions" / "site.yaml"))


@pytest.mark.parametrize("seed", range(3))
def test_nearest_equals_fcl_on_every_point(site, seed):
    """Random points across the bundled site (meshes and primitives, inside and outside them) and a random walk
    that grazes them: the nearest point and its distance equal the minimum of FCL's distance at every point."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(site.world.bounds_min_m), np.asarray(site.world.bounds_max_m)
    scattered = rng.uniform(lo, hi, (1500, 3))
    walk = rng.uniform(lo, hi, 3) + np.cumsum(rng.normal(0.0, 0.3, (1500, 3)), axis=0)
    for points in (scattered, np.clip(walk, lo, hi)):
        every = site.fcl.distances(points)
        i, d = site.fcl.nearest(points)
        assert d == every.min() and every[i] == d


@pytest.mark.parametrize("seed", range(3))
def test_clearance_names_the_nearest_obstacle_and_what_contains_a_point(site, seed):
    """At the worst sample, the obstacle named is the one FCL puts nearest among all of them (the pruned search
    asks only those whose lower bound can compete); the mesh named as containing a point is the first whose
    surrogate grid says so for some point, as the grid on every point (no box pruning) says."""
    import fcl

    from uavplan.fleet.world import SURROGATE_ERROR_FACTOR

    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(site.world.bounds_min_m), np.asarray(site.world.bounds_max_m)
    for _ in range(12):
        walk = np.clip(rng.uniform(lo, hi, 3) + np.cumsum(rng.normal(0.0, 0.4, (400, 3)), axis=0), lo, hi)
        res = site.fcl.clearance(walk, 0.3)
        i, _ = site.fcl.nearest(walk)
        probe = fcl.CollisionObject(fcl.Sphere(1e-9), fcl.Transform())
        probe.setTranslation(walk[i])
        every = [fcl.distance(probe, o, fcl.DistanceRequest(), fcl.DistanceResult()) for o in site.fcl.objects]
        inside = next((m.name for m in site.fcl.meshes
                       if np.any(m.distance_xyz(*walk.T) < -SURROGATE_ERROR_FACTOR * m.pitch_m)), None)
        if inside is None:
            assert res.binding == site.world.obstacles[int(np.argmin(every))].name
        else:
            assert res.binding == inside and res.margin_m == -np.inf


@pytest.mark.parametrize("seed", range(2))
def test_clearance_with_a_radius_per_point_equals_fcl_on_every_point(site, seed):
    """Samples with their own safety radius (a flight's corners carry their corner cut): the margin is the least
    FCL distance minus that point's radius over all points, and the same as one check per radius."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(site.world.bounds_min_m), np.asarray(site.world.bounds_max_m)
    walk = np.clip(rng.uniform(lo, hi, 3) + np.cumsum(rng.normal(0.0, 0.3, (1200, 3)), axis=0), lo, hi)
    radii = rng.choice([0.3, 0.45, 0.9], walk.shape[0])
    every = site.fcl.distances(walk)
    got = site.fcl.clearance(walk, radii)
    if got.inside is None:
        assert got.margin_m == float((every - radii).min())
        per_radius = min(site.fcl.clearance(walk[radii == r], float(r)).margin_m for r in np.unique(radii))
        assert got.margin_m == per_radius
    i, d = site.fcl.nearest(walk, radii)
    assert d == every[i] and every[i] - radii[i] == float((every - radii).min())


@pytest.mark.parametrize("seed", range(3))
def test_clearance_of_parts_at_once_equals_one_check_per_part(site, seed):
    """A flown mission's segments judged at once (FCLClearance.check_parts, what certify_flown asks): each part
    passes or fails as FCL on its every point says; a failing part's margin and the smallest margin over all
    parts are exact; every other part reports no more than its own exact margin (a lower bound)."""
    from uavplan.fleet.collision import FCLClearance
    from uavplan.resolution import Resolution

    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(site.world.bounds_min_m), np.asarray(site.world.bounds_max_m)
    # a fine random walk (steps below the clearance step) from a point 0.5 - 2 m from an obstacle, cut into parts
    # of random lengths
    probes = rng.uniform(lo, hi, (400, 3))
    d = site.fcl.distances(probes)
    out = ~np.any([m.occupied(probes) for m in site.fcl.meshes], axis=0)
    start = probes[np.flatnonzero((d > 0.5) & (d < 2.0) & out)[0]]
    walk = np.clip(start + np.cumsum(rng.normal(0.0, 0.02, (3000, 3)), axis=0), lo, hi)
    cuts = np.sort(rng.choice(np.arange(1, walk.shape[0]), 11, replace=False))
    parts = np.searchsorted(cuts, np.arange(walk.shape[0]), side="right").astype(np.intp)
    radii = rng.choice([0.3, 1.5, 4.0], 12)[parts] + rng.choice([0.0, 0.05], walk.shape[0])
    res = Resolution()
    got = FCLClearance(site.fcl).check_parts(walk, parts, radii, site.world, res)
    every = site.fcl.distances(walk) - radii  # FCL on every point the check reads (thinned), no pruning
    thinned = [np.flatnonzero(parts == p)[res.thin(walk[parts == p], res.clearance_step_m(
        float(radii[parts == p].min())))] for p in range(12)]
    inside = [any(m.occupied(walk[k]).any() for m in site.fcl.meshes) for k in thinned]
    exact = [float(every[k].min()) for k in thinned]
    assert len(got) == 12
    for p, r in enumerate(got):
        if inside[p]:
            assert not r.ok and r.margin_m == -np.inf
            continue
        assert r.ok == (exact[p] >= 0) and r.margin_m <= exact[p]
        if not r.ok:
            assert r.margin_m == exact[p]
    if not any(inside):
        assert min(r.margin_m for r in got) == min(exact)
