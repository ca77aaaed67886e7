"""missions/site.yaml for ROS 2 users, planned once: every vehicle's plan on rmw_zenoh's keys (an early and a late
subscriber written from rmw_zenoh's rules, tests/ros2_listener.py), its PX4 offboard stream from the certified
.tlog, and the run's rosbag2 bag read back by rosbags and by mcap's ROS 2 decoder. Real Zenoh sessions on
127.0.0.1, free ports."""

from __future__ import annotations

import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from pymavlink import mavutil
from rosbags.interfaces import ConnectionExtRosbag2
from rosbags.rosbag2 import Reader

from tests import ros2_listener as rmw
from tests.net import free_port as _free_port
from tests.net import wait_until
from uavplan.fleet.mission import load_mission
from uavplan.fleet.outputs import OUTPUTS, Rosbag2Bag
from uavplan.fleet.pipeline import plan_and_deliver
from uavplan.fleet.ros2 import Ros2Plans, Ros2Settings, px4_streams, run_summary, stream_px4
from uavplan.io.zenoh_io import PlanPublisher, session_config, wait_for_peers

pytestmark = pytest.mark.e2e
ROOT = Path(__file__).resolve().parents[2]
SITE = "riverside"
START = datetime(2030, 1, 1, tzinfo=UTC)
T0_NS = int(START.timestamp()) * 1_000_000_000
DOMAIN = 3
PATH, TRAJ = "nav_msgs/msg/Path", "trajectory_msgs/msg/MultiDOFJointTrajectory"
SP, MODE = "px4_msgs/msg/TrajectorySetpoint", "px4_msgs/msg/OffboardControlMode"
TIME_SCALE = 20.0


def _wait(pred, timeout_s: float = 30.0) -> bool:
    return wait_until(pred, timeout_s, 0.05)


def _px4_prefix(system_id: int) -> str:  # PX4's multi-vehicle rule: instance = MAV_SYS_ID - 1
    return "" if system_id == 1 else f"/px4_{system_id - 1}"


def _tlog(path: Path) -> tuple[list[int], np.ndarray]:
    """Record times (us) and NED positions of a .tlog's SET_POSITION_TARGET_LOCAL_NED, read with pymavlink."""
    conn = mavutil.mavlink_connection(str(path))
    t, p = [], []
    while (m := conn.recv_match(type="SET_POSITION_TARGET_LOCAL_NED")) is not None:
        t.append(int(round(m._timestamp * 1e6)))
        p.append((m.x, m.y, m.z))
    conn.close()
    return t, np.asarray(p)


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> Any:
    tmp = tmp_path_factory.mktemp("ros2")
    port = _free_port()
    host = zenoh.open(session_config(listen=[f"tcp/127.0.0.1:{port}"]))
    early_s = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
    late_s = None
    try:
        assert wait_for_peers(early_s)
        mission = load_mission(ROOT / "missions" / "site.yaml")
        vehicles = [v.id for v in mission.vehicles]
        ids = mission.system_ids()
        early = rmw.Listener(early_s, domain_id=DOMAIN)
        keys: dict[str, dict[str, str]] = {}
        for vid in vehicles:
            pre = _px4_prefix(ids[vid])
            keys[vid] = {
                "path": early.subscribe(f"/uavplan/{SITE}/{vid}/path", PATH, rmw.rihs01(PATH), transient_local=True),
                "trajectory": early.subscribe(f"/uavplan/{SITE}/{vid}/trajectory", TRAJ, rmw.rihs01(TRAJ),
                                              transient_local=True),
                "setpoint": early.subscribe(f"{pre}/fmu/in/trajectory_setpoint", SP, rmw.PX4_PUBLISHED_HASHES[SP],
                                            transient_local=False),
                "mode": early.subscribe(f"{pre}/fmu/in/offboard_control_mode", MODE, rmw.PX4_PUBLISHED_HASHES[MODE],
                                        transient_local=False)}
        settings = Ros2Settings(domain_id=DOMAIN)
        pub = PlanPublisher(host, SITE, match_wait_s=0.1)
        ros = Ros2Plans(host, SITE, settings)
        out = tmp / "out"
        outputs = tuple(Rosbag2Bag(enabled=True) if o.name == "rosbag2" else o for o in OUTPUTS)
        outcome = plan_and_deliver(mission, workers=2, out_dir=out, publisher=pub, ros2=ros, start_at=START,
                                   outputs=outputs)
        assert outcome.summary.success
        assert _wait(lambda: all(len(early.samples[keys[v][k]]) == 1 for v in vehicles
                                 for k in ("path", "trajectory")))
        plan_tokens = {t.topic: t for t in early.tokens.values() if t.kind == "MP"}
        # a late joiner: subscribes after the plans went out
        late_s = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
        assert wait_for_peers(late_s)
        late = rmw.Listener(late_s, domain_id=DOMAIN)
        late_keys = {v: [late.subscribe(f"/uavplan/{SITE}/{v}/path", PATH, rmw.rihs01(PATH), transient_local=True),
                         late.subscribe(f"/uavplan/{SITE}/{v}/trajectory", TRAJ, rmw.rihs01(TRAJ),
                                        transient_local=True)] for v in vehicles}
        assert _wait(lambda: all(len(late.samples[k]) == 1 for v in vehicles for k in late_keys[v]))
        # the PX4 offboard streams of the certified .tlog files, 20 times faster than real time
        streams = px4_streams(out, run_summary(out))
        t_stream = time.perf_counter()
        report = stream_px4(host, streams, settings, time_scale=TIME_SCALE)
        t_stream = time.perf_counter() - t_stream
        total = {v: len(s.times_us) for v, s in zip(vehicles, streams, strict=True)}
        _wait(lambda: all(len(early.samples[keys[v]["setpoint"]]) == total[v] for v in vehicles), 20.0)
        with early.lock:
            px4_tokens = {t.topic: t for t in early.seen.values() if t.kind == "MP" and "fmu" in (t.topic or "")}
        yield {"mission": mission, "outcome": outcome, "out": out, "early": early, "late": late, "keys": keys,
               "late_keys": late_keys, "plan_tokens": plan_tokens, "px4_tokens": px4_tokens, "report": report,
               "ids": ids, "vehicles": vehicles, "host": host, "stream_s": t_stream}
        late.close()
        early.close()
        ros.close()
        pub.close()
    finally:
        if late_s is not None:
            late_s.close()
        early_s.close()
        host.close()


def _check_plan(flown: Any, vid: str, path_payload: bytes, traj_payload: bytes) -> None:
    """Both decoders read the plan the run certified: poses and stamps on the mission clock, ENU in 'map'."""
    traj = flown["outcome"].run.result.plans[vid].trajectory
    for decode in (rmw.decode_rosbags, rmw.decode_mcap_ros2):
        path = decode(path_payload, PATH)
        assert path.header.frame_id == "map"
        assert path.header.stamp.sec * 10**9 + path.header.stamp.nanosec == T0_NS
        stamps = np.array([p.header.stamp.sec * 10**9 + p.header.stamp.nanosec for p in path.poses])
        t = (stamps - T0_NS) / 1e9
        assert t[0] == 0.0 and t[-1] == pytest.approx(traj.t_f, abs=0.1)
        xyz = np.array([[p.pose.position.x, p.pose.position.y, p.pose.position.z] for p in path.poses])
        np.testing.assert_allclose(xyz, traj.positions(t), atol=1e-9)  # float64 in CDR
        mdj = decode(traj_payload, TRAJ)
        assert list(mdj.joint_names) == [vid] and len(mdj.points) == len(path.poses)
        k = len(mdj.points) // 2
        pt = mdj.points[k]
        tk = pt.time_from_start.sec + pt.time_from_start.nanosec * 1e-9
        d = traj.derivatives([tk])
        v = pt.velocities[0].linear
        a = pt.accelerations[0].linear
        np.testing.assert_allclose([v.x, v.y, v.z], d[1, 0, :3], atol=1e-9)
        np.testing.assert_allclose([a.x, a.y, a.z], d[2, 0, :3], atol=1e-9)


def test_every_vehicles_plan_arrives_on_rmw_zenohs_keys_with_valid_attachments(flown):
    early, keys = flown["early"], flown["keys"]
    assert early.dropped == []  # every sample carried a 33-byte attachment
    nodes = [t for t in early.tokens.values() if t.kind == "NN"]
    assert {(t.namespace, t.node) for t in nodes} >= {(f"/uavplan/{SITE}", "planner")}
    for vid in flown["vehicles"]:
        (p,), (tr,) = early.samples[keys[vid]["path"]], early.samples[keys[vid]["trajectory"]]
        _check_plan(flown, vid, p.payload, tr.payload)
        for got, topic, kind in ((p, "path", PATH), (tr, "trajectory", TRAJ)):
            token = flown["plan_tokens"][f"/uavplan/{SITE}/{vid}/{topic}"]
            assert got.gid == token.gid and got.sequence == 1  # the GID of the publisher's own token
            assert (token.type_hash, token.qos["durability"], token.qos["depth"]) == \
                (rmw.rihs01(kind), "transient_local", 1)
            assert token.node == "planner" and token.namespace == f"/uavplan/{SITE}"


def test_a_late_joiner_gets_every_vehicles_latest_plan(flown):
    late = flown["late"]
    for vid in flown["vehicles"]:
        path_key, traj_key = flown["late_keys"][vid]
        (p,), (tr,) = late.samples[path_key], late.samples[traj_key]
        _check_plan(flown, vid, p.payload, tr.payload)
        assert p.payload == flown["early"].samples[flown["keys"][vid]["path"]][0].payload
    assert late.dropped == []


def test_every_vehicles_px4_offboard_stream_is_its_certified_tlog(flown):
    early, keys, out = flown["early"], flown["keys"], flown["out"]
    summary = flown["outcome"].to_json()
    for vid in flown["vehicles"]:
        t_us, ned = _tlog(out / f"{vid}.tlog")
        sps, modes = early.samples[keys[vid]["setpoint"]], early.samples[keys[vid]["mode"]]
        assert len(t_us) == summary["exports"][vid]["setpoints"]
        assert len(sps) == len(t_us) and len(modes) == len(t_us), f"{vid}: {len(sps)} of {len(t_us)} setpoints"
        assert [s.sequence for s in sps] == list(range(1, len(t_us) + 1))
        prefix = _px4_prefix(flown["ids"][vid])
        token = flown["px4_tokens"][f"{prefix}/fmu/in/trajectory_setpoint"]
        assert all(s.gid == token.gid for s in sps)
        assert token.type_hash == rmw.PX4_PUBLISHED_HASHES[SP]
        for decode in (rmw.decode_rosbags, rmw.decode_mcap_ros2):
            for k in (0, len(t_us) // 2, len(t_us) - 1):
                m = decode(sps[k].payload, SP)
                assert m.timestamp == t_us[k]  # us, the .tlog's record time on the mission clock
                np.testing.assert_allclose(np.asarray(m.position, float), ned[k], rtol=0, atol=1e-6)
                mode = decode(modes[k].payload, MODE)
                assert (mode.timestamp, mode.position, mode.velocity, mode.attitude) == (t_us[k], True, True, False)
    rep = flown["report"]
    assert rep["matched"] == len(flown["vehicles"])


def test_the_bag_holds_the_runs_messages_at_the_runs_times(flown):
    out, summary = flown["out"], flown["outcome"].to_json()
    run = flown["outcome"].run
    with Reader(out / "bag") as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
        digests = {c.topic: c.digest for c in reader.connections}
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections
               if isinstance(c.ext, ConnectionExtRosbag2)}
        first: dict[str, int] = {}
        last: dict[str, int] = {}
        for c, ts, _ in reader.messages():
            first.setdefault(c.topic, ts)
            last[c.topic] = ts
    with open(out / "bag" / "bag.mcap", "rb") as fh:
        decoded: dict[str, list[Any]] = {}
        for _, channel, message, msg in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            decoded.setdefault(channel.topic, []).append((message.log_time, msg))
    tf = 0
    for vid in flown["vehicles"]:
        t_us, _ = _tlog(out / f"{vid}.tlog")
        sp = f"{_px4_prefix(flown['ids'][vid])}/fmu/in/trajectory_setpoint"
        mode = sp.replace("trajectory_setpoint", "offboard_control_mode")
        assert counts[sp] == counts[mode] == len(t_us) == summary["exports"][vid]["setpoints"]
        assert (first[sp], last[sp]) == (t_us[0] * 1000, t_us[-1] * 1000)  # ns, the .tlog's record times
        assert [m.timestamp for _, m in decoded[sp]] == t_us and types[sp] == SP
        assert digests[sp] == rmw.PX4_PUBLISHED_HASHES[SP] and digests[mode] == rmw.PX4_PUBLISHED_HASHES[MODE]
        for topic in ("path", "trajectory"):
            name = f"/uavplan/{SITE}/{vid}/{topic}"
            assert counts[name] == 1 and first[name] == t_us[0] * 1000  # before its stream's first setpoint
            assert qos[name].durability.name == "TRANSIENT_LOCAL" and qos[name].depth == 1
        path_bytes = flown["early"].samples[flown["keys"][vid]["path"]][0].payload
        (_, bag_path), = decoded[f"/uavplan/{SITE}/{vid}/path"]
        assert len(bag_path.poses) == len(rmw.decode_rosbags(path_bytes, PATH).poses)
        traj = run.result.plans[vid].trajectory
        tf += len(np.arange(0.0, traj.t_f + 1e-9, 0.1))
    assert counts["/tf"] == tf and counts[f"/uavplan/{SITE}/scene"] == 1
    markers = decoded[f"/uavplan/{SITE}/scene"][0][1].markers
    assert {m.text for m in markers} == {o.name for o in flown["mission"].obstacles}
    assert sum(counts.values()) == summary["rosbag2"]["messages"]
    times = [t for v in decoded.values() for t, _ in v]
    assert min(times) == min(first.values()) and max(times) == max(last.values())
