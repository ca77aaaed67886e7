"""`uavplan-fleet replay`: summary, plots, a synthetic flight log with a known error, unfinished archives."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uavplan.fleet.archive import write_run_archive
from uavplan.fleet.mission import load_mission
from uavplan.fleet.pipeline import run_mission

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')

ROOT = Path(__file__).resolve().parents[2]
OFFSET = np.array([0.3, -0.2, 0.1])  # ENU, m
NOISE = 0.01  # m, per axis


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    os.environ.setdefault("UAVPLAN_CACHE", str(tmp_path_factory.mktemp("cache")))
    mission = load_mission(ROOT / "missions" / "paper.yaml")
    run = run_mission(mission)
    path = write_run_archive(tmp_path_factory.mktemp("a") / "paper.mcap", run, run.summary())
    return path, run


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", *args], capture_output=True, text=True,
                          timeout=120)


def _flight_log(path: Path, traj, rng, *, offset=OFFSET, noise_m: float = NOISE, rate_hz: float = 20.0) -> None:
    """The plan flown with a constant offset and white noise, as LOCAL_POSITION_NED (pymavlink)."""
    from pymavlink.dialects.v20 import common as mavlink2

    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    t = np.arange(0.0, traj.t_f, 1.0 / rate_hz)
    p = traj.positions(t) + offset + rng.normal(0.0, noise_m, (len(t), 3))
    with open(path, "wb") as fh:
        for tk, (e, n, u) in zip(t, p, strict=True):
            msg = mav.local_position_ned_encode(int(round(tk * 1e3)), n, e, -u, 0.0, 0.0, 0.0)
            fh.write(struct.pack(">Q", int(tk * 1e6)) + msg.pack(mav))


def test_replay_summary_and_plots(archive, tmp_path):
    path, run = archive
    proc = _cli("replay", str(path), "--plots", str(tmp_path / "plots"))
    assert proc.returncode == 0, proc.stderr
    length = run.result.plans["uav1"].objectives["length"]
    assert f"{length:.2f}" in proc.stdout and "True" in proc.stdout
    for name in ("top_view.png", "uav1_profiles.png", "convergence.png"):
        assert (tmp_path / "plots" / name).stat().st_size > 10_000  # a real picture, not an empty canvas


def test_replay_flight_reports_the_known_tracking_error(archive, tmp_path, rng):
    path, run = archive
    log = tmp_path / "flight.tlog"
    _flight_log(log, run.result.plans["uav1"].trajectory, rng)
    proc = _cli("replay", str(path), "--flight", str(log))
    assert proc.returncode == 0, proc.stderr
    line = next(x for x in proc.stdout.splitlines() if x.startswith("flight "))
    mean = float(line.split("tracking error mean ")[1].split(" m")[0])
    # |offset| = 0.374 m; the noise adds about 3 sigma^2 / (2 |offset|) on average, and the plan is
    # interpolated from 10 Hz samples (< 1 mm at these speeds)
    expected = float(np.linalg.norm(OFFSET))
    assert mean == pytest.approx(expected, abs=0.005)
    flown = float(line.split("flown length ")[1].split(" m")[0])
    assert flown >= run.result.plans["uav1"].objectives["length"]  # noise only adds length


def test_replay_of_an_unfinished_archive_warns(archive, tmp_path):
    path, _ = archive
    raw = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(raw[: int(len(raw) * 0.7)])
    proc = _cli("replay", str(cut))  # killed mid-chunk: the complete chunks still replay
    assert proc.returncode == 0, proc.stderr
    assert "not finished" in proc.stderr and "unfinished file" in proc.stdout and "uav1" in proc.stdout


def test_replay_of_a_missing_file_is_a_clear_error(tmp_path):
    proc = _cli("replay", str(tmp_path / "nope.mcap"))
    assert proc.returncode == 2 and "not found" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_replay_publish_resends_the_archived_plans(archive):
    import json
    import socket
    import threading

    import zenoh

    from uavplan.io.zenoh_io import session_config

    path, run = archive
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    ground = zenoh.open(session_config(listen=[f"tcp/127.0.0.1:{port}"]))
    got, done = [], threading.Event()
    sub = ground.declare_subscriber("uavplan/paper/*/plan", lambda smp: (got.append(json.loads(
        smp.payload.to_bytes())), done.set()))
    try:
        proc = _cli("replay", str(path), "--publish", "--connect", f"tcp/127.0.0.1:{port}")
        assert proc.returncode == 0, proc.stderr
        assert done.wait(10.0)
    finally:
        sub.undeclare()
        ground.close()
    assert got[0]["vehicle"] == "uav1" and got[0]["t_f_s"] == pytest.approx(run.result.plans["uav1"].trajectory.t_f)
