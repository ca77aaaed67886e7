"""``--allow-partial``: the certified, mutually separated vehicles are delivered, the rest named, exit 1."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader

from uavplan.fleet.mission import load_mission
from uavplan.fleet.partial import grounded_vehicles, partial_run
from uavplan.fleet.pipeline import run_mission
from uavplan.fleet.separation import Conflict, SeparationReport

from .test_cli_plan import ROOT, run_cli

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')


def _walled_with_a_hop(tmp_path: Path) -> Path:
    """The paper mission with a wall across the diagonal (uav1 cannot reach its goal) and a second vehicle,
    ``hop``, on uav1's side of the wall, which can."""
    doc = yaml.safe_load((ROOT / "missions" / "paper.yaml").read_text())
    doc["obstacles"] = [{"name": "wall", "box": {"center_m": [3.0, 3.0, 2.0], "size_m": [0.5, 30.0, 10.0],
                                                  "yaw_deg": 45.0}}]
    hop = {**doc["vehicles"][0], "id": "hop", "start": {"position_m": [3.0, -0.4, 2.0], "yaw_deg": 0.0},
           "goal": {"position_m": [0.8, -0.4, 2.0], "yaw_deg": 0.0}}
    doc["vehicles"].append(hop)
    doc["planner"] = {"particles": 16, "subproblems": 4, "iterations": 10}
    path = tmp_path / "walled.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_allow_partial_delivers_the_certified_vehicle_and_names_the_grounded_one(tmp_path):
    mission = _walled_with_a_hop(tmp_path)
    out = tmp_path / "out"
    proc = run_cli("plan", str(mission), "-o", str(out), "--allow-partial", "--no-publish", cwd=tmp_path,
                   env_cache=tmp_path / "cache")
    assert proc.returncode == 1, proc.stderr  # still a failed run
    assert "partial fleet: 1 of 2 vehicles delivered; 1 left on the ground" in proc.stderr
    assert "vehicle 'uav1' stays on the ground: not certified:" in proc.stderr
    data = json.loads((out / "summary.json").read_text())
    assert data["success"] is False
    assert data["partial"]["flying"] == ["hop"]
    assert list(data["partial"]["grounded"]) == ["uav1"]
    assert set(data["exports"]) == {"hop"}
    assert sorted(data["flown"]["vehicles"]) == ["hop"]
    names = {p.name for p in out.iterdir()}
    assert any(n.startswith("hop") and n.endswith(".tlog") for n in names)
    assert not any(n.startswith("uav1") for n in names)
    with open(out / data["archive"], "rb") as f:  # the archive holds the vehicle that flies, not the other
        topics = {ch.topic for ch in make_reader(f).get_summary().channels.values()}
    assert any("hop" in t for t in topics) and not any("uav1" in t for t in topics)
    # the default stays all or nothing
    out2 = tmp_path / "out2"
    proc2 = run_cli("plan", str(mission), "-o", str(out2), "--no-publish", cwd=tmp_path, env_cache=tmp_path / "cache")
    assert proc2.returncode == 1
    assert sorted(p.name for p in out2.iterdir()) == ["summary.json"]


def test_the_lower_ranked_of_a_conflicting_pair_stays_on_the_ground(tmp_path, monkeypatch):
    """Two certified vehicles said to conflict: the higher-ranked one flies, the other is grounded with the
    shortfall; the partial fleet is certified again on its own."""
    monkeypatch.setenv("UAVPLAN_CACHE", str(tmp_path / "cache"))
    doc = yaml.safe_load(_walled_with_a_hop(tmp_path).read_text())
    doc["obstacles"] = []
    doc["vehicles"][0]["goal"] = {"position_m": [1.0, 5.5, 2.0], "yaw_deg": 0.0}  # both feasible now
    path = tmp_path / "two.yaml"
    path.write_text(yaml.safe_dump(doc))
    run = run_mission(load_mission(path))
    assert all(p.certified for p in run.result.plans.values())
    fake = SeparationReport(-0.2, ("uav1", "hop"), (Conflict(0, 1, -0.2),))  # indices in file order
    clashing = replace(run, result=replace(run.result, separation=fake))
    flying, grounded = grounded_vehicles(clashing)
    assert flying == ["uav1"]  # same priority: file order ranks uav1 first
    assert grounded == {"hop": "comes 0.20 m too close to 'uav1', which flies (higher rank)"}
    sub, _ = partial_run(clashing)
    assert sub is not None and [t.id for t in sub.tasks] == ["uav1"] and sub.result.success
