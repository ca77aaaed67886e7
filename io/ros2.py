"""ROS 2 without a ROS installation: messages in CDR (``rosbags``), their RIHS01 type hashes, rmw_zenoh's wire
(data keys, liveliness tokens, QoS strings, the per-sample attachment) and rosbag2 bags in MCAP storage.

rmw_zenoh's rules (ros2/rmw_zenoh ``liveliness_utils.cpp``, ``rmw_publisher_data.cpp``,
``attachment_helpers.cpp``, ``qos.cpp``), as this module writes them:

- data on ``<domain>/<topic without its outer slashes>/<pkg>::msg::dds_::<Name>_/<type hash>``, the type hash
  ``RIHS01_<64 hex>`` (Humble: ``TypeHashNotSupported``);
- a liveliness token per node, ``@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<namespace>/<node>``, and per
  publisher, ``@ros2_lv/<domain>/<zid>/<nid>/<id>/MP/<enclave>/<namespace>/<node>/<topic>/<type>/<hash>/<qos>``,
  every ``/`` inside a part written as ``%`` (the root namespace and enclave ``/`` are ``%``);
- the QoS part ``<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:<liveliness>,
  <lease s>,<ns>`` with rmw's enum values; here reliability, durability, history and depth are always written
  (rmw_zenoh writes only those that differ from its defaults and reads either), durations left at infinite;
- on every sample a 33-byte attachment: int64 sequence number from 1, int64 source time (ns since the epoch),
  the byte 0x10 and the 16-byte publisher GID (zenoh-ext's serialisation), the GID being XXH3-128 of the
  publisher's token (low 64 bits first, little-endian); a sample without it is dropped by rmw_zenoh;
- payloads in little-endian CDR with the 4-byte encapsulation header ``00 01 00 00``;
- transient-local publishers keep their last ``depth`` samples in zenoh-ext's advanced publisher cache (with
  publisher detection and, when reliable, sporadic heartbeats every 0.5 s), so a late subscriber gets them.

Frames are the caller's: plans are ENU (``frame_id`` as given), PX4's messages NED with microsecond stamps.
"""

from __future__ import annotations

import functools
import math
import struct
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    import zenoh
    from rosbags.typesys.store import Typestore

    from uavplan.obstacles import Obstacle

Array = NDArray[np.float64]

ADMIN_SPACE = "@ros2_lv"
HUMBLE_TYPE_HASH = "TypeHashNotSupported"
CDR_LE = b"\x00\x01\x00\x00"
"""The CDR encapsulation header of a little-endian plain-CDR payload."""
GID_BYTES = 16
ATTACHMENT = struct.Struct(f"<qqB{GID_BYTES}s")
"""rmw_zenoh's attachment: sequence number, source time (ns), GID length (zenoh-ext's varint, one byte), GID."""
HEARTBEAT_S = 0.5
"""Sporadic heartbeat period of a reliable transient-local publisher (rmw_zenoh's 500 ms)."""
MAX_DOMAIN_ID = 232
"""The largest ROS domain id (DDS derives UDP ports from it; rmw_zenoh keeps the same range of use)."""

PX4_MSGS = {
    # px4_msgs (PX4/px4_msgs, msg/*.msg): the fields, order and types PX4 exchanges with ROS 2
    "px4_msgs/msg/TrajectorySetpoint": """uint32 MESSAGE_VERSION = 0
uint64 timestamp
float32[3] position
float32[3] velocity
float32[3] acceleration
float32[3] jerk
float32 yaw
float32 yawspeed
""",
    "px4_msgs/msg/OffboardControlMode": """uint64 timestamp
bool position
bool velocity
bool acceleration
bool attitude
bool body_rate
bool thrust_and_torque
bool direct_actuator
""",
}
PATH, MULTIDOF, MARKERS, TF = ("nav_msgs/msg/Path", "trajectory_msgs/msg/MultiDOFJointTrajectory",
                               "visualization_msgs/msg/MarkerArray", "tf2_msgs/msg/TFMessage")
SETPOINT, OFFBOARD = "px4_msgs/msg/TrajectorySetpoint", "px4_msgs/msg/OffboardControlMode"


@functools.cache
def typestore() -> Typestore:
    """The message definitions: ROS 2 Kilted's standard messages (the same definitions, and hashes, for the
    types used here as in Humble and Jazzy) and PX4's TrajectorySetpoint and OffboardControlMode."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_KILTED)
    for name, text in PX4_MSGS.items():
        store.register(get_types_from_msg(text, name))
    return store


def type_hash(msgtype: str, *, humble: bool = False) -> str:
    """RIHS01 hash of a message type (``pkg/msg/Name``), or Humble's placeholder."""
    return HUMBLE_TYPE_HASH if humble else typestore().hash_rihs01(msgtype)


def dds_type(msgtype: str) -> str:
    """``nav_msgs/msg/Path`` -> ``nav_msgs::msg::dds_::Path_`` (the type name rmw_zenoh's keys carry)."""
    pkg, kind, name = msgtype.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def topic_key(domain_id: int, topic: str, msgtype: str, *, humble: bool = False) -> str:
    """The Zenoh key of a ROS 2 topic's data."""
    return f"{domain_id}/{topic.strip('/')}/{dds_type(msgtype)}/{type_hash(msgtype, humble=humble)}"


def mangle(name: str) -> str:
    """A name as one part of a liveliness token: ``/`` written as ``%`` (so ``/`` alone is ``%``)."""
    return name.replace("/", "%") or "%"


@dataclass(frozen=True)
class Qos:
    """A KEEP_LAST QoS profile: reliable or best effort, transient-local or volatile, ``depth`` samples."""

    reliable: bool = True
    transient_local: bool = False
    depth: int = 10

    def __post_init__(self) -> None:
        if not 1 <= self.depth <= 10_000:
            raise ValueError(f"QoS depth must be in [1, 10000], got {self.depth}")

    def keyexpr(self) -> str:
        """The QoS part of a liveliness token (rmw enums: RELIABLE 1, BEST_EFFORT 2; TRANSIENT_LOCAL 1,
        VOLATILE 2; KEEP_LAST 1)."""
        return f"{1 if self.reliable else 2}:{1 if self.transient_local else 2}:1,{self.depth}:,:,:,,"

    def rosbags(self) -> Any:
        """The profile as rosbags writes it into a bag's ``offered_qos_profiles``."""
        from rosbags.interfaces import Qos as BagQos
        from rosbags.interfaces import QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

        infinite = QosTime(sec=9223372036, nsec=854775807)  # RMW_DURATION_INFINITE
        return BagQos(history=QosHistory.KEEP_LAST, depth=self.depth,
                      reliability=QosReliability.RELIABLE if self.reliable else QosReliability.BEST_EFFORT,
                      durability=QosDurability.TRANSIENT_LOCAL if self.transient_local else QosDurability.VOLATILE,
                      deadline=infinite, lifespan=infinite, liveliness=QosLiveliness.AUTOMATIC,
                      liveliness_lease_duration=infinite, avoid_ros_namespace_conventions=False)


PLAN_QOS = Qos(reliable=True, transient_local=True, depth=1)
"""Plans: the latest per topic for late joiners (``ros2 topic echo --qos-durability transient_local``)."""
STREAM_QOS = Qos(reliable=True, transient_local=False, depth=10)
"""Setpoint streams to PX4 and transforms (PX4's ROS 2 examples: the default profile, depth 10)."""


def node_token(domain_id: int, zid: str, nid: int, namespace: str, node: str, enclave: str = "/") -> str:
    return f"{ADMIN_SPACE}/{domain_id}/{zid}/{nid}/{nid}/NN/{mangle(enclave)}/{mangle(namespace)}/{mangle(node)}"


def publisher_token(domain_id: int, zid: str, nid: int, eid: int, namespace: str, node: str, topic: str,
                    msgtype: str, qos: Qos, *, humble: bool = False, enclave: str = "/") -> str:
    return (f"{ADMIN_SPACE}/{domain_id}/{zid}/{nid}/{eid}/MP/{mangle(enclave)}/{mangle(namespace)}/{mangle(node)}/"
            f"{mangle(topic)}/{mangle(dds_type(msgtype))}/{type_hash(msgtype, humble=humble)}/{qos.keyexpr()}")


def gid(token: str) -> bytes:
    """The 16-byte GID of an entity: XXH3-128 of its liveliness token, low 64 bits then high, little-endian."""
    import xxhash

    return xxhash.xxh3_128_intdigest(token.encode()).to_bytes(GID_BYTES, "little")


def attachment(sequence: int, source_ns: int, publisher_gid: bytes) -> bytes:
    """The 33 bytes rmw_zenoh attaches to every sample."""
    if sequence < 1 or len(publisher_gid) != GID_BYTES:
        raise ValueError(f"attachment: sequence must be >= 1 and the GID {GID_BYTES} bytes, got {sequence} and "
                         f"{len(publisher_gid)} bytes")
    return ATTACHMENT.pack(sequence, source_ns, GID_BYTES, publisher_gid)


def resolve(namespace: str, topic: str) -> str:
    """A topic name resolved in a node's namespace (absolute names stay)."""
    if topic.startswith("/"):
        return topic
    return f"{namespace.rstrip('/')}/{topic}"


class Ros2Publisher:
    """One ROS 2 publisher of a :class:`Ros2Node`: an advanced publisher on the topic's key (a cache of
    ``qos.depth`` samples when transient-local), its liveliness token, and a sequence number from 1."""

    def __init__(self, node: Ros2Node, topic: str, msgtype: str, qos: Qos, eid: int) -> None:
        import zenoh
        import zenoh.ext as zx

        n = node
        self.topic, self.msgtype, self.qos = resolve(n.namespace, topic), msgtype, qos
        self.key = topic_key(n.domain_id, self.topic, msgtype, humble=n.humble)
        self.token = publisher_token(n.domain_id, n.zid, n.nid, eid, n.namespace, n.name, self.topic, msgtype, qos,
                                     humble=n.humble, enclave=n.enclave)
        self.gid = gid(self.token)
        self.sequence = 0
        tl = qos.transient_local
        self._pub = zx.declare_advanced_publisher(
            n.session, self.key, congestion_control=zenoh.CongestionControl.DROP,
            reliability=zenoh.Reliability.RELIABLE if qos.reliable else zenoh.Reliability.BEST_EFFORT,
            cache=zx.CacheConfig(qos.depth) if tl else None, publisher_detection=True if tl else None,
            sample_miss_detection=zx.MissDetectionConfig(heartbeat=None, sporadic_heartbeat=HEARTBEAT_S)
            if tl and qos.reliable else None)
        self._probe = n.session.declare_publisher(self.key, allowed_destination=zenoh.Locality.REMOTE)
        self._token = n.session.liveliness().declare_token(self.token)

    def matched(self, timeout_s: float = 0.0) -> bool:
        """Whether a remote subscriber matches the key (waiting up to ``timeout_s``)."""
        from .zenoh_io import _matching

        end = time.monotonic() + timeout_s
        while not _matching(self._probe):
            if time.monotonic() >= end:
                return False
            time.sleep(0.005)
        return True

    def publish(self, payload: bytes | memoryview, *, source_ns: int | None = None) -> int:
        """Put one CDR payload with its attachment; returns its sequence number."""
        data = bytes(payload)
        if data[:4] != CDR_LE:
            raise ValueError(f"{self.topic}: a payload must be little-endian CDR (header 00 01 00 00), got "
                             f"{data[:4].hex()}")
        self.sequence += 1
        self._pub.put(data, attachment=attachment(self.sequence, time.time_ns() if source_ns is None
                                                  else source_ns, self.gid))
        return self.sequence

    def close(self) -> None:
        self._token.undeclare()
        self._probe.undeclare()
        self._pub.undeclare()


class Ros2Node:
    """A ROS 2 node on an open Zenoh session, as rmw_zenoh announces one: its liveliness token (node id 0 of
    this session) and publishers numbered from 1. ``domain_id`` partitions graphs like ``ROS_DOMAIN_ID``."""

    def __init__(self, session: zenoh.Session, *, name: str, namespace: str = "/", domain_id: int = 0,
                 humble: bool = False, enclave: str = "/") -> None:
        if not 0 <= domain_id <= MAX_DOMAIN_ID:
            raise ValueError(f"ROS domain id must be in [0, {MAX_DOMAIN_ID}], got {domain_id}")
        if not namespace.startswith("/") or "//" in namespace or any(c in name for c in "/ %"):
            raise ValueError(f"ROS node {name!r} in namespace {namespace!r}: the namespace must be absolute and "
                             f"the name one part")
        self.session, self.name, self.namespace, self.domain_id = session, name, namespace, domain_id
        self.humble, self.enclave = humble, enclave
        self.zid, self.nid = str(session.zid()), 0
        self.token = node_token(domain_id, self.zid, self.nid, namespace, name, enclave)
        self._token = session.liveliness().declare_token(self.token)
        self.publishers: dict[str, Ros2Publisher] = {}

    def publisher(self, topic: str, msgtype: str, qos: Qos) -> Ros2Publisher:
        """The node's publisher of ``topic`` (declared on first use)."""
        name = resolve(self.namespace, topic)
        pub = self.publishers.get(name)
        if pub is None:
            pub = self.publishers[name] = Ros2Publisher(self, name, msgtype, qos, len(self.publishers) + 1)
        elif pub.msgtype != msgtype:
            raise ValueError(f"{name}: already published as {pub.msgtype}, not {msgtype}")
        return pub

    def close(self) -> None:
        for p in self.publishers.values():
            p.close()
        self.publishers.clear()
        self._token.undeclare()


# --- messages -----------------------------------------------------------------------------------------------


def serialize(message: object, msgtype: str) -> bytes:
    """A message object of :func:`typestore` as little-endian CDR."""
    return bytes(typestore().serialize_cdr(message, msgtype))


def _time(t_ns: int) -> Any:
    T = typestore().types["builtin_interfaces/msg/Time"]
    return T(sec=int(t_ns // 1_000_000_000), nanosec=int(t_ns % 1_000_000_000))


def _header(t_ns: int, frame_id: str) -> Any:
    return typestore().types["std_msgs/msg/Header"](stamp=_time(t_ns), frame_id=frame_id)


def _quat_yaw(yaw: float) -> Any:
    return typestore().types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _vec3(v: Sequence[float] | Array) -> Any:
    return typestore().types["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))


def path_message(stamp_ns: int, frame_id: str, times_ns: NDArray[np.int64], positions_m: Array,
                 yaw_rad: Array) -> bytes:
    """nav_msgs/Path: one pose per sample (positions (n, 3), yaw (n,) about +z, in ``frame_id``), each stamped
    with its time (ns since the epoch)."""
    ts = typestore().types
    P, PS, Pt = ts["geometry_msgs/msg/Pose"], ts["geometry_msgs/msg/PoseStamped"], ts["geometry_msgs/msg/Point"]
    poses = [PS(header=_header(int(t), frame_id), pose=P(position=Pt(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                                                          orientation=_quat_yaw(float(y))))
             for t, p, y in zip(times_ns, positions_m, yaw_rad, strict=True)]
    return serialize(ts[PATH](header=_header(stamp_ns, frame_id), poses=poses), PATH)


def multidof_message(stamp_ns: int, frame_id: str, joint: str, t_s: Array, derivatives: Array) -> bytes:
    """trajectory_msgs/MultiDOFJointTrajectory of one joint (the vehicle) from the plan's (>= 3, n, 4)
    derivatives of x, y, z, yaw at ``t_s`` (s from ``stamp_ns``): transforms, velocities and accelerations (linear
    in ``frame_id``, angular about its z), ``time_from_start`` from ``t_s``."""
    ts = typestore().types
    Tr, Tw, Du = ts["geometry_msgs/msg/Transform"], ts["geometry_msgs/msg/Twist"], ts["builtin_interfaces/msg/Duration"]
    Pt = ts["trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"]
    d = np.asarray(derivatives, float)
    points = []
    for k, t in enumerate(np.asarray(t_s, float)):
        ns = int(round(t * 1e9))
        points.append(Pt(
            transforms=[Tr(translation=_vec3(d[0, k, :3]), rotation=_quat_yaw(float(d[0, k, 3])))],
            velocities=[Tw(linear=_vec3(d[1, k, :3]), angular=_vec3((0.0, 0.0, d[1, k, 3])))],
            accelerations=[Tw(linear=_vec3(d[2, k, :3]), angular=_vec3((0.0, 0.0, d[2, k, 3])))],
            time_from_start=Du(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)))
    return serialize(ts[MULTIDOF](header=_header(stamp_ns, frame_id), joint_names=[joint], points=points), MULTIDOF)


_SETPOINT = np.dtype([("cdr", "V4"), ("timestamp", "<u8"), ("position", "<f4", 3), ("velocity", "<f4", 3),
                      ("acceleration", "<f4", 3), ("jerk", "<f4", 3), ("yaw", "<f4"), ("yawspeed", "<f4")])
_OFFBOARD = np.dtype([("cdr", "V4"), ("timestamp", "<u8"), ("flags", "u1", 7)])


def _split(rows: NDArray[Any]) -> list[bytes]:
    raw, n = rows.tobytes(), rows.dtype.itemsize
    return [raw[i:i + n] for i in range(0, len(raw), n)]


def trajectory_setpoints(timestamps_us: NDArray[np.int64], position_ned_m: Array, velocity_ned_mps: Array,
                         acceleration_ned_mps2: Array, yaw_ned_rad: Array) -> list[bytes]:
    """px4_msgs/TrajectorySetpoint in CDR, one per sample, built at once (a fixed layout): NED position,
    velocity, acceleration and yaw; jerk and yaw rate NaN (PX4: not controlled)."""
    n = len(timestamps_us)
    rows = np.zeros(n, _SETPOINT)
    rows["cdr"] = np.void(CDR_LE)
    rows["timestamp"] = timestamps_us
    rows["position"], rows["velocity"], rows["acceleration"] = position_ned_m, velocity_ned_mps, acceleration_ned_mps2
    rows["jerk"], rows["yaw"], rows["yawspeed"] = np.nan, yaw_ned_rad, np.nan
    return _split(rows)


def offboard_modes(timestamps_us: NDArray[np.int64]) -> list[bytes]:
    """px4_msgs/OffboardControlMode in CDR, one per sample: position, velocity and acceleration control."""
    rows = np.zeros(len(timestamps_us), _OFFBOARD)
    rows["cdr"] = np.void(CDR_LE)
    rows["timestamp"] = timestamps_us
    rows["flags"][:, :3] = 1
    return _split(rows)


def tf_messages(times_ns: NDArray[np.int64], parent: str, child: str, positions_m: Array,
                yaw_rad: Array) -> list[bytes]:
    """tf2_msgs/TFMessage, one transform ``parent`` -> ``child`` per sample."""
    ts = typestore().types
    TS, Tr = ts["geometry_msgs/msg/TransformStamped"], ts["geometry_msgs/msg/Transform"]
    return [serialize(ts[TF](transforms=[TS(header=_header(int(t), parent), child_frame_id=child,
                                            transform=Tr(translation=_vec3(p), rotation=_quat_yaw(float(y))))]), TF)
            for t, p, y in zip(times_ns, positions_m, yaw_rad, strict=True)]


def scene_markers(obstacles: Sequence[Obstacle], stamp_ns: int, frame_id: str, *,
                  z_span_m: tuple[float, float] = (0.0, 10.0)) -> bytes:
    """visualization_msgs/MarkerArray of the obstacles: boxes, spheres, vertical cylinders (clipped to
    ``z_span_m`` where unbounded) and triangle meshes (TRIANGLE_LIST), namespace ``obstacles``, grey."""
    from uavplan.obstacles import Box, Sphere, VerticalCylinder

    from .foxglove import TriangleMesh

    ts = typestore().types
    M, P, Pt = ts["visualization_msgs/msg/Marker"], ts["geometry_msgs/msg/Pose"], ts["geometry_msgs/msg/Point"]
    C, Du = ts["std_msgs/msg/ColorRGBA"], ts["builtin_interfaces/msg/Duration"]
    Img = ts["sensor_msgs/msg/CompressedImage"]
    grey = C(r=0.6, g=0.6, b=0.65, a=0.8)
    markers: list[Any] = []
    ADD, TRIANGLE_LIST, CUBE, SPHERE, CYLINDER = 0, 11, 1, 2, 3  # visualization_msgs/Marker's constants

    def add(kind: int, center: Sequence[float], yaw: float, scale: Sequence[float], points: list[Any]) -> None:
        markers.append(M(
            header=_header(stamp_ns, frame_id), ns="obstacles", id=len(markers), type=kind, action=ADD,
            pose=P(position=Pt(x=float(center[0]), y=float(center[1]), z=float(center[2])), orientation=_quat_yaw(yaw)),
            scale=_vec3(scale), color=grey, lifetime=Du(sec=0, nanosec=0), frame_locked=False, points=points,
            colors=[], texture_resource="", texture=Img(header=_header(0, ""), format="", data=np.zeros(0, np.uint8)),
            uv_coordinates=[], text=getattr(o, "name", ""), mesh_resource="",
            mesh_file=ts["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
            mesh_use_embedded_materials=False))

    for o in obstacles:
        if isinstance(o, TriangleMesh):
            tri = np.asarray(o.vertices, float)[np.asarray(o.faces)].reshape(-1, 3)
            add(TRIANGLE_LIST, (0.0, 0.0, 0.0), 0.0, (1.0, 1.0, 1.0),
                [Pt(x=float(a), y=float(b), z=float(c)) for a, b, c in tri])
        elif isinstance(o, Box):
            add(CUBE, o.center_m, o.yaw_rad, o.size_m, [])
        elif isinstance(o, Sphere):
            add(SPHERE, o.center_m, 0.0, (2 * o.radius_m,) * 3, [])
        elif isinstance(o, VerticalCylinder):
            z0 = o.z_min_m if math.isfinite(o.z_min_m) else z_span_m[0]
            z1 = o.z_max_m if math.isfinite(o.z_max_m) else z_span_m[1]
            add(CYLINDER, (*o.center_xy_m, 0.5 * (z0 + z1)), 0.0, (2 * o.radius_m, 2 * o.radius_m, z1 - z0), [])
    return serialize(ts[MARKERS](markers=markers), MARKERS)


# --- rosbag2 ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag: its name, type, offered QoS, and its messages (CDR) with their times (ns)."""

    name: str
    msgtype: str
    qos: Qos
    times_ns: NDArray[np.int64]
    payloads: Sequence[bytes]


BAG_VERSION: Literal[8] = 8
"""rosbag2 metadata version written (Jazzy's; QoS profiles as a YAML string)."""


def write_bag(folder: Path, topics: Sequence[BagTopic]) -> dict[str, Any]:
    """A rosbag2 bag in MCAP storage at ``folder`` (which must not exist): ``metadata.yaml`` and
    ``<folder name>.mcap``, every message in time order. Returns its files and per-topic counts and times."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore()
    order = np.argsort(np.concatenate([t.times_ns for t in topics]), kind="stable")
    which = np.concatenate([np.full(len(t.times_ns), i) for i, t in enumerate(topics)])
    index = np.concatenate([np.arange(len(t.times_ns)) for t in topics])
    with Writer(folder, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP) as bag:
        conns = [bag.add_connection(t.name, t.msgtype, typestore=store, offered_qos_profiles=[t.qos.rosbags()])
                 for t in topics]
        for k in order:
            t = topics[which[k]]
            bag.write(conns[which[k]], int(t.times_ns[index[k]]), t.payloads[index[k]])
    return {"folder": folder.name, "storage": "mcap", "files": sorted(p.name for p in folder.iterdir()),
            "messages": int(len(order)),
            "topics": {t.name: {"type": t.msgtype, "messages": len(t.payloads),
                                "first_ns": int(t.times_ns[0]) if len(t.times_ns) else None,
                                "last_ns": int(t.times_ns[-1]) if len(t.times_ns) else None} for t in topics}}
