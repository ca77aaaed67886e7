"""`serve --ros2` and `replay --publish --ros2`: the paper plan as ROS 2 topics, received by the rmw_zenoh
subscriber of tests/ros2_listener.py (real sessions on 127.0.0.1, free ports)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from tests import ros2_listener as rmw
from tests.net import free_port as _free_port
from tests.net import wait_until
from uavplan.fleet.archive import write_run_archive
from uavplan.fleet.mission import load_mission
from uavplan.fleet.pipeline import run_mission
from uavplan.io.zenoh_io import request_key, session_config, wait_for_peers

ROOT = Path(__file__).resolve().parents[2]
PATH = "nav_msgs/msg/Path"
TOPIC = "/uavplan/paper/uav1/path"


def _wait(pred, timeout_s: float = 30.0) -> bool:
    return wait_until(pred, timeout_s, 0.05)

@pytest.mark.e2e
def test_serve_ros2_keeps_the_plan_for_a_late_ros2_subscriber(tmp_path):
    port = _free_port()
    env = {**os.environ, "UAVPLAN_CACHE": str(tmp_path / "cache")}
    proc = subprocess.Popen([sys.executable, "-m", "uavplan.fleet.cli", "serve", "--site", "paper", "--listen",
                             f"tcp/127.0.0.1:{port}", "--missions-dir", str(ROOT / "missions"), "--ros2",
                             "--ros-domain-id", "11"], stderr=subprocess.PIPE, text=True, env=env)
    client = late = None
    try:
        client = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
        deadline = time.monotonic() + 30
        while not (wait_for_peers(client, timeout_s=0.5)
                   and any(r.ok is not None for r in client.liveliness().get("uavplan/paper/planner", timeout=1))):
            assert time.monotonic() < deadline and proc.poll() is None, "service did not come up"
        (reply,) = client.get(request_key("paper"), payload=(ROOT / "missions" / "paper.yaml").read_bytes(),
                              timeout=120.0)
        assert reply.ok is not None
        summary = json.loads(reply.ok.payload.to_bytes())
        assert summary["ros2"]["domain_id"] == 11 and summary["ros2"]["sent"] == 1
        late = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
        assert wait_for_peers(late)
        listener = rmw.Listener(late, domain_id=11)
        key = listener.subscribe(TOPIC, PATH, rmw.rihs01(PATH), transient_local=True)
        assert _wait(lambda: len(listener.samples[key]) == 1)
        (got,) = listener.samples[key]
        assert _wait(lambda: any(t.topic == TOPIC for t in listener.tokens.values()))
        assert got.gid == listener.publisher_token(TOPIC).gid and listener.dropped == []
        path = rmw.decode_mcap_ros2(got.payload, PATH)
        assert len(path.poses) > 10 and path.header.frame_id == "map"
        listener.close()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        for s in (late, client):
            if s is not None:
                s.close()


def test_replay_publishes_the_archived_plan_as_ros2_topics(tmp_path):
    from uavplan.fleet.replay import republish_ros2
    from uavplan.fleet.ros2 import Ros2Settings
    from uavplan.io.archive import read_archive

    os.environ.setdefault("UAVPLAN_CACHE", str(tmp_path / "cache"))
    run = run_mission(load_mission(ROOT / "missions" / "paper.yaml"))
    archive = write_run_archive(tmp_path / "paper.mcap", run, run.summary(), epoch_ns=1_900_000_000 * 10**9)
    port = _free_port()
    host = zenoh.open(session_config(listen=[f"tcp/127.0.0.1:{port}"]))
    sub = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
    try:
        assert wait_for_peers(sub)
        listener = rmw.Listener(sub, domain_id=0)
        key = listener.subscribe(TOPIC, PATH, rmw.rihs01(PATH), transient_local=True)
        rec = republish_ros2(host, read_archive(archive), "paper", ["uav1"], Ros2Settings(), linger_s=0.5)
        assert rec["sent"] == 1 and rec["matched"] == 1
        assert _wait(lambda: len(listener.samples[key]) == 1)
        path = rmw.decode_rosbags(listener.samples[key][0].payload, PATH)
        traj = run.result.plans["uav1"].trajectory
        stamps = np.array([p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in path.poses])
        t = (stamps - 1_900_000_000 * 10**9) / 1e9  # no mission clock in this archive: its own clock, t = 0 first
        xyz = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses])
        np.testing.assert_allclose(xyz, traj.positions(t), atol=1e-6)  # the archived 0.1 s setpoints
        listener.close()
    finally:
        sub.close()
        host.close()
