"""`uavplan-fleet plan` end to end, as a user runs it: exit codes, summary table, summary.json."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')

ROOT = Path(__file__).resolve().parents[2]


def run_cli(*args: str, cwd: Path, env_cache: Path) -> subprocess.CompletedProcess[str]:
    import os

    env = {**os.environ, "UAVPLAN_CACHE": str(env_cache)}
    return subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", *args], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


def test_plan_bundled_site_certifies_every_vehicle(tmp_path):
    out = tmp_path / "out"
    proc = run_cli("plan", str(ROOT / "missions" / "site.yaml"), "-o", str(out), "--workers", "2",
                   cwd=tmp_path, env_cache=tmp_path / "cache")
    assert proc.returncode == 0, proc.stderr
    data = json.loads((out / "summary.json").read_text())
    mission = yaml.safe_load((ROOT / "missions" / "site.yaml").read_text())
    assert [v["id"] for v in data["vehicles"]] == [v["id"] for v in mission["vehicles"]]
    assert all(v["certified"] for v in data["vehicles"]) and data["success"]
    assert data["min_separation_margin_m"] >= 0.0  # separation margin certified positive
    assert min(v["min_clearance_m"] for v in data["vehicles"]) >= 0.0  # FCL clearance beyond the safety radius
    assert data["conflicts_resolved"] >= 1  # the bundled site is built to need deconfliction
    for label in ("min separation margin", "min clearance", "certified"):
        assert label in proc.stdout
    flown = data["flown"]
    assert flown["model"]["name"] == "uavplan-autopilot/1" and flown["launch_s"] < 0
    for v in data["vehicles"]:  # every certified vehicle's setpoint stream; its mission files where certified
        assert (out / f"{v['id']}.tlog").stat().st_size > 0
        certified = flown["vehicles"][v["id"]]["mission_file"]["certified"]
        for ext in ("waypoints", "plan"):
            assert (out / f"{v['id']}.{ext}").exists() == certified
        if not certified:  # one line naming the other vehicle of the pair
            why = flown["vehicles"][v["id"]]["mission_file"]["refused"]
            assert any(repr(o["id"]) in why for o in data["vehicles"] if o["id"] != v["id"])
    assert flown["min_separation_margin_m"] >= 0.0  # the fleet as it would fly, certified
    assert sorted(x["system_id"] for x in flown["vehicles"].values()) == [1, 2, 3, 4, 5]  # unique by default
    from uavplan.io.archive import read_archive

    archive = read_archive(out / "riverside.mcap")
    assert archive.complete and {f"/{v['id']}/trajectory" for v in data["vehicles"]} <= set(archive.messages)
    assert len(archive.attachments) == 1 + 6  # the mission file and its six meshes
    # and the archive replays, writing the post-flight plots
    rep = run_cli("replay", str(out / "riverside.mcap"), "--plots", str(tmp_path / "plots"), cwd=tmp_path,
                  env_cache=tmp_path / "cache")
    assert rep.returncode == 0, rep.stderr
    assert {p.name for p in (tmp_path / "plots").iterdir()} == {
        "top_view.png", "convergence.png", *(f"{v['id']}_profiles.png" for v in data["vehicles"])}


def test_plan_same_seed_same_summary_whatever_the_workers(tmp_path):
    paper = ROOT / "missions" / "paper.yaml"
    a = run_cli("plan", str(paper), "-o", str(tmp_path / "a"), "--workers", "1", cwd=tmp_path,
                env_cache=tmp_path / "cache")
    b = run_cli("plan", str(paper), "-o", str(tmp_path / "b"), "--workers", "2", cwd=tmp_path,
                env_cache=tmp_path / "cache")
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    va = json.loads((tmp_path / "a" / "summary.json").read_text())["vehicles"]
    vb = json.loads((tmp_path / "b" / "summary.json").read_text())["vehicles"]
    for x, y in zip(va, vb, strict=True):
        for k in ("length_m", "t_f_s", "energy", "harshness", "min_clearance_m"):
            assert x[k] == y[k]
    # and the paper mission through the fleet path gives a length above the 2-D lower bound (9.4765 m)
    assert va[0]["length_m"] >= 9.4765


def _doc_with_wall(tmp_path: Path) -> Path:
    doc = yaml.safe_load((ROOT / "missions" / "paper.yaml").read_text())
    # a wall across the whole flight volume between start and goal: no route exists
    doc["obstacles"] = [{"name": "wall", "box": {"center_m": [3.0, 3.0, 2.0], "size_m": [0.5, 30.0, 10.0],
                                                  "yaw_deg": 45.0}}]  # across the diagonal
    doc["planner"] = {"particles": 16, "subproblems": 4, "iterations": 10}
    path = tmp_path / "walled.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_plan_infeasible_mission_exits_1_naming_the_vehicle(tmp_path):
    proc = run_cli("plan", str(_doc_with_wall(tmp_path)), "-o", str(tmp_path / "out"), cwd=tmp_path,
                   env_cache=tmp_path / "cache")
    assert proc.returncode == 1
    assert "vehicle 'uav1' not certified" in proc.stderr
    data = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert data["success"] is False and data["vehicles"][0]["certified"] is False
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["summary.json"]  # nothing exported


def test_plan_bad_input_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text((ROOT / "missions" / "paper.yaml").read_text().replace("safety_radius_m: 0.3",
                                                                          "safety_radius_m: -0.3"))
    proc = run_cli("plan", str(bad), cwd=tmp_path, env_cache=tmp_path / "cache")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.yaml:" in lines[0] and "safety_radius_m" in lines[0]
    assert not (tmp_path / "out").exists()  # nothing written on bad input


def test_plan_start_inside_mesh_obstacle_is_an_input_error(tmp_path):
    doc = yaml.safe_load((ROOT / "missions" / "site.yaml").read_text())
    doc["vehicles"] = [doc["vehicles"][0]]
    doc["vehicles"][0]["start"]["position_m"] = [12.0, 14.0, 5.0]  # inside the tower mesh
    path = ROOT / "missions" / f".tmp_inside_{np.random.default_rng().integers(1 << 30)}.yaml"
    try:
        path.write_text(yaml.safe_dump(doc))
        proc = run_cli("plan", str(path), "-o", str(tmp_path / "out"), cwd=tmp_path, env_cache=tmp_path / "cache")
    finally:
        path.unlink(missing_ok=True)
    assert proc.returncode == 2
    assert "vehicle 'uav1': start (12.0, 14.0, 5.0) lies inside obstacle 'tower'" in proc.stderr
