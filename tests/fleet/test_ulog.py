"""`replay --flight` with a PX4 ULog written by the test (tests/fleet/ulog_fixture.py, PX4's own message formats):
a flight of the paper plan with a known lateral excursion and a known yaw error, logged in PX4's local frame (its
origin 5 m from the site's) on the boot clock, is put on the plan's clock by its trajectory_setpoint and the
deviations are found where they were put."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from pyulog import ULog

from tests.fleet.ulog_fixture import TRAJECTORY_SETPOINT, VEHICLE_ATTITUDE, VEHICLE_LOCAL_POSITION, write_ulog
from uavplan.fleet.archive import write_run_archive
from uavplan.fleet.mission import load_mission
from uavplan.fleet.pipeline import run_mission

ROOT = Path(__file__).resolve().parents[2]
BOOT_AT_PLAN_T0_S = 63.37  # the vehicle's boot clock when the plan's t = 0 came
BUMP_M, BUMP_AT_S = 0.8, 4.5  # a lateral (east) excursion, peaking here on the plan's clock
YAW_ERR_DEG, YAW_FROM_S, YAW_TO_S = 15.0, 2.0, 3.0
EKF_ORIGIN_ENU_M = (4.0, -3.0, 0.0)  # PX4's local origin in the site frame


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    os.environ.setdefault("UAVPLAN_CACHE", str(tmp_path_factory.mktemp("cache")))
    mission = load_mission(ROOT / "missions" / "paper.yaml")
    run = run_mission(mission)
    path = write_run_archive(tmp_path_factory.mktemp("a") / "paper.mcap", run, run.summary())
    return path, run


def _flight(path: Path, run, *, setpoints: bool = True) -> None:
    traj = run.result.plans["uav1"].trajectory
    o = run.origin
    ref = pymap3d.enu2geodetic(*EKF_ORIGIN_ENU_M, o.latitude_deg, o.longitude_deg, o.altitude_amsl_m)

    def local_ned(enu: np.ndarray) -> np.ndarray:  # site ENU -> PX4's local NED about its own origin
        lat, lon, alt = pymap3d.enu2geodetic(enu[:, 0], enu[:, 1], enu[:, 2], o.latitude_deg, o.longitude_deg,
                                             o.altitude_amsl_m)
        return np.column_stack(pymap3d.geodetic2ned(lat, lon, alt, *ref))

    t = np.arange(-2.0, traj.t_f + 1.0, 0.02)  # plan clock, 50 Hz, from the preroll to after the landing
    d = traj.derivatives(t)
    enu = d[0, :, :3].copy()
    enu[:, 0] += BUMP_M * np.exp(-0.5 * ((t - BUMP_AT_S) / 0.15) ** 2)
    yaw_ned = math.pi / 2 - d[0, :, 3] + np.where((t >= YAW_FROM_S) & (t <= YAW_TO_S), math.radians(YAW_ERR_DEG), 0)
    boot_us = np.round((t + BOOT_AT_PLAN_T0_S) * 1e6).astype(np.int64)
    ned = local_ned(enu)
    topics = {
        "vehicle_local_position": (VEHICLE_LOCAL_POSITION, {
            "timestamp": boot_us, "timestamp_sample": boot_us - 3000, "x": ned[:, 0], "y": ned[:, 1],
            "z": ned[:, 2], "xy_valid": 1, "z_valid": 1, "xy_global": 1, "z_global": 1, "ref_lat": ref[0],
            "ref_lon": ref[1], "ref_alt": ref[2], "heading": yaw_ned}),
        "vehicle_attitude": (VEHICLE_ATTITUDE, {
            "timestamp": boot_us + 1000, "timestamp_sample": boot_us,
            "q": np.column_stack([np.cos(yaw_ned / 2), 0 * t, 0 * t, np.sin(yaw_ned / 2)])}),
    }
    if setpoints:  # what the offboard stream commanded: the plan, holding its start pose before t = 0
        sp = local_ned(d[0, :, :3])
        topics["trajectory_setpoint"] = (TRAJECTORY_SETPOINT, {
            "timestamp": boot_us + 500, "position": sp, "velocity": np.zeros_like(sp),
            "acceleration": np.zeros_like(sp), "jerk": np.full_like(sp, np.nan), "yaw": math.pi / 2 - d[0, :, 3],
            "yawspeed": np.nan})
    write_ulog(path, topics, start_us=int(boot_us[0]) - 5_000_000)


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", *args], capture_output=True, text=True,
                          timeout=120)


def test_the_fixture_is_a_ulog_pyulog_reads_with_px4s_fields(archive, tmp_path):
    _, run = archive
    log = tmp_path / "f.ulg"
    _flight(log, run)
    u = ULog(str(log))
    assert not u.file_corruption
    lp = u.get_dataset("vehicle_local_position")
    names = [f.field_name for f in lp.field_data]
    assert names[:4] == ["timestamp", "timestamp_sample", "ref_timestamp", "ref_lat"]  # PX4's layout: 8 bytes first
    assert {"x", "y", "z", "heading", "dead_reckoning", "hagl_max_xy"} <= set(names)
    assert len(lp.data["timestamp"]) == len(u.get_dataset("trajectory_setpoint").data["timestamp"])


def test_replay_finds_the_deviations_put_into_a_ulog(archive, tmp_path):
    from uavplan.fleet.replay import flight_report
    from uavplan.io.archive import read_archive

    path, run = archive
    log = tmp_path / "f.ulg"
    _flight(log, run)
    rep = flight_report(read_archive(path), "uav1", log)
    assert rep["log"] == "vehicle_local_position" and rep["alignment"] == "trajectory_setpoint"
    # the offset is found to the search's 10 ms; the setpoints then lie on the plan (float32, 10 Hz plan samples)
    assert rep["clock_offset_s"] == pytest.approx(BOOT_AT_PLAN_T0_S + 0.0005, abs=0.011)
    assert rep["setpoint_deviation_max_m"] < 0.03
    # the excursion, in the site frame although logged about PX4's own origin 5 m away
    assert rep["tracking_error_max_m"] == pytest.approx(BUMP_M, abs=0.03)
    assert rep["tracking_error_max_at_s"] == pytest.approx(BUMP_AT_S, abs=0.05)
    assert rep["yaw_error_max_deg"] == pytest.approx(YAW_ERR_DEG, abs=0.5)
    assert YAW_FROM_S - 0.05 <= rep["yaw_error_max_at_s"] <= YAW_TO_S + 0.05
    outside = rep["tracking_error_mean_m"]
    assert outside < 0.1  # the bump is short: the mean stays small


def test_replay_cli_prints_the_ulog_comparison(archive, tmp_path):
    path, run = archive
    log = tmp_path / "f.ulg"
    _flight(log, run)
    proc = _cli("replay", str(path), "--flight", str(log))
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if x.startswith("f.ulg: "))
    assert "aligned by trajectory_setpoint" in line
    assert float(line.split("tracking error max ")[1].split(" m")[0]) == pytest.approx(BUMP_M, abs=0.03)


def test_a_ulog_without_setpoints_is_aligned_by_its_first_sample(archive, tmp_path):
    from uavplan.fleet.replay import flight_report
    from uavplan.io.archive import read_archive

    path, run = archive
    log = tmp_path / "f.ulg"
    _flight(log, run, setpoints=False)
    rep = flight_report(read_archive(path), "uav1", log)
    assert rep["alignment"] == "first sample"
    assert rep["clock_offset_s"] == pytest.approx(BOOT_AT_PLAN_T0_S - 2.0, abs=1e-6)  # its preroll is taken as t = 0


def test_a_file_that_is_not_a_ulog_is_one_line_exit_2(archive, tmp_path):
    path, _ = archive
    bad = tmp_path / "bad.ulg"
    bad.write_bytes(b"not a ulog at all, just bytes" * 10)
    proc = _cli("replay", str(path), "--flight", str(bad))
    assert proc.returncode == 2 and "not a readable ULog" in proc.stderr and len(proc.stderr.splitlines()) == 1
