"""The live Foxglove view with a real WebSocket client on 127.0.0.1 speaking the Foxglove WebSocket protocol
(subprotocol ``foxglove.sdk.v1``): advertise, subscribe, binary message data."""

from __future__ import annotations

import json
import struct
import time

import jsonschema
import numpy as np
from websockets.sync.client import connect

from uavplan.io.foxglove_live import LiveView
from uavplan.obstacles import Box

OP_MESSAGE_DATA = 0x01


def _plan(vid: str, y_m: float) -> dict:
    t = np.arange(0.0, 4.01, 0.1)
    samples = [[float(tk), float(tk), y_m, 5.0, 0.0] for tk in t]  # 1 m/s east along y = y_m, z = 5 m
    return {"vehicle": vid, "certified": True, "t_f_s": 4.0, "samples": samples,
            "objectives": {"min_clearance_m": 1.25, "nearest_obstacle": "shed", "aging": 0.5},
            "exports": {"start_at": "2000-01-01T00:00:00Z"}}  # long past: every vehicle at its goal


def test_a_foxglove_client_receives_scene_trajectories_poses_and_margins_that_validate():
    view = LiveView(port=0, obstacles=[Box("shed", (0.0, 10.0, 1.0), (2.0, 2.0, 2.0), 0.0)],
                    static_period_s=0.2, pose_period_s=0.05)
    try:
        view.add_plan(_plan("uav1", 0.0))
        view.add_plan(_plan("uav2", 3.0))
        with connect(f"ws://127.0.0.1:{view.port}", subprotocols=["foxglove.sdk.v1"], open_timeout=5) as ws:
            channels: dict[int, dict] = {}
            end = time.monotonic() + 5
            while len({c["topic"] for c in channels.values()}) < 6 and time.monotonic() < end:
                msg = ws.recv(timeout=2)
                if isinstance(msg, str) and json.loads(msg)["op"] == "advertise":
                    channels.update({c["id"]: c for c in json.loads(msg)["channels"]})
            topics = {c["topic"]: c for c in channels.values()}
            assert set(topics) == {"/scene", "/tf", "/uav1/trajectory", "/uav2/trajectory", "/uav1/margins",
                                   "/uav2/margins"}
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": k, "channelId": c["id"]} for k, c in enumerate(channels.values())]}))
            by_sub = {k: c for k, c in enumerate(channels.values())}
            got: dict[str, dict] = {}
            end = time.monotonic() + 30  # ends as soon as every topic has a message (a loaded machine is slow)
            while len(got) < len(topics) and time.monotonic() < end:
                msg = ws.recv(timeout=2)
                if isinstance(msg, bytes) and msg[0] == OP_MESSAGE_DATA:
                    sub_id, _t_ns = struct.unpack_from("<IQ", msg, 1)
                    c = by_sub[sub_id]
                    data = json.loads(msg[13:])
                    jsonschema.validate(data, json.loads(c["schema"]))  # the advertised schema holds
                    got.setdefault(c["topic"], data)
        assert set(got) == set(topics)
        assert {c["schemaName"] for c in channels.values()} == {
            "foxglove.SceneUpdate", "foxglove.FrameTransform", "foxglove.PosesInFrame", "uavplan.PlanMargins"}
        ids = {e["id"] for e in got["/scene"]["entities"]}
        assert ids == {"shed", "path/uav1", "path/uav2"}
        poses = got["/uav2/trajectory"]["poses"]
        assert len(poses) == 41 and poses[-1]["position"] == {"x": 4.0, "y": 3.0, "z": 5.0}
        tf = got["/tf"]  # after the plan's end: the goal pose
        assert tf["child_frame_id"] in {"uav1", "uav2"} and tf["translation"]["x"] == 4.0
        assert got["/uav1/margins"]["min_clearance_m"] == 1.25
    finally:
        view.close()


def test_the_shipped_layout_is_the_live_views_for_the_bundled_site():
    from pathlib import Path

    import yaml

    from uavplan.io.foxglove_live import layout

    root = Path(__file__).resolve().parents[2]
    vehicles = [v["id"] for v in yaml.safe_load((root / "missions" / "site.yaml").read_text())["vehicles"]]
    shipped = json.loads((root / "io" / "layouts" / "uavplan-live.json").read_text())
    assert shipped == json.loads(layout(vehicles))
    three_d = shipped["content"]["items"][0]["content"]
    assert set(three_d["config"]["topics"]) == {"/scene"} | {f"/{v}/trajectory" for v in vehicles}
