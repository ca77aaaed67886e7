"""A byte-level ULog writer for the tests, from PX4's ULog file format spec (docs.px4.io, dev_log/ulog_file_format):
the 16-byte header, the flag bits first, one format ('F') per topic, subscriptions ('A') and data ('D'), little
endian. Topics use PX4's own message formats: the fields of px4_msgs' .msg files in the order PX4's uORB
generator lays them out (by element size, largest first, then as declared), padded to 8 bytes in the format; as
PX4's logger does, the data messages leave the trailing padding out."""

from __future__ import annotations

import struct
from collections.abc import Mapping
from pathlib import Path

import numpy as np

MAGIC = bytes([0x55, 0x4C, 0x6F, 0x67, 0x01, 0x12, 0x35])
ULOG_TYPES = {"uint64": ("uint64_t", "<u8"), "uint32": ("uint32_t", "<u4"), "uint8": ("uint8_t", "u1"),
              "bool": ("bool", "u1"), "float32": ("float", "<f4"), "float64": ("double", "<f8")}

# px4_msgs msg/VehicleLocalPosition.msg, VehicleAttitude.msg, TrajectorySetpoint.msg (fields, declared order)
VEHICLE_LOCAL_POSITION = """uint64 timestamp
uint64 timestamp_sample
bool xy_valid
bool z_valid
bool v_xy_valid
bool v_z_valid
float32 x
float32 y
float32 z
float32[2] delta_xy
uint8 xy_reset_counter
float32 delta_z
uint8 z_reset_counter
float32 vx
float32 vy
float32 vz
float32 z_deriv
float32[2] delta_vxy
uint8 vxy_reset_counter
float32 delta_vz
uint8 vz_reset_counter
float32 ax
float32 ay
float32 az
float32 heading
float32 heading_var
float32 unaided_heading
float32 delta_heading
uint8 heading_reset_counter
bool heading_good_for_control
float32 tilt_var
bool xy_global
bool z_global
uint64 ref_timestamp
float64 ref_lat
float64 ref_lon
float32 ref_alt
bool dist_bottom_valid
float32 dist_bottom
float32 dist_bottom_var
float32 delta_dist_bottom
uint8 dist_bottom_reset_counter
uint8 dist_bottom_sensor_bitfield
float32 eph
float32 epv
float32 evh
float32 evv
bool dead_reckoning
float32 vxy_max
float32 vz_max
float32 hagl_min
float32 hagl_max_z
float32 hagl_max_xy
"""
VEHICLE_ATTITUDE = """uint64 timestamp
uint64 timestamp_sample
float32[4] q
float32[4] delta_q_reset
uint8 quat_reset_counter
"""
TRAJECTORY_SETPOINT = """uint64 timestamp
float32[3] position
float32[3] velocity
float32[3] acceleration
float32[3] jerk
float32 yaw
float32 yawspeed
"""


def _fields(msg: str) -> list[tuple[str, int, str]]:
    """(msg type, array length or 0, name) in PX4's logged order."""
    out = []
    for line in msg.strip().splitlines():
        typ, name = line.split()
        n = 0
        if "[" in typ:
            typ, n = typ.split("[")[0], int(typ.split("[")[1].rstrip("]"))
        out.append((typ, n, name))
    size = {t: np.dtype(d).itemsize for t, (_, d) in ULOG_TYPES.items()}
    return sorted(out, key=lambda f: -size[f[0]])  # stable: declared order within a size


def _dtype(fields: list[tuple[str, int, str]]) -> np.dtype:
    parts = [(name, ULOG_TYPES[t][1], (n,)) if n else (name, ULOG_TYPES[t][1]) for t, n, name in fields]
    dt = np.dtype(parts)
    pad = -dt.itemsize % 8
    return np.dtype([*parts, ("_padding0", "u1", (pad,))]) if pad else dt


def _message(kind: bytes, body: bytes) -> bytes:
    return struct.pack("<HB", len(body), kind[0]) + body


def write_ulog(path: Path, topics: Mapping[str, tuple[str, Mapping[str, np.ndarray]]], *, start_us: int = 0) -> None:
    """A ULog with ``topics``: name -> (its .msg fields, values by field name, (n,) or (n, k)); fields not given
    are 0. Data messages are written in timestamp order."""
    out = bytearray(MAGIC + b"\x01" + struct.pack("<Q", start_us))
    out += _message(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0))
    rows = []
    for msg_id, (name, (msg, values)) in enumerate(topics.items()):
        fields = _fields(msg)
        dt = _dtype(fields)
        fmt = "".join(f"{ULOG_TYPES[t][0]}[{n}] {f};" if n else f"{ULOG_TYPES[t][0]} {f};" for t, n, f in fields)
        if "_padding0" in (dt.names or ()):
            fmt += f"uint8_t[{dt['_padding0'].shape[0]}] _padding0;"
        out += _message(b"F", f"{name}:{fmt}".encode())
        n = len(values["timestamp"])
        data = np.zeros(n, dt)
        for key, v in values.items():
            data[key] = v
        size = dt.itemsize - (dt["_padding0"].shape[0] if "_padding0" in (dt.names or ()) else 0)
        rows += [(int(data["timestamp"][i]), msg_id, data[i].tobytes()[:size]) for i in range(n)]
    for msg_id, name in enumerate(topics):
        out += _message(b"A", struct.pack("<BH", 0, msg_id) + name.encode())
    for _, msg_id, raw in sorted(rows, key=lambda r: r[0]):
        out += _message(b"D", struct.pack("<H", msg_id) + raw)
    path.write_bytes(bytes(out))
