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
from typing import IO, Any, Literal

import numpy as np
import pymap3d
from numpy.typing import NDArray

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
    it is the reference, not a measurement). HEARTBEAT every second. Every target is ``target_system``."""
    from pymavlink.dialects.v20 import common as mavlink2

    mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    n = int(math.floor(traj.t_f * rate_hz + 1e-9)) + 1
    n_pre = int(math.ceil(preroll_s * rate_hz))
    t = np.arange(-n_pre, n) / rate_hz
    d = traj.derivatives(t)  # held at the start before t = 0
    if n_pre:
        d[1:, :n_pre] = 0.0
    p, v, a = enu_to_ned(d[0, :, :3]), enu_to_ned(d[1, :, :3]), enu_to_ned(d[2, :, :3])
    yaw = yaw_enu_to_ned(d[0, :, 3])
    lat, lon, alt = pymap3d.enu2geodetic(d[0, :, 0], d[0, :, 1], d[0, :, 2], origin.latitude_deg,
                                         origin.longitude_deg, origin.altitude_amsl_m)
    counts: dict[str, int] = {}
    t0_us = start_at_us + int(round(t[0] * 1e6))
    lat0, lon0 = int(round(origin.latitude_deg * 1e7)), int(round(origin.longitude_deg * 1e7))
    alt0_mm = int(round(origin.altitude_amsl_m * 1e3))

    def put(fh: IO[bytes], t_us: int, msg: Any) -> None:
        fh.write(struct.pack(">Q", t_us) + msg.pack(mav))
        counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1

    next_hb = t[0]
    with atomic_write(path, "wb") as fh:
        put(fh, t0_us, mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0))
        put(fh, t0_us, mav.set_gps_global_origin_encode(target_system, lat0, lon0, alt0_mm, t0_us))
        hl, hn, _ = pymap3d.enu2geodetic(d[0, 0, 0], d[0, 0, 1], 0.0, origin.latitude_deg, origin.longitude_deg,
                                         origin.altitude_amsl_m)
        put(fh, t0_us, mav.home_position_encode(int(round(hl * 1e7)), int(round(hn * 1e7)), alt0_mm,
                                                float(p[0, 0]), float(p[0, 1]), 0.0, [1.0, 0.0, 0.0, 0.0],
                                                0.0, 0.0, 0.0, t0_us))
        next_hb += 1.0
        for k in range(len(t)):
            t_us = start_at_us + int(round(t[k] * 1e6))
            boot_ms = int(round((t[k] - t[0]) * 1e3))
            if t[k] >= next_hb - 1e-9:
                put(fh, t_us, mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0))
                next_hb += 1.0
            pv = (*map(float, v[k]), *map(float, a[k]), float(yaw[k]), 0.0)
            la, lo = int(round(lat[k] * 1e7)), int(round(lon[k] * 1e7))
            if frame == "global":
                put(fh, t_us, mav.set_position_target_global_int_encode(
                    boot_ms, target_system, target_component, MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                    TYPE_MASK_POS_VEL_ACC_YAW, la, lo, float(d[0, k, 2]), *pv))
            else:
                put(fh, t_us, mav.set_position_target_local_ned_encode(
                    boot_ms, target_system, target_component, MAV_FRAME_LOCAL_NED, TYPE_MASK_POS_VEL_ACC_YAW,
                    *map(float, p[k]), *pv))
            hdg = int(round(math.degrees(yaw[k]) % 360.0 * 100)) % 36000
            put(fh, t_us, mav.global_position_int_encode(
                boot_ms, la, lo, int(round(alt[k] * 1e3)), int(round(d[0, k, 2] * 1e3)),
                *(int(round(x * 100)) for x in v[k]), hdg))
    return StreamInfo(first_us=t0_us, last_us=start_at_us + int(round(t[-1] * 1e6)), start_us=start_at_us,
                      target_system=target_system, frame=frame, setpoints=len(t), counts=counts)


def read_setpoints(path: Path) -> tuple[Array, Array, Array, Array]:
    """A setpoint stream read back with pymavlink: record times (N,) s since the epoch, NED positions,
    velocities and accelerations (N, 3) of its SET_POSITION_TARGET_LOCAL_NED messages (for a global stream:
    the GLOBAL_POSITION_INT twins are not read; use the local stream)."""
    from pymavlink import mavutil

    if not (Path(path).is_file() and Path(path).suffix == ".tlog"):
        raise ValueError(f"{path}: must be an existing .tlog file")
    conn = mavutil.mavlink_connection(str(path))
    rows = []
    while (m := conn.recv_match(type="SET_POSITION_TARGET_LOCAL_NED")) is not None:
        rows.append((m._timestamp, m.x, m.y, m.z, m.vx, m.vy, m.vz, m.afx, m.afy, m.afz))
    conn.close()
    if not rows:
        raise ValueError(f"{path}: no SET_POSITION_TARGET_LOCAL_NED messages")
    r = np.asarray(rows, float)
    return r[:, 0], r[:, 1:4], r[:, 4:7], r[:, 7:10]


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
