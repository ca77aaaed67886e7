"""MAVLink exports: waypoint missions (QGroundControl .plan, PX4 flavour; QGC WPL 110 .waypoints, ArduPilot
flavour) of a :class:`uavplan.autopilot.WaypointMission`, their readers, and setpoint streams (.tlog of
SET_POSITION_TARGET_LOCAL_NED or _GLOBAL_INT with the origin, home and heartbeats, on the mission clock).

Frames: the plan is ENU (x east, y north, z up) in the site's local frame; mission items are WGS84 with
altitude relative to home (MAV_FRAME_GLOBAL_RELATIVE_ALT, up above home); local setpoints are NED about the site
origin (x north, y east, z down; yaw_ned = pi/2 - yaw_enu), which SET_GPS_GLOBAL_ORIGIN states.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pymap3d
from numpy.typing import ArrayLike, NDArray

from uavplan.autopilot import WaypointMission
from uavplan.frames import Origin, enu_to_ned, yaw_enu_to_ned
from uavplan.trajectory import Trajectory

from .atomic import atomic_write, finite

Array = NDArray[np.float64]

MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LAND, MAV_CMD_NAV_TAKEOFF, MAV_CMD_DO_CHANGE_SPEED = 16, 21, 22, 178
MAV_CMD_NAV_DELAY = 93
MAV_FRAME_GLOBAL, MAV_FRAME_MISSION, MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_LOCAL_NED = 0, 2, 3, 1
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
TYPE_MASK_POS_VEL_ACC_YAW = 2048  # ignore only the yaw rate


@dataclass(frozen=True)
class MissionItem:
    command: int
    frame: int
    params: tuple[float, float, float, float, float, float, float]  # p1..p4, x/lat, y/lon, z/alt


Firmware = Literal["px4", "ardupilot"]
FIRMWARE_TYPE = {"px4": 12, "ardupilot": 3}
"""QGroundControl's firmwareType of each flavour (MAV_AUTOPILOT)."""


@dataclass(frozen=True)
class MissionStart:
    """When a mission's legs begin: ``start_at`` (UTC) is mission time 0, the fleet's common start; the
    take-off begins ``launch_s`` (< 0) before it and ends ``climb_s`` after launch."""

    start_at: datetime
    launch_s: float
    climb_s: float

    def delay_params(self, firmware: Firmware, hold_s: float = 0.0) -> tuple[float, float, float, float]:
        """NAV_DELAY p1..p4, waiting ``hold_s`` (whole seconds) beyond the start. ArduPilot: -1 and the UTC hour,
        minute, second it waits for (its GPS clock). PX4 honours only p1: the seconds from the end of the climb,
        counted from a mission started for every vehicle at the same moment, ``launch_s`` before the start."""
        if firmware == "ardupilot":
            t = (self.start_at + timedelta(seconds=float(hold_s))).astimezone(UTC)
            return (-1.0, float(t.hour), float(t.minute), float(t.second))
        return (round(-self.launch_s - self.climb_s + float(hold_s), 3), -1.0, -1.0, -1.0)


def mission_items(mission: WaypointMission, origin: Origin, *, acceptance_radius_m: float,
                  start: MissionStart | None = None, firmware: Firmware = "px4") -> list[MissionItem]:
    """Take-off to the start, NAV_DELAY until the common start plus the mission's hold at the start (if
    ``start``), then per leg a DO_CHANGE_SPEED (ground speed, the leg's commanded speed) and the NAV_WAYPOINT it
    leads to (hold time, acceptance radius, heading), and NAV_LAND at the goal. WGS84, altitude relative to
    home."""
    wp = np.asarray(mission.waypoints_m, float)
    lat, lon, _ = pymap3d.enu2geodetic(wp[:, 0], wp[:, 1], wp[:, 2], origin.latitude_deg,
                                       origin.longitude_deg, origin.altitude_amsl_m)
    heading = np.degrees(yaw_enu_to_ned(mission.yaw_rad))
    items = [MissionItem(MAV_CMD_NAV_TAKEOFF, MAV_FRAME_GLOBAL_RELATIVE_ALT,
                         (0.0, 0.0, 0.0, float(heading[0]), float(lat[0]), float(lon[0]), float(wp[0, 2])))]
    if start is not None:
        items.append(MissionItem(MAV_CMD_NAV_DELAY, MAV_FRAME_MISSION,
                                 (*start.delay_params(firmware, float(mission.holds_s[0])), 0.0, 0.0, 0.0)))
    for k in range(1, len(wp)):
        items.append(MissionItem(MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION,
                                 (1.0, round(float(mission.speeds_mps[k - 1]), 4), -1.0, 0.0, 0.0, 0.0, 0.0)))
        items.append(MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                 (float(mission.holds_s[k]), acceptance_radius_m, 0.0, float(heading[k]),
                                  float(lat[k]), float(lon[k]), float(wp[k, 2]))))
    items.append(MissionItem(MAV_CMD_NAV_LAND, MAV_FRAME_GLOBAL_RELATIVE_ALT,
                             (0.0, 0.0, 0.0, float(heading[-1]), float(lat[-1]), float(lon[-1]), 0.0)))
    return items


def mission_from_items(items: Sequence[MissionItem], origin: Origin) -> tuple[WaypointMission, MissionItem | None]:
    """The waypoint mission a list of items describes (the inverse of :func:`mission_items`: the take-off
    target, every NAV_WAYPOINT with the speed of the last DO_CHANGE_SPEED before it), and its NAV_DELAY (the
    hold at the start is the NAV_DELAY's beyond the common start: ``holds_s[0]`` is 0 here, see
    :meth:`MissionStart.delay_params`)."""
    pts: list[tuple[float, float, float]] = []
    yaw: list[float] = []
    holds: list[float] = []
    speeds: list[float] = []
    speed, delay = 0.0, None
    for it in items:
        p = it.params
        if it.command == MAV_CMD_NAV_DELAY:
            delay = it
        elif it.command == MAV_CMD_DO_CHANGE_SPEED and p[1] > 0:
            speed = float(p[1])
        elif it.command in (MAV_CMD_NAV_TAKEOFF, MAV_CMD_NAV_WAYPOINT):
            if pts:
                speeds.append(speed)
            pts.append((p[4], p[5], p[6]))
            yaw.append(float(p[3]) if math.isfinite(p[3]) else 0.0)
            holds.append(float(p[0]) if it.command == MAV_CMD_NAV_WAYPOINT else 0.0)
    if len(pts) < 2:
        raise ValueError(f"a mission needs a take-off and at least one waypoint, got {len(pts)} position items")
    lla = np.asarray(pts, float)
    e, n, _ = pymap3d.geodetic2enu(lla[:, 0], lla[:, 1], origin.altitude_amsl_m + lla[:, 2], origin.latitude_deg,
                                   origin.longitude_deg, origin.altitude_amsl_m)
    wp = np.column_stack([e, n, lla[:, 2]])  # relative altitude is the ENU up (formats.md)
    yaw_enu = yaw_enu_to_ned(np.radians(np.asarray(yaw)))  # the map is its own inverse
    return WaypointMission(wp, np.asarray(speeds), yaw_enu, np.asarray(holds)), delay


def write_waypoints(path: Path, items: list[MissionItem], origin: Origin) -> None:
    """QGC WPL 110: row 0 is home (AMSL); 12 tab-separated columns; coordinates with 8 decimals."""
    rows = ["QGC WPL 110", "\t".join(["0", "1", str(MAV_FRAME_GLOBAL), str(MAV_CMD_NAV_WAYPOINT), "0", "0", "0", "0",
                                      f"{origin.latitude_deg:.8f}", f"{origin.longitude_deg:.8f}",
                                      f"{origin.altitude_amsl_m:.3f}", "1"])]
    for i, it in enumerate(items, start=1):
        p = it.params
        rows.append("\t".join([str(i), "0", str(it.frame), str(it.command), *(f"{v:.6f}" for v in p[:4]),
                               f"{p[4]:.8f}", f"{p[5]:.8f}", f"{p[6]:.3f}", "1"]))
    with atomic_write(path) as fh:
        fh.write("\n".join(rows) + "\n")


def write_plan(path: Path, items: list[MissionItem], origin: Origin, *, cruise_speed_mps: float,
               firmware: Firmware = "px4") -> None:
    """QGroundControl .plan (JSON, no NaN), multirotor, for PX4 (firmwareType 12) or ArduPilot (3)."""
    plan = {
        "fileType": "Plan", "version": 1, "groundStation": "uavplan",
        "mission": {
            "version": 2, "firmwareType": FIRMWARE_TYPE[firmware], "vehicleType": 2,
            "cruiseSpeed": round(cruise_speed_mps, 3), "hoverSpeed": round(cruise_speed_mps, 3),
            "plannedHomePosition": [origin.latitude_deg, origin.longitude_deg, origin.altitude_amsl_m],
            "items": [{"type": "SimpleItem", "autoContinue": True, "command": it.command, "doJumpId": i + 1,
                       "frame": it.frame, "params": [finite(v) for v in it.params]}
                      for i, it in enumerate(items)],
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }
    with atomic_write(path) as fh:
        json.dump(plan, fh, indent=2, allow_nan=False)


def read_plan(path: Path) -> tuple[list[MissionItem], Origin]:
    """The items and planned home of a QGroundControl .plan written by :func:`write_plan` (SimpleItems)."""
    doc = json.loads(Path(path).read_text())
    m = doc["mission"]
    home = Origin(*map(float, m["plannedHomePosition"]))
    items = [MissionItem(int(it["command"]), int(it["frame"]),
                         tuple(math.nan if v is None else float(v) for v in it["params"]))  # type: ignore[arg-type]
             for it in m["items"]]
    return items, home


def read_waypoints(path: Path) -> tuple[list[MissionItem], Origin]:
    """The items (after row 0, home) and home of a QGC WPL 110 file."""
    rows = [r.split("\t") for r in Path(path).read_text().splitlines()[1:] if r.strip()]
    home = Origin(float(rows[0][8]), float(rows[0][9]), float(rows[0][10]))
    items = [MissionItem(int(r[3]), int(r[2]), tuple(float(v) for v in r[4:11]))  # type: ignore[arg-type]
             for r in rows[1:]]
    return items, home


SetpointFrame = Literal["local_ned", "global"]


@dataclass(frozen=True)
class StreamInfo:
    """What a setpoint stream holds: its first and last record time (UTC, us since the epoch), the mission's
    start (t = 0), the target system and frame, and its message counts."""

    first_us: int
    last_us: int
    start_us: int
    target_system: int
    frame: SetpointFrame
    setpoints: int
    counts: dict[str, int]


_NUMPY_OF = {"B": "u1", "b": "i1", "H": "<u2", "h": "<i2", "I": "<u4", "i": "<i4", "f": "<f4", "Q": "<u8",
             "q": "<i8", "d": "<f8"}


def mavlink2_frames(message: Any, fields: dict[str, ArrayLike], seq: ArrayLike, *, system_id: int,
                    component_id: int) -> tuple[NDArray[np.uint8], NDArray[np.intp]]:
    """MAVLink 2 frames (unsigned) of N messages of one pymavlink message class, built for all at once: rows
    (N, 12 + payload) of bytes and each frame's length (N,); the same bytes as pymavlink's ``pack`` (the payload
    in wire order, trailing zero bytes trimmed to at least one, CRC-16/MCRF4XX over the frame after its marker
    and then the message's CRC extra byte). ``fields`` by name (scalars broadcast), ``seq`` (N,) mod 256."""
    dtype = np.dtype([(name, _NUMPY_OF[chr(code)]) for name, code in
                      zip(message.ordered_fieldnames, bytes(message.native_format)[1:], strict=True)])
    seqs = np.asarray(seq, np.int64) % 256
    n, width = seqs.size, dtype.itemsize
    payload = np.zeros(n, dtype)
    for name in message.ordered_fieldnames:
        payload[name] = fields[name]
    raw = payload.view(np.uint8).reshape(n, width)
    nonzero = raw != 0
    plen = np.where(nonzero.any(axis=1), width - np.argmax(nonzero[:, ::-1], axis=1), 1).astype(np.intp)
    buf = np.zeros((n, 12 + width), np.uint8)
    msg_id = int(message.id)
    buf[:, 0] = 253
    buf[:, 1] = plen
    buf[:, 4] = seqs
    buf[:, 5], buf[:, 6] = system_id, component_id
    buf[:, 7], buf[:, 8], buf[:, 9] = msg_id & 0xFF, (msg_id >> 8) & 0xFF, msg_id >> 16
    buf[:, 10:10 + width] = raw * (np.arange(width)[None, :] < plen[:, None])
    crc = np.full(n, 0xFFFF, np.uint32)

    def accumulate(byte: NDArray[np.uint32], active: NDArray[np.bool_] | bool) -> None:
        tmp = (byte ^ (crc & 0xFF)) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        np.copyto(crc, ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF, where=active)

    for col in range(1, 10 + width):  # header after the marker, then the (trimmed) payload
        accumulate(buf[:, col].astype(np.uint32), col < 10 + plen)
    accumulate(np.full(n, message.crc_extra, np.uint32), True)
    rows = np.arange(n)
    buf[rows, 10 + plen] = crc & 0xFF
    buf[rows, 11 + plen] = crc >> 8
    return buf, 12 + plen


@dataclass(frozen=True)
class SetpointSamples:
    """A vehicle's setpoint stream as arrays: times ``t_s`` (n,) s on the mission clock (t = 0 at the plan's
    start; the preroll before it holds the start pose), NED position (m), velocity (m/s), acceleration (m/s^2)
    (n, 3) about the site origin and NED yaw (n,) rad; ``enu`` the plan's (5, n, 4) derivatives of ENU x, y, z,
    yaw (zero rates during the preroll)."""

    t_s: Array
    position_ned_m: Array
    velocity_ned_mps: Array
    acceleration_ned_mps2: Array
    yaw_ned_rad: Array
    enu: Array

    def times_us(self, start_at_us: int) -> NDArray[np.int64]:
        """Record times (UTC, us since the epoch) with t = 0 at ``start_at_us``."""
        return start_at_us + np.round(self.t_s * 1e6).astype(np.int64)


def setpoint_samples(traj: Trajectory, *, rate_hz: float = 50.0, preroll_s: float = 2.0) -> SetpointSamples:
    """The setpoints every stream of a plan carries (the .tlog, PX4's TrajectorySetpoint): ``preroll_s`` of the
    start pose, then the plan from t = 0 to t_f at ``rate_hz``."""
    n = int(math.floor(traj.t_f * rate_hz + 1e-9)) + 1
    n_pre = int(math.ceil(preroll_s * rate_hz))
    t = np.arange(-n_pre, n) / rate_hz
    d = traj.derivatives(t)  # held at the start before t = 0
    if n_pre:
        d[1:, :n_pre] = 0.0
    return SetpointSamples(t, enu_to_ned(d[0, :, :3]), enu_to_ned(d[1, :, :3]), enu_to_ned(d[2, :, :3]),
                           yaw_enu_to_ned(d[0, :, 3]), d)


def write_setpoints(path: Path, traj: Trajectory, origin: Origin, *, start_at_us: int, target_system: int,
                    rate_hz: float = 50.0, preroll_s: float = 2.0, frame: SetpointFrame = "local_ned",
                    system_id: int = 255, component_id: int = 190, target_component: int = 1) -> StreamInfo:
    """A .tlog setpoint stream for one vehicle (MAVLink 2; each record an 8-byte big-endian timestamp in us
    since the Unix epoch, then one frame), on the mission clock: t = 0 of the plan at ``start_at_us``.

    It opens with HEARTBEAT, SET_GPS_GLOBAL_ORIGIN (the site origin: the local NED frame's origin) and
    HOME_POSITION (the launch point below the start), holds the start pose for ``preroll_s`` (an autopilot
    needs a stream before it enters offboard mode), then streams the plan at ``rate_hz``: position, velocity,
    acceleration and yaw as SET_POSITION_TARGET_LOCAL_NED (NED about the site origin) or, with
    ``frame="global"``, SET_POSITION_TARGET_GLOBAL_INT (WGS84, altitude relative to home), each followed by a
    GLOBAL_POSITION_INT with the same planned position (so that GIS tools such as mavtogpx.py read the track;
    it is the reference, not a measurement). HEARTBEAT every second. Every target is ``target_system``. The
    frames of the stream are built for all setpoints at once (:func:`mavlink2_frames`)."""
    from pymavlink.dialects.v20 import common as mavlink2

    mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    s = setpoint_samples(traj, rate_hz=rate_hz, preroll_s=preroll_s)
    t, d, p, v, a, yaw = s.t_s, s.enu, s.position_ned_m, s.velocity_ned_mps, s.acceleration_ned_mps2, s.yaw_ned_rad
    lat, lon, alt = pymap3d.enu2geodetic(d[0, :, 0], d[0, :, 1], d[0, :, 2], origin.latitude_deg,
                                         origin.longitude_deg, origin.altitude_amsl_m)
    t0_us = start_at_us + int(round(t[0] * 1e6))
    lat0, lon0 = int(round(origin.latitude_deg * 1e7)), int(round(origin.longitude_deg * 1e7))
    alt0_mm = int(round(origin.altitude_amsl_m * 1e3))
    # the opening: heartbeat, the frame's origin and home, through pymavlink (three messages)
    hl, hn, _ = pymap3d.enu2geodetic(d[0, 0, 0], d[0, 0, 1], 0.0, origin.latitude_deg, origin.longitude_deg,
                                     origin.altitude_amsl_m)
    opening = [mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0),
               mav.set_gps_global_origin_encode(target_system, lat0, lon0, alt0_mm, t0_us),
               mav.home_position_encode(int(round(hl * 1e7)), int(round(hn * 1e7)), alt0_mm, float(p[0, 0]),
                                        float(p[0, 1]), 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, t0_us)]
    head = b""
    for k, m in enumerate(opening):  # sequence numbers count every frame of the stream, as a sender's do
        mav.seq = k
        head += struct.pack(">Q", t0_us) + m.pack(mav)
    # then per sample k: a heartbeat when a second has passed since the last one, the setpoint, its position
    t_us = start_at_us + np.rint(t * 1e6).astype(np.int64)
    boot_ms = np.rint((t - t[0]) * 1e3).astype(np.int64)
    beats = np.zeros(t.size, bool)
    due = t[0] + np.arange(1.0, math.floor(t[-1] - t[0] + 1e-9) + 1.0)  # one a second after the first
    if rate_hz >= 1.0:  # a sample in every second: each heartbeat at the first sample on or after its time
        beats[np.searchsorted(t, due - 1e-9, side="left")] = True
    else:  # fewer samples than seconds: the next heartbeat comes a second after the last one sent
        next_hb = t[0] + 1.0
        for k in range(t.size):
            if t[k] >= next_hb - 1e-9:
                beats[k] = True
                next_hb += 1.0
    per = 2 + beats.astype(np.int64)  # messages per sample
    first = len(opening) + np.concatenate([[0], np.cumsum(per)[:-1]])  # sequence number of each sample's first
    seq_hb, seq_sp = first[beats], first + beats
    la, lo = np.rint(lat * 1e7).astype(np.int64), np.rint(lon * 1e7).astype(np.int64)
    common = {"time_boot_ms": boot_ms, "vx": v[:, 0], "vy": v[:, 1], "vz": v[:, 2], "afx": a[:, 0], "afy": a[:, 1],
              "afz": a[:, 2], "yaw": yaw, "yaw_rate": 0.0, "type_mask": TYPE_MASK_POS_VEL_ACC_YAW,
              "target_system": target_system, "target_component": target_component}
    ids = {"system_id": system_id, "component_id": component_id}
    if frame == "global":
        sp_class = mavlink2.MAVLink_set_position_target_global_int_message
        sp, sp_len = mavlink2_frames(sp_class, {**common, "lat_int": la, "lon_int": lo, "alt": d[0, :, 2],
                                                "coordinate_frame": MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}, seq_sp, **ids)
    else:
        sp_class = mavlink2.MAVLink_set_position_target_local_ned_message
        sp, sp_len = mavlink2_frames(sp_class, {**common, "x": p[:, 0], "y": p[:, 1], "z": p[:, 2],
                                                "coordinate_frame": MAV_FRAME_LOCAL_NED}, seq_sp, **ids)
    hdg = np.rint(np.degrees(yaw) % 360.0 * 100).astype(np.int64) % 36000
    gp, gp_len = mavlink2_frames(mavlink2.MAVLink_global_position_int_message, {
        "time_boot_ms": boot_ms, "lat": la, "lon": lo, "alt": np.rint(alt * 1e3).astype(np.int64),
        "relative_alt": np.rint(d[0, :, 2] * 1e3).astype(np.int64), "vx": np.rint(v[:, 0] * 100).astype(np.int64),
        "vy": np.rint(v[:, 1] * 100).astype(np.int64), "vz": np.rint(v[:, 2] * 100).astype(np.int64), "hdg": hdg},
        seq_sp + 1, **ids)
    hb, hb_len = mavlink2_frames(mavlink2.MAVLink_heartbeat_message, {
        "custom_mode": 0, "type": mavlink2.MAV_TYPE_GCS, "autopilot": mavlink2.MAV_AUTOPILOT_INVALID,
        "base_mode": 0, "system_status": 0, "mavlink_version": 3}, seq_hb, **ids)
    # every record: its 8-byte big-endian time, then its frame; in the stream's order
    width = 8 + max(sp.shape[1], gp.shape[1], hb.shape[1])
    order = np.concatenate([seq_hb, seq_sp, seq_sp + 1]) - len(opening)
    rows = np.zeros((order.size, width), np.uint8)
    lengths = np.zeros(order.size, np.intp)
    stamps = np.concatenate([t_us[beats], t_us, t_us])
    rows[order, :8] = stamps.astype(">u8").view(np.uint8).reshape(-1, 8)
    for frames, size, where in ((hb, hb_len, seq_hb), (sp, sp_len, seq_sp), (gp, gp_len, seq_sp + 1)):
        idx = where - len(opening)
        rows[idx, 8:8 + frames.shape[1]] = frames
        lengths[idx] = 8 + size
    body = rows[np.arange(width)[None, :] < lengths[:, None]].tobytes()
    with atomic_write(path, "wb") as fh:
        fh.write(head + body)
    counts = {m.get_type(): 0 for m in opening}
    for m in opening:
        counts[m.get_type()] += 1
    counts["HEARTBEAT"] += int(beats.sum())
    counts[sp_class.msgname] = counts.get(sp_class.msgname, 0) + len(t)
    counts["GLOBAL_POSITION_INT"] = len(t)
    return StreamInfo(first_us=t0_us, last_us=start_at_us + int(round(t[-1] * 1e6)), start_us=start_at_us,
                      target_system=target_system, frame=frame, setpoints=len(t), counts=counts)


@dataclass(frozen=True)
class SetpointRecords:
    """The SET_POSITION_TARGET_LOCAL_NED messages of a setpoint stream: record times (UTC, us since the epoch,
    int64 (n,)), NED positions, velocities, accelerations (n, 3) and yaw (n,) rad, and their target system."""

    times_us: NDArray[np.int64]
    position_ned_m: Array
    velocity_ned_mps: Array
    acceleration_ned_mps2: Array
    yaw_ned_rad: Array
    target_system: int


def read_setpoint_records(path: Path) -> SetpointRecords:
    """A local setpoint stream read back with pymavlink (for a global stream the GLOBAL_POSITION_INT twins are
    not read; use the local stream)."""
    from pymavlink import mavutil

    if not (Path(path).is_file() and Path(path).suffix == ".tlog"):
        raise ValueError(f"{path}: must be an existing .tlog file")
    conn = mavutil.mavlink_connection(str(path))
    rows, times, systems = [], [], set()
    while (m := conn.recv_match(type="SET_POSITION_TARGET_LOCAL_NED")) is not None:
        # the record prefix is whole us; pymavlink gives it as float seconds, exact to well below 1 us
        times.append(int(round(m._timestamp * 1e6)))
        rows.append((m.x, m.y, m.z, m.vx, m.vy, m.vz, m.afx, m.afy, m.afz, m.yaw))
        systems.add(int(m.target_system))
    conn.close()
    if not rows:
        raise ValueError(f"{path}: no SET_POSITION_TARGET_LOCAL_NED messages")
    if len(systems) != 1:
        raise ValueError(f"{path}: setpoints for {len(systems)} target systems {sorted(systems)}, expected one")
    r = np.asarray(rows, float)
    return SetpointRecords(np.asarray(times, np.int64), r[:, 0:3], r[:, 3:6], r[:, 6:9], r[:, 9], systems.pop())


def read_setpoints(path: Path) -> tuple[Array, Array, Array, Array]:
    """A setpoint stream read back with pymavlink: record times (N,) s since the epoch, NED positions,
    velocities and accelerations (N, 3) of its SET_POSITION_TARGET_LOCAL_NED messages (for a global stream:
    the GLOBAL_POSITION_INT twins are not read; use the local stream)."""
    r = read_setpoint_records(path)
    return r.times_us / 1e6, r.position_ned_m, r.velocity_ned_mps, r.acceleration_ned_mps2


def export_vehicle(out_dir: Path, vehicle_id: str, traj: Trajectory, origin: Origin, *, start_at_us: int,
                   system_id: int, mission: WaypointMission | None = None, start: MissionStart | None = None,
                   acceptance_radius_m: float = 0.5, rate_hz: float = 50.0, preroll_s: float = 2.0,
                   frame: SetpointFrame = "local_ned") -> dict[str, Any]:
    """Write one vehicle's exports: always its setpoint stream ``<id>.tlog``; with a (certified) ``mission``
    also ``<id>.plan`` (QGroundControl, PX4 flavour: relative NAV_DELAY) and ``<id>.waypoints`` (QGC WPL 110,
    ArduPilot flavour: NAV_DELAY until the UTC start). Returns what was written."""
    info = write_setpoints(out_dir / f"{vehicle_id}.tlog", traj, origin, start_at_us=start_at_us,
                           target_system=system_id, rate_hz=rate_hz, preroll_s=preroll_s, frame=frame)
    out: dict[str, Any] = {"setpoints": info.setpoints, "rate_hz": rate_hz, "system_id": system_id,
                           "frame": frame, "first_record_us": info.first_us, "messages": info.counts}
    for name in (f"{vehicle_id}.plan", f"{vehicle_id}.waypoints"):
        (out_dir / name).unlink(missing_ok=True)  # a refused mission file must not survive from an earlier run
    if mission is not None:
        px4 = mission_items(mission, origin, acceptance_radius_m=acceptance_radius_m, start=start, firmware="px4")
        ardupilot = mission_items(mission, origin, acceptance_radius_m=acceptance_radius_m, start=start,
                                  firmware="ardupilot")
        write_plan(out_dir / f"{vehicle_id}.plan", px4, origin, cruise_speed_mps=float(np.max(mission.speeds_mps)))
        write_waypoints(out_dir / f"{vehicle_id}.waypoints", ardupilot, origin)
        out.update({"waypoints": int(len(mission.waypoints_m)), "mission_items": len(px4)})
    return out
