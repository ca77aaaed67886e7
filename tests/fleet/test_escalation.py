"""A retry with more clearance keeps the start, goal and via points reachable: a start under 1 m from an obstacle,
whose first candidates fail the exact clearance check, is planned or reported infeasible, never bad input."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from uavplan import MaxIterations, minimize
from uavplan.fleet.cli import main
from uavplan.fleet.mission import load_mission
from uavplan.fleet.pipeline import vehicle_tasks
from uavplan.fleet.site import site_of


def _mission(tmp_path: Path, gap_m: float) -> Path:
    """A vehicle that starts ``gap_m`` from the face of a box (its safety sphere, 0.3 m plus the setpoint
    allowance 0.15 m, clears it) and flies past the box's corner to a goal behind it."""
    doc = {"version": 1,
           "site": {"name": "gate", "origin": {"latitude_deg": 46.6, "longitude_deg": 14.26, "altitude_amsl_m": 446.0},
                    "bounds": {"min_enu_m": [-4, -6, 0], "max_enu_m": [16, 6, 8]}},
           "obstacles": [{"name": "kiosk", "box": {"center_m": [0.5 + gap_m, 0.0, 2.0], "size_m": [1.0, 2.0, 4.0]}}],
           "planner": {"particles": 16, "subproblems": 4, "iterations": 12},
           "vehicles": [{"id": "uav1", "start": {"position_m": [0.0, 0.0, 2.0]},
                         "goal": {"position_m": [12.0, 0.5, 2.0]}}],
           "outputs": {"dir": str(tmp_path / "out")}}
    path = tmp_path / "gate.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize("margin_m", [0.12, 0.3, 0.6])
def test_a_retry_with_more_clearance_keeps_a_start_near_an_obstacle(tmp_path, monkeypatch, margin_m):
    """The start's safety sphere clears the kiosk by 5 cm; a retry asks 0.12 - 0.6 m of extra clearance (what a
    failed certificate asks: 0.1 m and the shortfall). The extra clearance fades near the start and goal, so the
    vehicle is still planned and certified; without the fade every candidate starts inside the margin."""
    import uavplan.constraints

    mission = load_mission(_mission(tmp_path, 0.5))
    site = site_of(mission)
    task = vehicle_tasks(mission, site, seed=0)[0]
    problem = task.attached(site, [])
    planner = replace(task.planner, clearance_margin_m=margin_m)
    res = minimize(problem, task.algorithm, MaxIterations(task.iterations), seed=0, planner=planner)
    assert res.success, res.message
    traj = res.selected.trajectory
    d = site.fcl.distances(traj.positions(np.linspace(0.0, traj.t_f, 4000)))
    assert d.min() >= problem.safety_radius_m  # independently: FCL on the flown samples
    monkeypatch.setattr(uavplan.constraints, "FADE_M", 1e-9)
    res = minimize(problem, task.algorithm, MaxIterations(task.iterations), seed=0, planner=planner)
    assert not res.success and "kiosk" in res.message  # without the fade: no candidate reaches its start


@pytest.mark.e2e
@pytest.mark.parametrize("gap_m", [0.9, 0.5])
def test_a_start_under_a_metre_from_a_box_is_planned_or_infeasible_never_bad_input(tmp_path, capsys, gap_m):
    code = main(["plan", str(_mission(tmp_path, gap_m)), "--no-publish"])
    err = capsys.readouterr().err
    assert code in (0, 1), err
    assert "inside obstacle" not in err
