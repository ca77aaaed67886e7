"""Meshes that are not watertight (buildings without bottom faces, as GIS and CAD exports often come): the planner
sees their inside, the user is told what was assumed."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')

REPO = Path(__file__).parents[2]
HARD = REPO / "missions" / "hard"


def _open_box() -> tuple[np.ndarray, np.ndarray, trimesh.Trimesh]:
    closed = trimesh.creation.box((12.0, 8.0, 20.0))
    closed.apply_translation((0.0, 0.0, 10.0))
    keep = closed.triangles_center[:, 2] > 1e-6  # no bottom faces
    return np.asarray(closed.vertices), np.asarray(closed.faces[keep]), closed


def test_an_open_shell_is_solid_to_the_planner(tmp_path, monkeypatch):
    """Regression: the occupancy grid came from the parity of vertical ray crossings, which an open shell turns
    inside out (the sky above the roof 'inside', the building's interior 'outside'): the swarm flew through walls."""
    from uavplan.fleet.world import MeshObstacle

    monkeypatch.setenv("UAVPLAN_CACHE", str(tmp_path))
    v, f, closed = _open_box()
    ob = MeshObstacle("block", v, f)
    rng = np.random.default_rng(3)
    p = np.column_stack([rng.uniform(-9, 9, 3000), rng.uniform(-7, 7, 3000), rng.uniform(0.2, 23, 3000)])
    sd = ob.signed_distance(p)
    exact = trimesh.proximity.signed_distance(closed, p)  # of the closed box: positive inside (trimesh's sign)
    far = np.abs(exact) > 2.0 * ob.pitch_m  # the surrogate is exact away from the surface
    np.testing.assert_array_equal(sd[far] < 0, exact[far] > 0)
    assert np.all(sd <= -exact + 1e-9)  # and conservative: never more clearance than the closed box leaves
    assert ob.inside_test == "winding number" and ob.open_edges == 4


def test_validate_names_the_open_mesh_and_what_was_assumed(tmp_path):
    env = {**os.environ, "UAVPLAN_CACHE": str(tmp_path)}
    proc = subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "validate", str(HARD / "urban_canyon.yaml")],
                          capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0 and proc.stdout.startswith("OK: ")
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 8  # one line per mesh obstacle
    head = f"uavplan-fleet: warning: {HARD / 'urban_canyon.yaml'}:9: obstacles[0]: "
    assert lines[0] == (head + "obstacle 'north-a': mesh file meshes/block_open.stl is not watertight (4 open edges): "
                        "its inside is taken where the generalised winding number exceeds 1/2, i.e. the shell closed "
                        "across its openings")


def test_a_route_past_open_buildings_is_certified_outside_them(tmp_path, monkeypatch):
    """The crossing of the urban canyon (through a gap between two rows of open-bottom blocks) plans and is
    certified; every point of it lies outside every closed block (trimesh, independent of the planner)."""
    import yaml

    from uavplan.fleet.mission import load_mission
    from uavplan.fleet.pipeline import run_mission

    monkeypatch.setenv("UAVPLAN_CACHE", str(tmp_path / "cache"))
    doc = yaml.safe_load((HARD / "urban_canyon.yaml").read_text())
    doc["vehicles"] = [v for v in doc["vehicles"] if v["id"] == "crossing"]
    doc["obstacles"] = [o for o in doc["obstacles"] if o["name"] in ("south-b", "north-b", "south-c", "north-c")]
    doc["planner"].update(particles=32, iterations=60, subproblems=4)
    path = HARD / f".tmp_open_{os.getpid()}.yaml"
    try:
        path.write_text(yaml.safe_dump(doc))
        run = run_mission(load_mission(path))
    finally:
        path.unlink(missing_ok=True)
    plan = run.result.plans["crossing"]
    assert plan.certified, plan.message
    _, _, closed = _open_box()
    pts = plan.trajectory.positions(np.linspace(0.0, plan.trajectory.t_f, 4000))
    for o in doc["obstacles"]:
        block = closed.copy()
        block.apply_translation(o["mesh"]["position_m"])
        assert not block.contains(pts).any(), o["name"]
        assert np.min(np.abs(trimesh.proximity.signed_distance(block, pts))) >= 0.3 - 1e-6
