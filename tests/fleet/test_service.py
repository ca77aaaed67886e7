"""`serve` and `watch` with real Zenoh sessions on 127.0.0.1."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import zenoh

from uavplan.io.archive import read_archive
from uavplan.io.zenoh_io import PlanPublisher, request_key, session_config, wait_for_peers

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _alive(session: zenoh.Session, key: str) -> bool:
    return any(r.ok is not None for r in session.liveliness().get(key, timeout=1.0))


def test_serve_answers_good_bad_good_and_stops_cleanly(tmp_path):
    port = free_port()
    env = {**os.environ, "UAVPLAN_CACHE": str(tmp_path / "cache")}
    proc = subprocess.Popen([sys.executable, "-m", "uavplan.fleet.cli", "serve", "--site", "paper", "--listen",
                             f"tcp/127.0.0.1:{port}", "--missions-dir", str(ROOT / "missions")],
                            stderr=subprocess.PIPE, text=True, env=env)
    client = None
    try:
        client = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
        deadline = time.monotonic() + 30
        while not (wait_for_peers(client, timeout_s=0.5) and _alive(client, "uavplan/paper/planner")):
            assert time.monotonic() < deadline and proc.poll() is None, "service did not come up"
        plans = []
        sub = client.declare_subscriber("uavplan/paper/*/plan",
                                        lambda s: plans.append(json.loads(s.payload.to_bytes())))
        good = (ROOT / "missions" / "paper.yaml").read_bytes()

        def ask(payload: bytes) -> list[zenoh.Reply]:
            return list(client.get(request_key("paper"), payload=payload, timeout=120.0))

        r1 = ask(good)
        assert len(r1) == 1 and r1[0].ok is not None
        s1 = json.loads(r1[0].ok.payload.to_bytes())
        assert s1["success"] and s1["vehicles"][0]["certified"] and s1["published"] == 1
        r2 = ask(b"version: 1\nsite: [unclosed\n")
        assert len(r2) == 1 and r2[0].err is not None
        err = json.loads(r2[0].err.payload.to_bytes())["error"]
        assert "YAML syntax error" in err and "<request>" in err  # clear, and no temporary path leaked
        r3 = ask(good)  # still serving after the bad request
        assert r3[0].ok is not None and json.loads(r3[0].ok.payload.to_bytes())["success"]
        time.sleep(0.5)
        assert len(plans) == 2 and all(p["certified"] for p in plans)
        # a ground station that joins now gets the latest plan from the service's queryable
        late = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
        try:
            assert wait_for_peers(late)
            replies = [r.ok for r in late.get("uavplan/paper/*/plan", timeout=5.0) if r.ok is not None]
            assert [json.loads(r.payload.to_bytes()) for r in replies] == [plans[-1]]
        finally:
            late.close()
        sub.undeclare()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 0
        assert "stopped" in proc.stderr.read()
        deadline = time.monotonic() + 10
        while _alive(client, "uavplan/paper/planner"):  # its liveliness token goes away with it
            assert time.monotonic() < deadline, "liveliness token still there after the service stopped"
            time.sleep(0.1)
    finally:
        if proc.poll() is None:
            proc.kill()
        if client is not None:
            client.close()


def test_watch_prints_and_records_what_arrives(tmp_path):
    port = free_port()
    station = session_config(listen=[f"tcp/127.0.0.1:{port}"])
    session = zenoh.open(station)
    record = tmp_path / "seen.mcap"
    try:
        proc = subprocess.Popen([sys.executable, "-m", "uavplan.fleet.cli", "watch", "yard", "--connect",
                                 f"tcp/127.0.0.1:{port}", "--record", str(record), "--count", "2", "--timeout", "30"],
                                stdout=subprocess.PIPE, text=True)
        assert wait_for_peers(session, timeout_s=20)
        time.sleep(1.0)  # let the subscriber's declaration reach us
        pub = PlanPublisher(session, "yard")
        for vid, length in (("uav1", 10.5), ("uav2", 12.25)):
            pub.publish_plan(vid, {"vehicle": vid, "certified": True, "t_f_s": 7.0,
                                   "objectives": {"length_m": length}})
        out, _ = proc.communicate(timeout=30)
        pub.close()
    finally:
        session.close()
    assert proc.returncode == 0
    assert "uav1: length 10.50 m, t_f 7.00 s, certified True" in out
    assert "uav2: length 12.25 m" in out
    got = read_archive(record)
    assert set(got.messages) == {"/uavplan/yard/uav1/plan", "/uavplan/yard/uav2/plan"}
