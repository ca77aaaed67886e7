"""Mesh obstacles: the surrogate is conservative, and certification with FCL is exact where it matters."""

from __future__ import annotations

import re

import numpy as np
import pytest
import trimesh
import trimesh.proximity

from uavplan import DecompositionPSO, MissionProblem, PlannerSettings, World
from uavplan.fleet.collision import FCLWorld
from uavplan.fleet.deconflict import plan_fleet
from uavplan.fleet.site import FLEET_RESOLUTION, build_site
from uavplan.fleet.task import VehicleTask
from uavplan.fleet.world import SURROGATE_ERROR_FACTOR, MeshObstacle, occupancy


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("UAVPLAN_CACHE", str(tmp_path / "cache"))


def _tower() -> trimesh.Trimesh:
    m = trimesh.creation.icosphere(subdivisions=3, radius=2.0)
    m.apply_scale((1.0, 1.5, 3.0))
    m.apply_translation((1.0, -0.5, 6.0))
    return m


def test_occupancy_matches_analytic_box():
    box = trimesh.creation.box((2.0, 3.0, 1.0))
    box.apply_translation((0.3, -0.2, 0.5))
    p = 0.1
    origin = np.array([-1.5, -2.0, -0.5])
    shape = (31, 41, 21)
    occ = occupancy(box.vertices, box.faces, origin, shape, p)
    ii, jj, kk = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    c = origin + np.stack([ii, jj, kk], axis=-1) * p
    lo, hi = box.bounds
    inside = np.all((c > lo) & (c < hi), axis=-1)
    on_face = np.any(np.isclose(c, lo) | np.isclose(c, hi), axis=-1)
    # cell centres exactly on a face may go either way; every other centre must be classified exactly
    assert np.array_equal(occ[~on_face], inside[~on_face])


def test_surrogate_never_overstates_clearance(rng):
    mesh = _tower()
    obs = MeshObstacle("tower", mesh.vertices, mesh.faces, pitch_m=0.15)
    lo, hi = mesh.bounds
    pts = lo - 1.5 + rng.random((4000, 3)) * (hi - lo + 3.0)
    true = -trimesh.proximity.signed_distance(mesh, pts)  # trimesh counts inside as positive
    sd = obs.distance_xyz(pts[:, 0], pts[:, 1], pts[:, 2])
    assert np.all(sd <= true + 1e-9)  # conservative everywhere: the swarm never sees more room than there is
    near = np.abs(true) < 1.0
    # and not uselessly so: within the stated error bound near the surface (quantisation + interpolation)
    assert np.max(true[near] - sd[near]) <= 2 * SURROGATE_ERROR_FACTOR * obs.pitch_m


def test_fcl_clearance_is_exact_distance(rng):
    mesh = _tower()
    obs = MeshObstacle("tower", mesh.vertices, mesh.faces)
    fw = FCLWorld(World.of([obs]))
    lo, hi = mesh.bounds
    pts = lo - 2.0 + rng.random((60, 3)) * (hi - lo + 4.0)
    true = -trimesh.proximity.signed_distance(mesh, pts)
    for p, d in zip(pts, true, strict=True):
        rep = fcl_rep = fw.clearance(p[None], 0.3)
        if d < -SURROGATE_ERROR_FACTOR * obs.pitch_m:  # deep inside: must be flagged, whatever FCL's surface distance
            assert not rep.ok and rep.inside == "tower"
        elif d > 0:
            assert fcl_rep.margin_m == pytest.approx(d - 0.3, abs=1e-6)  # FCL on the triangles is exact


def _thin_plate() -> trimesh.Trimesh:
    """A wall 4 cm thick: thinner than the surrogate's 15 cm cells, so no cell centre lies inside it."""
    m = trimesh.creation.box((0.04, 8.0, 8.0))
    m.apply_translation((0.04, 0.0, 4.0))  # x in [0.02, 0.06] m: between the cell centres at 0 and 0.15 m
    return m


def test_plan_through_what_the_surrogate_misses_is_rejected_by_fcl():
    plate = _thin_plate()
    obs = MeshObstacle("fence", plate.vertices, plate.faces, pitch_m=0.15)
    # the surrogate says the crossing point is clear by more than the safety radius ...
    assert obs.distance_xyz(np.array([0.04]), np.array([0.0]), np.array([3.0]))[0] > 0.3
    world = World.of([obs], (-8.0, -3.0, 0.5), (8.0, 3.0, 7.5))
    site = build_site(world)
    prob = MissionProblem(start=(-6.0, 0.0, 3.0), goal=(6.0, 0.0, 3.0), world=world, name="uav1")
    spec = VehicleTask("uav1", 0, 0, prob, PlannerSettings(resolution=FLEET_RESOLUTION),
                       DecompositionPSO(n_particles=24, n_subproblems=4), 30, 0)
    res = plan_fleet(site, [spec], separation_margin_m=0.5, max_rounds=1)
    plan = res.plans["uav1"]
    # ... but FCL, on the real triangles, finds the contact: the plan is never accepted
    assert not plan.certified and not res.success and plan.certificate is None
    assert re.search(r"certification failed \(clearance -\d\.\d+ m to obstacle 'fence'", plan.message), plan.message


def test_start_near_a_mesh_is_checked_not_crashed():
    """A single (3,) point within the grid of a mesh: a scalar distance, so MissionProblem's endpoint check
    names the obstacle (it raised TypeError on item assignment to a numpy scalar before)."""
    m = _tower()
    mesh = MeshObstacle("tower", m.vertices, m.faces)
    d = mesh.signed_distance(np.array([1.0, -0.5, 6.0]))  # the centre: inside
    assert np.ndim(d) == 0 and float(d) < 0
    world = World.of([mesh])
    with pytest.raises(Exception, match="lies inside obstacle 'tower'"):
        MissionProblem(start=(1.0, -0.5, 6.0), goal=(20.0, 0.0, 6.0), world=world)
