"""ROS 2 on rmw_zenoh's wire and in rosbag2 files (uavplan.io.ros2), checked against rmw_zenoh's rules as an
independent subscriber reads them (tests/ros2_listener.py), rosbags, mcap_ros2 and the published hashes."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import zenoh
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.interfaces import ConnectionExtRosbag2
from rosbags.rosbag2 import Reader

from tests import ros2_listener as rmw
from tests.net import free_port, wait_until
from uavplan.io import ros2
from uavplan.io.zenoh_io import session_config, wait_for_peers


def _wait(pred, timeout_s: float = 10.0) -> bool:
    return wait_until(pred, timeout_s, 0.02)

@pytest.mark.parametrize("msgtype", [ros2.PATH, ros2.MULTIDOF, ros2.MARKERS, ros2.TF, ros2.SETPOINT, ros2.OFFBOARD])
def test_type_hashes_are_rosbags_and_the_published_ones(msgtype):
    assert ros2.type_hash(msgtype) == rmw.rihs01(msgtype)  # rosbags from the .msg definitions, Jazzy's store
    if msgtype in rmw.PX4_PUBLISHED_HASHES:  # and what rosidl generates for px4_msgs
        assert ros2.type_hash(msgtype) == rmw.PX4_PUBLISHED_HASHES[msgtype]
    assert ros2.type_hash(msgtype, humble=True) == "TypeHashNotSupported"


def test_path_key_is_rmw_zenohs_formula():
    key = ros2.topic_key(0, "/uavplan/riverside/uav1/path", ros2.PATH)
    assert key == rmw.data_key(0, "/uavplan/riverside/uav1/path", ros2.PATH, rmw.rihs01(ros2.PATH))
    assert key.startswith("0/uavplan/riverside/uav1/path/nav_msgs::msg::dds_::Path_/RIHS01_1957a5bb")


def test_qos_strings_parse_with_rmw_zenohs_rules():
    plan, stream = rmw.parse_qos(ros2.PLAN_QOS.keyexpr()), rmw.parse_qos(ros2.STREAM_QOS.keyexpr())
    assert (plan["reliability"], plan["durability"], plan["history"], plan["depth"]) == \
        ("reliable", "transient_local", "keep_last", 1)
    assert (stream["reliability"], stream["durability"], stream["depth"]) == ("reliable", "volatile", 10)
    best = rmw.parse_qos(ros2.Qos(reliable=False, depth=3).keyexpr())
    assert (best["reliability"], best["durability"], best["depth"]) == ("best_effort", "volatile", 3)


def test_setpoints_built_at_once_equal_rosbags_and_mcap_ros2(rng):
    n = 50
    t_us = 1_777_627_800_000_000 + np.arange(n) * 20_000
    p, v, a, yaw = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), rng.uniform(-3, 3, n)
    got = ros2.trajectory_setpoints(t_us, p, v, a, yaw)
    T = ros2.typestore().types[ros2.SETPOINT]
    for k in (0, 17, n - 1):
        ref = ros2.serialize(T(timestamp=int(t_us[k]), position=p[k].astype(np.float32),
                               velocity=v[k].astype(np.float32), acceleration=a[k].astype(np.float32),
                               jerk=np.full(3, np.nan, np.float32), yaw=float(yaw[k]), yawspeed=float("nan")),
                           ros2.SETPOINT)
        assert got[k] == ref  # byte for byte what rosbags serialises
        m = rmw.decode_mcap_ros2(got[k], ros2.SETPOINT)
        assert m.timestamp == t_us[k]
        np.testing.assert_allclose(m.position, p[k], rtol=1e-6)  # float32
        assert np.isnan(m.yawspeed) and np.all(np.isnan(m.jerk))
    modes = ros2.offboard_modes(t_us)
    m = rmw.decode_rosbags(modes[3], ros2.OFFBOARD)
    assert (m.timestamp, m.position, m.velocity, m.acceleration, m.attitude, m.body_rate) == \
        (t_us[3], True, True, True, False, False)


def test_attachment_is_33_bytes_of_rmw_zenohs_layout():
    gid = bytes(range(16))
    raw = ros2.attachment(7, 1_234_567_890_123, gid)
    assert len(raw) == 33 and raw[16] == 0x10 and raw[17:] == gid
    assert int.from_bytes(raw[:8], "little") == 7 and int.from_bytes(raw[8:16], "little") == 1_234_567_890_123
    with pytest.raises(ValueError, match="sequence must be >= 1"):
        ros2.attachment(0, 1, gid)


@pytest.mark.parametrize("humble", [False, True])
def test_a_node_is_seen_and_heard_as_rmw_zenoh_sees_it(humble):
    port = free_port()
    pub_s = zenoh.open(session_config(listen=[f"tcp/127.0.0.1:{port}"]))
    sub_s = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
    try:
        assert wait_for_peers(sub_s)
        listener = rmw.Listener(sub_s, domain_id=7)
        h = "TypeHashNotSupported" if humble else rmw.rihs01(ros2.PATH)
        early = listener.subscribe("/uavplan/yard/uav1/path", ros2.PATH, h, transient_local=True)
        node = ros2.Ros2Node(pub_s, name="planner", namespace="/uavplan/yard", domain_id=7, humble=humble)
        pub = node.publisher("uav1/path", ros2.PATH, ros2.PLAN_QOS)
        assert pub.matched(timeout_s=5.0)  # samples put before the route is up reach only the cache (depth 1)
        t = np.array([10**18, 10**18 + 10**8])
        for k in range(2):  # transient-local, depth 1: a late joiner gets only the second
            pub.publish(ros2.path_message(10**18, "map", t, np.full((2, 3), float(k)), np.zeros(2)))
        assert _wait(lambda: len(listener.samples[early]) == 2)
        late_s = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
        try:
            assert wait_for_peers(late_s)
            late = rmw.Listener(late_s, domain_id=7)
            key = late.subscribe("/uavplan/yard/uav1/path", ros2.PATH, h, transient_local=True)
            assert _wait(lambda: len(late.samples[key]) == 1)
            got = late.samples[key][0]
            assert got.sequence == 2 and rmw.decode_rosbags(got.payload, ros2.PATH).poses[0].pose.position.x == 1.0
            late.close()
        finally:
            late_s.close()
        assert _wait(lambda: {t.kind for t in listener.tokens.values()} == {"NN", "MP"})
        nn = next(t for t in listener.tokens.values() if t.kind == "NN")
        mp = listener.publisher_token("/uavplan/yard/uav1/path")
        assert (nn.namespace, nn.node, nn.enclave, nn.zid, nn.nid, nn.eid) == \
            ("/uavplan/yard", "planner", "/", str(pub_s.zid()), "0", "0")
        assert (mp.nid, mp.eid, mp.type_name, mp.type_hash) == ("0", "1", "nav_msgs::msg::dds_::Path_", h)
        assert mp.qos is not None and (mp.qos["durability"], mp.qos["depth"]) == ("transient_local", 1)
        first = listener.samples[early]
        assert [s.sequence for s in first] == [1, 2] and all(s.gid == mp.gid for s in first)
        assert abs(first[0].source_ns - time.time_ns()) < 60e9 and listener.dropped == []
        listener.close()
        node.close()
    finally:
        sub_s.close()
        pub_s.close()


def test_a_payload_that_is_not_cdr_is_never_published():
    s = zenoh.open(session_config(listen=[]))
    try:
        node = ros2.Ros2Node(s, name="n", namespace="/")
        pub = node.publisher("/x", ros2.OFFBOARD, ros2.STREAM_QOS)
        with pytest.raises(ValueError, match="little-endian CDR"):
            pub.publish(b"\x00\x00\x00\x00" + bytes(15))
        assert pub.sequence == 0
        node.close()
    finally:
        s.close()


def test_bag_reads_back_with_rosbags_and_mcap_in_time_order(tmp_path: Path):
    t1 = 1_777_627_800_000_000_000 + np.arange(5) * 100_000_000
    t2 = t1[:3] + 50_000_000
    us = t1 // 1000
    topics = [ros2.BagTopic("/fmu/in/trajectory_setpoint", ros2.SETPOINT, ros2.STREAM_QOS, t1,
                            ros2.trajectory_setpoints(us, np.ones((5, 3)), np.zeros((5, 3)), np.zeros((5, 3)),
                                                      np.zeros(5))),
              ros2.BagTopic("/tf", ros2.TF, ros2.Qos(depth=100), t2,
                            ros2.tf_messages(t2, "map", "uav1", np.zeros((3, 3)), np.zeros(3)))]
    rec = ros2.write_bag(tmp_path / "bag", topics)
    assert rec["messages"] == 8 and sorted(rec["files"]) == ["bag.mcap", "metadata.yaml"]
    with Reader(tmp_path / "bag") as reader:
        stamps = [(c.topic, ts) for c, ts, _ in reader.messages()]
        qos = {c.topic: c.ext.offered_qos_profiles[0] for c in reader.connections
               if isinstance(c.ext, ConnectionExtRosbag2)}
        digests = {c.topic: c.digest for c in reader.connections}
    assert sorted(ts for _, ts in stamps) == sorted([*t1.tolist(), *t2.tolist()])
    assert qos["/tf"].depth == 100 and digests["/fmu/in/trajectory_setpoint"] == rmw.PX4_PUBLISHED_HASHES[ros2.SETPOINT]
    with open(tmp_path / "bag" / "bag.mcap", "rb") as fh:
        msgs = list(make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    times = [m.log_time for _, _, m, _ in msgs]
    assert times == sorted(times) and len(msgs) == 8  # written in time order
    sp = [d for s, c, m, d in msgs if c.topic == "/fmu/in/trajectory_setpoint"]
    assert [d.timestamp for d in sp] == us.tolist()
