"""An rmw_zenoh subscriber for the tests, written only from rmw_zenoh's own rules (ros2/rmw_zenoh
``liveliness_utils.cpp``: token parts and QoS parsing; ``rmw_subscription_data.cpp``: the subscriber and the
attachment it requires; ``attachment_helpers.cpp``: the attachment's serialisation), never from uavplan's
publisher code. Payloads are decoded by ``rosbags`` and, independently, by ``mcap_ros2``'s dynamic decoder.
"""

from __future__ import annotations

import struct
import threading
from dataclasses import dataclass, field
from typing import Any

import xxhash
import zenoh
import zenoh.ext as zx
from mcap_ros2._dynamic import generate_dynamic
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

# px4_msgs' definitions (PX4/px4_msgs msg/*.msg) and the RIHS01 hashes rosidl generates for them, as published in
# rosidl_generator_c's <type>__description.c of a px4_msgs build (a public Jazzy workspace) and in a public Zenoh
# client of PX4 (0/fmu/in/... keys)
PX4_MSG_TEXT = {
    "px4_msgs/msg/TrajectorySetpoint": "uint32 MESSAGE_VERSION = 0\nuint64 timestamp\nfloat32[3] position\n"
                                       "float32[3] velocity\nfloat32[3] acceleration\nfloat32[3] jerk\n"
                                       "float32 yaw\nfloat32 yawspeed\n",
    "px4_msgs/msg/OffboardControlMode": "uint64 timestamp\nbool position\nbool velocity\nbool acceleration\n"
                                        "bool attitude\nbool body_rate\nbool thrust_and_torque\n"
                                        "bool direct_actuator\n",
}
PX4_PUBLISHED_HASHES = {
    "px4_msgs/msg/TrajectorySetpoint": "RIHS01_9a7deb0cb7db5e52b441169a284b90188c4efdf06b302d55cb1db33ca0358c1a",
    "px4_msgs/msg/OffboardControlMode": "RIHS01_e87463f252f320d2f197d1feadd643b8645e5ef53a2b158dccfdf11372e00f9f",
}

_STORE = get_typestore(Stores.ROS2_JAZZY)
for _name, _text in PX4_MSG_TEXT.items():
    _STORE.register(get_types_from_msg(_text, _name))

# rmw's enums (rmw/types.h) as rmw_zenoh's keyexpr_to_qos maps them
RELIABILITY = {"": "reliable", "0": "system_default", "1": "reliable", "2": "best_effort", "3": "unknown"}
DURABILITY = {"": "volatile", "0": "system_default", "1": "transient_local", "2": "volatile", "3": "unknown"}
HISTORY = {"": "keep_last", "0": "system_default", "1": "keep_last", "2": "keep_all", "3": "unknown"}
DEFAULT_DEPTH = 42


def rihs01(msgtype: str) -> str:
    return _STORE.hash_rihs01(msgtype)


def decode_rosbags(payload: bytes, msgtype: str) -> Any:
    return _STORE.deserialize_cdr(payload, msgtype)


def decode_mcap_ros2(payload: bytes, msgtype: str) -> Any:
    return generate_dynamic(msgtype, _STORE.generate_msgdef(msgtype, ros_version=2)[0])[msgtype](payload)


def data_key(domain_id: int, topic: str, msgtype: str, type_hash: str) -> str:
    """TopicInfo's key: <domain>/<topic, outer slashes stripped>/<pkg>::msg::dds_::<Name>_/<hash>."""
    pkg, _, name = msgtype.split("/")
    return f"{domain_id}/{topic.strip('/')}/{pkg}::msg::dds_::{name}_/{type_hash}"


def parse_qos(text: str) -> dict[str, Any]:
    """keyexpr_to_qos: 6 parts by ':', history 2 and deadline, lifespan 2 by ',', liveliness 3."""
    parts = text.split(":")
    if len(parts) < 6:
        raise ValueError(f"QoS {text!r}: {len(parts)} parts, need 6")
    history, deadline, lifespan, live = (parts[i].split(",") for i in (2, 3, 4, 5))
    if len(history) < 2 or len(deadline) < 2 or len(lifespan) < 2 or len(live) < 3:
        raise ValueError(f"QoS {text!r}: a part has too few components")
    return {"reliability": RELIABILITY[parts[0]], "durability": DURABILITY[parts[1]],
            "history": HISTORY[history[0]], "depth": int(history[1]) if history[1] else DEFAULT_DEPTH,
            "deadline": deadline, "lifespan": lifespan, "liveliness": live}


@dataclass(frozen=True)
class Token:
    """One parsed liveliness token (Entity::make(keyexpr))."""

    key: str
    kind: str
    domain_id: int
    zid: str
    nid: str
    eid: str
    enclave: str
    namespace: str
    node: str
    topic: str | None = None
    type_name: str | None = None
    type_hash: str | None = None
    qos: dict[str, Any] | None = None

    @property
    def gid(self) -> bytes:
        """The entity's GID: XXH3-128 of the whole token, low 64 bits first, each little-endian."""
        h = xxhash.xxh3_128_intdigest(self.key.encode())
        return struct.pack("<QQ", h & (2**64 - 1), h >> 64)


def parse_token(key: str) -> Token:
    parts = key.split("/")
    if len(parts) < 9 or any(not p for p in parts) or parts[0] != "@ros2_lv":
        raise ValueError(f"invalid liveliness token {key!r}")
    kind = parts[5]
    if kind not in ("NN", "MP", "MS", "SS", "SC"):
        raise ValueError(f"token {key!r}: entity {kind!r}")

    def demangle(s: str) -> str:
        return s.replace("%", "/")

    base: dict[str, Any] = dict(key=key, kind=kind, domain_id=int(parts[1]), zid=parts[2], nid=parts[3], eid=parts[4],
                enclave=demangle(parts[6]), namespace=demangle(parts[7]), node=demangle(parts[8]))
    if kind == "NN":
        if len(parts) != 9:
            raise ValueError(f"node token {key!r}: {len(parts)} parts, expected 9")
        return Token(**base)
    if len(parts) != 13:
        raise ValueError(f"entity token {key!r}: {len(parts)} parts, expected 13")
    return Token(**base, topic=demangle(parts[9]), type_name=demangle(parts[10]), type_hash=demangle(parts[11]),
                 qos=parse_qos(parts[12]))


@dataclass
class Received:
    key: str
    sequence: int
    source_ns: int
    gid: bytes
    payload: bytes


@dataclass
class Listener:
    """Liveliness tokens of a domain and samples of chosen topics, with the attachment checked on each."""

    session: zenoh.Session
    domain_id: int = 0
    tokens: dict[str, Token] = field(default_factory=dict)
    """The tokens alive now."""
    seen: dict[str, Token] = field(default_factory=dict)
    """Every token ever declared."""
    samples: dict[str, list[Received]] = field(default_factory=dict)
    dropped: list[str] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)
    _subs: list[Any] = field(default_factory=list)

    def __post_init__(self) -> None:
        self._subs.append(self.session.liveliness().declare_subscriber(
            f"@ros2_lv/{self.domain_id}/**", self._on_token, history=True))

    def _on_token(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        with self.lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self.tokens[key] = self.seen[key] = parse_token(key)
            else:
                self.tokens.pop(key, None)

    def subscribe(self, topic: str, msgtype: str, type_hash: str, *, transient_local: bool, depth: int = 1) -> str:
        key = data_key(self.domain_id, topic, msgtype, type_hash)
        self.samples.setdefault(key, [])
        if transient_local:  # as SubscriptionData::init for TRANSIENT_LOCAL, RELIABLE
            sub = zx.declare_advanced_subscriber(
                self.session, key, self._on_sample, history=zx.HistoryConfig(detect_late_publishers=True,
                                                                             max_samples=depth),
                recovery=zx.RecoveryConfig(periodic_queries=None, heartbeat=True), subscriber_detection=True)
        else:
            sub = zx.declare_advanced_subscriber(self.session, key, self._on_sample)
        self._subs.append(sub)
        return key

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        att = sample.attachment
        raw = b"" if att is None else att.to_bytes()
        with self.lock:
            if len(raw) != 33 or raw[16] != 16:  # int64, int64, then the GID as a 16-byte sequence
                self.dropped.append(key)
                return
            seq, ts = struct.unpack_from("<qq", raw)
            self.samples.setdefault(key, []).append(Received(key, seq, ts, raw[17:], sample.payload.to_bytes()))

    def publisher_token(self, topic: str) -> Token:
        with self.lock:
            found = [t for t in self.tokens.values() if t.kind == "MP" and t.topic == topic]
        if len(found) != 1:
            raise AssertionError(f"{len(found)} publisher tokens for {topic}")
        return found[0]

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
