"""What is flown is what was certified: two vehicles crossing, their exported mission files flown as a PX4 flies a
waypoint mission (by an independent kinematic model written here) keep the separation, or are not exported."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pymap3d
import pytest
import yaml
from pymavlink import mavutil

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')

CROSSING: dict[str, Any] = {
    "version": 1,
    "site": {"name": "crossing", "origin": {"latitude_deg": 47.0, "longitude_deg": 8.5, "altitude_amsl_m": 400.0},
             "bounds": {"min_enu_m": [-20, -20, 0], "max_enu_m": [20, 20, 12]}},
    # a wall on either side of the crossing: no room to pass each other side by side, only one after the other
    "obstacles": [{"name": f"block{i}", "box": {"center_m": [x, y, 5.0], "size_m": [7.0, 7.0, 10.0]}}
                  for i, (x, y) in enumerate([(-5.2, -5.2), (5.2, -5.2), (-5.2, 5.2), (5.2, 5.2)])],
    "vehicles": [
        {"id": "east", "start": {"position_m": [-14, 0, 4]}, "goal": {"position_m": [14, 0, 4]}, "priority": 1,
         "fixed_altitude": True},
        {"id": "north", "start": {"position_m": [0, -14, 4], "yaw_deg": 90}, "goal": {"position_m": [0, 14, 4]},
         "fixed_altitude": True},
    ],
    "planner": {"particles": 16, "iterations": 25, "subproblems": 4, "seed": 3, "waypoints": 3},
    "deconfliction": {"separation_margin_m": 0.5, "max_rounds": 3},
}


def _fly_plan(path: Path, origin: tuple[float, float, float], takeoff_mps: float, accel_mps2: float,
              t: np.ndarray) -> np.ndarray:
    """Positions (T, 3) ENU at mission times t of a .plan flown as a PX4 flies it, started at t = 0: a vertical
    climb from the ground to the take-off altitude (trapezoid at ``takeoff_mps``, ``accel_mps2``), NAV_DELAY's
    seconds, then straight legs at the DO_CHANGE_SPEED in effect (speed changes taken at once), hover at the last
    waypoint. Written from the MAVLink definitions, sharing no code with the exporter."""
    items = json.loads(path.read_text())["mission"]["items"]
    pts: list[tuple[float, float, float]] = []
    speeds: list[float] = []
    speed, delay = 0.0, 0.0
    for it in items:
        p = [math.nan if v is None else v for v in it["params"]]
        if it["command"] == 93:
            delay = max(p[0], 0.0)
        elif it["command"] == 178:
            speed = p[1]
        elif it["command"] in (16, 22):
            if pts:
                speeds.append(speed)
            e, n, _ = pymap3d.geodetic2enu(p[4], p[5], origin[2] + p[6], *origin)
            pts.append((e, n, p[6]))
    wp = np.asarray(pts)
    h = wp[0, 2]
    ramp = takeoff_mps / accel_mps2
    climb = 2 * ramp + max(h - takeoff_mps * ramp, 0.0) / takeoff_mps
    times = [climb + delay]
    for a, b, v in zip(wp[:-1], wp[1:], speeds, strict=True):
        times.append(times[-1] + float(np.linalg.norm(b - a)) / v)
    out = np.column_stack([np.interp(t, times, wp[:, k]) for k in range(3)])
    before = t < times[0]
    out[before, 2] = np.minimum(h, np.interp(t[before], [0.0, climb], [0.0, h]))
    return out


def _setpoints_enu(tlog: Path) -> np.ndarray:
    """The positions (N, 3) ENU of a tlog's SET_POSITION_TARGET_LOCAL_NED stream (NED about the site origin)."""
    log = mavutil.mavlink_connection(str(tlog))
    pts = []
    while (msg := log.recv_match(type="SET_POSITION_TARGET_LOCAL_NED")) is not None:
        pts.append((msg.y, msg.x, -msg.z))
    return np.asarray(pts)


def test_crossing_mission_files_flown_as_waypoint_missions_keep_the_separation(tmp_path: Path) -> None:
    mission = tmp_path / "crossing.yaml"
    mission.write_text(yaml.safe_dump(CROSSING))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "plan", str(mission), "-o", str(out),
                           "--no-publish"], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"]
    # the premise: the walls leave one way through, so the certified plans (the setpoint streams) cross in space
    # and only timing keeps them apart; mission files must carry that timing, be separated in space, or be refused
    streams = [_setpoints_enu(out / f"{v['id']}.tlog")[::5] for v in CROSSING["vehicles"]]
    in_space = np.linalg.norm(streams[0][:, None, :] - streams[1][None, :, :], axis=2).min()
    assert in_space < 0.3 + 0.3 + 0.5, f"the planned paths stay {in_space:.2f} m apart in space: nothing to test"
    model = (summary.get("flown") or {}).get("model", {})
    origin = (47.0, 8.5, 400.0)
    t = np.arange(0.0, 120.0, 0.01)
    flights = {}
    for v in CROSSING["vehicles"]:
        plan = out / f"{v['id']}.plan"
        if plan.exists():
            flights[v["id"]] = _fly_plan(plan, origin, model.get("takeoff_speed_mps", 1.0),
                                         model.get("acceleration_mps2", 2.0), t)
        else:  # refused: summary.json says why, naming the other vehicle; its setpoint stream is there
            why = summary["flown"]["vehicles"][v["id"]]["mission_file"]["refused"]
            assert why and any(o["id"] in why for o in CROSSING["vehicles"] if o["id"] != v["id"])
            assert (out / f"{v['id']}.tlog").stat().st_size > 0
    if len(flights) == 2:
        need = 0.3 + 0.3 + 0.5  # both safety radii and the mission's margin
        d = np.linalg.norm(flights["east"] - flights["north"], axis=1)
        assert d.min() >= need, f"flown as waypoint missions the pair comes {d.min():.2f} m close, {need} required"


FLOOR: dict[str, Any] = {
    "version": 1,
    "site": {"name": "terrace", "origin": {"latitude_deg": 53.5, "longitude_deg": 9.97, "altitude_amsl_m": 5.0},
             # the flight volume starts 1.5 m above the ground: take-off and landing cross its floor
             "bounds": {"min_enu_m": [-12, -12, 1.5], "max_enu_m": [12, 12, 8]}},
    "obstacles": [{"name": "kiosk", "box": {"center_m": [0, 3, 2], "size_m": [2, 2, 4]}}],
    "vehicles": [
        {"id": "east", "start": {"position_m": [-9, 0, 3]}, "goal": {"position_m": [9, 0, 3]}, "fixed_altitude": True,
         "priority": 1},
        {"id": "north", "start": {"position_m": [5, -9, 4], "yaw_deg": 90}, "goal": {"position_m": [5, 9, 4]},
         "fixed_altitude": True},
    ],
    "planner": {"particles": 12, "iterations": 10, "subproblems": 3, "seed": 2, "waypoints": 2},
}


def test_a_site_whose_flight_volume_starts_above_the_ground_keeps_its_mission_files(tmp_path: Path) -> None:
    """Issue 23: the take-off and landing columns cross the volume's floor; the flight between stays in it. Every
    vehicle gets its mission file, and the console says each vehicle's decision once."""
    mission = tmp_path / "terrace.yaml"
    mission.write_text(yaml.safe_dump(FLOOR))
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "plan", str(mission), "-o", str(out),
                           "--no-publish", "--start-at", "2026-05-01T09:30:00Z"], capture_output=True, text=True,
                          timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    flown = json.loads((out / "summary.json").read_text())["flown"]
    for v in FLOOR["vehicles"]:
        mf = flown["vehicles"][v["id"]]["mission_file"]
        assert mf["certified"], mf["refused"]
        assert (out / f"{v['id']}.plan").is_file() and (out / f"{v['id']}.waypoints").is_file()
        # the mission takes off from the ground (below the volume) and lands there
        items = json.loads((out / f"{v['id']}.plan").read_text())["mission"]["items"]
        assert items[0]["command"] == 22 and items[-1]["command"] == 21 and items[-1]["params"][6] == 0.0
        decisions = [line for line in proc.stderr.splitlines() if line.startswith(f"uavplan-fleet: {v['id']}: ")]
        assert len(decisions) == 1 and "mission file certified" in decisions[0], proc.stderr
