"""Plans over Zenoh with real sessions on 127.0.0.1 (no multicast, no other address)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import jsonschema
import pytest
import yaml
import zenoh
import zenoh.ext as zx

from tests.net import free_port, wait_until
from uavplan.io.messages import PLAN_SCHEMA, plan_json_schema
from uavplan.io.zenoh_io import PlanPublisher, open_rendezvous, request_key, session_config, wait_for_peers

ROOT = Path(__file__).resolve().parents[2]


def _wait(pred, timeout_s: float = 5.0) -> bool:
    return wait_until(pred, timeout_s, 0.02)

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


def test_advanced_subscriber_with_history_gets_the_latest_plan_of_every_vehicle():
    port = free_port()
    a = zenoh.open(session_config(listen=[f"tcp/127.0.0.1:{port}"]))
    b = None
    try:
        pub = PlanPublisher(a, "yard", match_wait_s=0.1)
        pub.publish_plan("uav1", {"n": 1})
        pub.publish_plan("uav1", {"n": 2})
        pub.publish_plan("uav2", {"n": 3})
        assert (pub.sent, pub.matched) == (3, 0)  # nobody was there
        b = zenoh.open(session_config(mode="client", listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
        got: dict[str, tuple[dict, zenoh.Timestamp | None]] = {}
        sub = zx.declare_advanced_subscriber(
            b, "uavplan/yard/*/plan", lambda s: got.__setitem__(str(s.key_expr), (json.loads(s.payload.to_bytes()),
                                                                                    s.timestamp)),
            history=zx.HistoryConfig(detect_late_publishers=True))
        assert _wait(lambda: len(got) == 2)
        assert {k: v[0] for k, v in got.items()} == {"uavplan/yard/uav1/plan": {"n": 2},
                                                     "uavplan/yard/uav2/plan": {"n": 3}}
        assert all(ts is not None for _, ts in got.values())  # samples carry the publisher's timestamp
        # live samples follow the history; a matching subscriber is now reported
        assert pub.publish_plan("uav2", {"n": 4})
        assert _wait(lambda: got["uavplan/yard/uav2/plan"][0] == {"n": 4})
        assert (pub.sent, pub.matched) == (4, 1)
        sub.undeclare()
        pub.close()
    finally:
        if b is not None:
            b.close()
        a.close()


def test_rendezvous_hosted_once_joined_by_the_others_and_routes_between_clients():
    port, absent = free_port(), free_port()
    rv, router = f"tcp/127.0.0.1:{port}", f"tcp/127.0.0.1:{absent}"
    host, how = open_rendezvous(host=True, rendezvous=rv, router=router)
    sessions = [host]
    try:
        assert how == f"hosting the rendezvous on {rv}"
        second, how2 = open_rendezvous(host=True, rendezvous=rv, router=router)  # a second watch: joins
        sessions.append(second)
        assert how2.startswith(f"joined {rv}")
        got: list[str] = []
        second.declare_subscriber("uavplan/**", lambda s: got.append(str(s.key_expr)))
        planner, how3 = open_rendezvous(host=False, rendezvous=rv, router=router)
        sessions.append(planner)
        assert how3.startswith(f"joined {rv}")
        pub = PlanPublisher(planner, "yard")
        assert pub.publish_plan("uav1", {"n": 1})  # a client reaches a client through the hosted router
        assert _wait(lambda: got == ["uavplan/yard/uav1/plan"])
        pub.close()
    finally:
        for s in reversed(sessions):
            s.close()
    alone, how4 = open_rendezvous(host=False, rendezvous=rv, router=router)
    try:
        assert how4.startswith("no uavplan rendezvous")
        pub = PlanPublisher(alone, "yard", match_wait_s=0.2)
        assert not pub.publish_plan("uav1", {"n": 1}) and pub.matched == 0
        pub.close()
    finally:
        alone.close()


def test_wildcard_get_over_a_site_never_reaches_the_request_queryable():
    port = free_port()
    a = zenoh.open(session_config(listen=[f"tcp/127.0.0.1:{port}"]))
    b = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
    try:
        asked: list[str] = []
        q = a.declare_queryable(request_key("yard"), lambda query: (asked.append(str(query.key_expr)),
                                                                    query.reply_err(b'{"error": "x"}')))
        pub = PlanPublisher(a, "yard", match_wait_s=0.05)
        pub.publish_plan("uav1", {"n": 1})
        assert wait_for_peers(b)
        replies = list(b.get("uavplan/yard/**", timeout=3.0))
        assert [str(r.ok.key_expr) for r in replies if r.ok is not None] == ["uavplan/yard/uav1/plan"]
        assert all(r.err is None for r in replies) and asked == []
        # the request key itself is still reachable
        direct = list(b.get(request_key("yard"), timeout=3.0))
        assert len(direct) == 1 and direct[0].err is not None and asked == [request_key("yard")]
        q.undeclare()
        pub.close()
    finally:
        b.close()
        a.close()


@pytest.mark.e2e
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
    for ob in doc["obstacles"]:  # the bundled meshes, by absolute path: the test writes only into its own folder
        if "mesh" in ob:
            ob["mesh"]["file"] = str(ROOT / "missions" / ob["mesh"]["file"])
    path = tmp_path / "site.yaml"
    path.write_text(yaml.safe_dump(doc))
    env = {**os.environ, "UAVPLAN_CACHE": str(tmp_path / "cache")}
    proc = subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "plan", str(path), "--workers", "2"],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert done.wait(10.0)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    # every plan had a subscriber (ours, on uavplan/**): the count says so, and the console too
    assert summary["published"] == 5 and summary["publication"]["sent"] == 5
    assert "published 5 plans on uavplan/riverside/<vehicle>/plan, 5 to a matching subscriber" in proc.stderr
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


def test_a_serves_store_keeps_a_one_shot_publishers_plans_after_it_exits():
    rv = f"tcp/127.0.0.1:{free_port()}"
    host, _ = open_rendezvous(host=True, rendezvous=rv, router=None)  # as serve hosts it
    try:
        store = PlanPublisher(host, "yard", store=True)
        one_shot, _ = open_rendezvous(host=False, rendezvous=rv, router=None)  # as plan joins it
        pub = PlanPublisher(one_shot, "yard")
        assert pub.publish_plan("uav1", {"n": 1})  # the store is a matching subscriber
        pub.publish_fleet({"site": "yard"})
        pub.close()
        one_shot.close()  # the publisher and its cache are gone
        late, _ = open_rendezvous(host=False, rendezvous=rv, router=None)
        try:
            assert _wait(lambda: len(list(late.get("uavplan/yard/**", timeout=1.0))) == 2)
            replies = {str(r.ok.key_expr): json.loads(r.ok.payload.to_bytes())
                       for r in late.get("uavplan/yard/**", timeout=2.0) if r.ok is not None}
            assert replies == {"uavplan/yard/uav1/plan": {"n": 1}, "uavplan/yard/fleet": {"site": "yard"}}
        finally:
            late.close()
        store.close()
    finally:
        host.close()
