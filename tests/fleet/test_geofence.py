"""The geofence as a planner constraint: polygon, floor, ceiling and exclusion zones keep the safety sphere in,
checked against shapely's distances and on the plans themselves."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import shapely

from uavplan.errors import MissionError

L_FENCE = """\
version: 1
site:
  name: lfence
  origin: {latitude_deg: 46.6, longitude_deg: 14.2, altitude_amsl_m: 446.0}
  bounds: {min_enu_m: [-30, -30, 0], max_enu_m: [30, 30, 15]}
  geofence:
    polygon_enu_m: [[-30, -30], [30, -30], [30, 0], [0, 0], [0, 30], [-30, 30]]
    floor_m: 1.0
vehicles:
  - id: a
    start: {position_m: [20, -20, 1.8]}
    goal: {position_m: [-20, 25, 1.8]}
planner: {particles: 24, iterations: 30, subproblems: 4, seed: 0}
"""
L_POLYGON = shapely.Polygon([(-30, -30), (30, -30), (30, 0), (0, 0), (0, 30), (-30, 30)])


def _dense(traj, n: int = 20001) -> np.ndarray:
    return traj.positions(np.linspace(0.0, traj.t_f, n))


def test_signed_distance_matches_shapely(rng):
    from uavplan.geofence import ExclusionZone, Geofence

    zone = ExclusionZone("depot", ((-5, -5), (5, -5), (5, 5), (-5, 5)), 0.0, 8.0)
    fence = Geofence(tuple(L_POLYGON.exterior.coords), floor_m=1.0, ceiling_m=20.0, exclusions=(zone,))
    p = np.column_stack([rng.uniform(-35, 35, 4000), rng.uniform(-35, 35, 4000), rng.uniform(-2, 23, 4000)])
    parts = fence.parts(p)
    ring = L_POLYGON.exterior
    ref_poly = np.array([ring.distance(shapely.Point(x, y)) * (1 if L_POLYGON.contains(shapely.Point(x, y)) else -1)
                         for x, y in p[:, :2]])
    np.testing.assert_allclose(parts["polygon"], ref_poly, atol=1e-9)
    np.testing.assert_allclose(parts["floor"], p[:, 2] - 1.0)
    np.testing.assert_allclose(parts["ceiling"], 20.0 - p[:, 2])
    square = shapely.box(-5, -5, 5, 5)
    inside_xy = np.array([square.contains(shapely.Point(x, y)) for x, y in p[:, :2]])
    dxy = np.array([square.exterior.distance(shapely.Point(x, y)) for x, y in p[:, :2]])
    dz = np.maximum(p[:, 2] - 8.0, -p[:, 2])
    # outside a prism: the Euclidean distance to it; inside: minus the distance to its nearest face
    ref_zone = np.where(inside_xy & (dz <= 0), np.maximum(-dxy, dz),
                        np.hypot(np.where(inside_xy, 0.0, dxy), np.maximum(dz, 0.0)))
    np.testing.assert_allclose(parts["depot"], ref_zone, atol=1e-9)
    np.testing.assert_allclose(fence.signed_distance(p), np.min(np.stack(list(parts.values())), axis=0))


def test_a_concave_fence_is_planned_round_not_rejected_after_planning(tmp_path):
    """Regression: the fence was only checked after planning, with no replan: the straight route across the
    L-shaped fence's missing quadrant was reported "leaves the geofence". Now the swarm keeps the safety sphere
    inside the polygon and above the floor (checked here with shapely on the dense trajectory)."""
    from uavplan.fleet.mission import load_mission
    from uavplan.fleet.pipeline import run_mission

    (tmp_path / "l.yaml").write_text(L_FENCE)
    run = run_mission(load_mission(tmp_path / "l.yaml"))
    plan = run.result.plans["a"]
    assert plan.certified, plan.message
    p = _dense(plan.trajectory)
    r = run.tasks[0].problem.safety_radius_m
    assert shapely.contains_xy(L_POLYGON.buffer(-r + 1e-6), p[:, 0], p[:, 1]).all()
    assert p[:, 2].min() >= 1.0 + r - 1e-6


def test_exclusion_zone_and_floor_bind_the_swarm_and_the_certificate():
    """A route across a no-fly block goes round it (exact clearance from shapely >= the safety radius), and a
    plan that cuts through the block is refused by the certificate, naming the zone."""
    import dataclasses

    from uavplan import DecompositionPSO, MaxIterations, MissionProblem, World, certify, minimize
    from uavplan.geofence import ExclusionZone, Geofence

    zone = ExclusionZone("depot", ((-3, -10), (3, -10), (3, 2), (-3, 2)))
    world = World.of([], (-15, -12, 0), (15, 12, 10), Geofence(floor_m=1.0, exclusions=(zone,)))
    prob = MissionProblem(start=(-10, -4, 2), goal=(10, -4, 2), world=world)
    res = minimize(prob, DecompositionPSO(n_particles=24, n_subproblems=4), MaxIterations(40), seed=0)
    assert res.success, res.message
    p = _dense(res.selected.trajectory)
    block = shapely.Polygon(zone.polygon_xy_m)
    assert min(block.distance(shapely.Point(x, y)) for x, y in p[::20, :2]) >= prob.safety_radius_m - 1e-6
    assert p[:, 2].min() >= 1.0 + prob.safety_radius_m - 1e-6
    assert res.selected.certificate.check("geofence").margin_m >= 0.0
    free = dataclasses.replace(prob, world=World.of([], (-15, -12, 0), (15, 12, 10)))
    straight = minimize(free, DecompositionPSO(n_particles=24, n_subproblems=4), MaxIterations(10), seed=0)
    cert = certify(straight.selected.trajectory, prob)
    assert not cert.ok and any("exclusion zone 'depot'" in why for why in cert.reasons)


def test_an_endpoint_within_the_safety_radius_of_the_fence_is_an_input_error():
    from uavplan import MissionProblem, World
    from uavplan.geofence import Geofence

    world = World.of([], (-15, -12, 0), (15, 12, 10), Geofence(floor_m=1.0))
    with pytest.raises(MissionError, match=r"start \(0.0, 0.0, 1.2\) lies within the safety radius 0.3 m of the "
                                           r"geofence's floor_m 1 m \(clearance -0.10 m\)"):
        MissionProblem(start=(0, 0, 1.2), goal=(5, 0, 2), world=world)


@pytest.mark.parametrize(("edit", "text"), [
    ("      - {name: depot, polygon_enu_m: [[0, 0], [1, 0], [1, 1]]}\n"
     "      - {name: depot, polygon_enu_m: [[5, 5], [6, 5], [6, 6]]}\n",
     "site.geofence.exclusions[1].name: duplicate exclusion zone name 'depot' (first used by exclusions[0])"),
    ("      - {name: yard, polygon_enu_m: [[-25, -25], [25, -25], [25, -15], [-25, -15]]}\n",
     "vehicles[0].start.position_m: start (20, -20, 1.8) m lies inside site.geofence.exclusions[0] 'yard'"),
    ("      - {name: yard, polygon_enu_m: [[0, 0], [1, 0], [1, 1]], z_min_m: 5, z_max_m: 2}\n",
     "site.geofence.exclusions[0].z_max_m: must be > z_min_m (5 m), got 2"),
])
def test_exclusion_zone_errors_name_file_line_and_field(tmp_path: Path, edit: str, text: str):
    from uavplan.fleet.mission import MissionFileError, load_mission

    doc = L_FENCE.replace("    floor_m: 1.0\n", "    floor_m: 1.0\n    exclusions:\n" + edit)
    (tmp_path / "z.yaml").write_text(doc)
    with pytest.raises(MissionFileError) as info:
        load_mission(tmp_path / "z.yaml")
    assert text in str(info.value) and str(info.value).startswith(f"{tmp_path / 'z.yaml'}:")
    assert math.isfinite(info.value.line or math.nan)
