"""Plans over Zenoh with real sessions on 127.0.0.1 (no multicast, no other address)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import threading
import uuid
from pathlib import Path

import jsonschema
import yaml
import zenoh

from uavplan.io.messages import PLAN_SCHEMA, plan_json_schema
from uavplan.io.zenoh_io import PlanPublisher, session_config, wait_for_peers

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_default_session_is_loopback_only_and_quiet():
    conf = session_config()
    # Zenoh's own default listens on every interface and scouts by multicast: ours does neither
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]
    assert json.loads(conf.get_json("connect/endpoints")) == []
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("scouting/gossip/enabled")) is False
    assert json.loads(conf.get_json("mode")) == "peer"
    zenoh.open(conf).close()  # and it opens


def test_late_joiner_gets_the_latest_plan_from_the_queryable():
    port = free_port()
    a = zenoh.open(session_config(listen=[f"tcp/127.0.0.1:{port}"]))
    try:
        pub = PlanPublisher(a, "yard")
        pub.publish_plan("uav1", {"n": 1})
        pub.publish_plan("uav1", {"n": 2})  # the latest wins
        b = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
        try:
            assert wait_for_peers(b)
            replies = [r.ok for r in b.get("uavplan/yard/*/plan", timeout=3.0) if r.ok is not None]
            assert [json.loads(r.payload.to_bytes()) for r in replies] == [{"n": 2}]
            assert str(replies[0].encoding) == f"application/json;{PLAN_SCHEMA}"
        finally:
            b.close()
        pub.close()
    finally:
        a.close()


def test_plan_publishes_every_certified_plan(tmp_path):
    port = free_port()
    ground = zenoh.open(session_config(listen=[f"tcp/127.0.0.1:{port}"]))
    got: list[tuple[str, dict, str]] = []
    done = threading.Event()

    def on_sample(s: zenoh.Sample) -> None:
        got.append((str(s.key_expr), json.loads(s.payload.to_bytes()), str(s.encoding)))
        if str(s.key_expr).endswith("/fleet"):
            done.set()

    sub = ground.declare_subscriber("uavplan/**", on_sample)
    doc = yaml.safe_load((ROOT / "missions" / "site.yaml").read_text())
    doc["outputs"] = {"dir": str(tmp_path / "out"), "zenoh": {"mode": "peer", "listen": [],
                                                                "connect": [f"tcp/127.0.0.1:{port}"]}}
    path = ROOT / "missions" / f".tmp_zenoh_{uuid.uuid4().hex}.yaml"  # beside site.yaml: its meshes resolve
    try:
        path.write_text(yaml.safe_dump(doc))
        env = {**os.environ, "UAVPLAN_CACHE": str(tmp_path / "cache")}
        proc = subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "plan", str(path), "--workers", "2"],
                              capture_output=True, text=True, env=env, timeout=300)
    finally:
        path.unlink(missing_ok=True)
    assert proc.returncode == 0, proc.stderr
    assert done.wait(10.0)
    sub.undeclare()
    ground.close()
    plans = {k: (p, e) for k, p, e in got if k.endswith("/plan")}
    assert set(plans) == {f"uavplan/riverside/{v['id']}/plan" for v in doc["vehicles"]}
    schema = plan_json_schema()
    for key, (payload, enc) in plans.items():
        assert enc == f"application/json;{PLAN_SCHEMA}"
        jsonschema.validate(payload, schema)  # the payload keeps the schema shipped in the package
        assert payload["certified"] is True and payload["vehicle"] == key.split("/")[2]
        assert payload["samples"][0][0] == 0.0
        # the items of the certified mission file, none where it is refused (the payload says why)
        mission_file = payload["exports"]["mission_file"]
        assert bool(payload["mission_items"]) == mission_file["certified"]
        assert mission_file["certified"] or "refused" in mission_file["refused"]
        assert payload["exports"]["setpoints"]["certified"] and payload["exports"]["start_at"].endswith("Z")
        # the predicted aging is the summary's exact increment for this vehicle's airframe
        row = payload["objectives"]
        assert payload["aging"]["predicted_increment"] == row["aging_increment"]["damage"]
        assert payload["aging"]["serial"] == row["serial"] and payload["aging"]["f5"] == row["aging"]
