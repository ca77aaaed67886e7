"""MAVLink exports of a certified plan: QGC WPL 110 mission, QGroundControl .plan, and a setpoint stream
(.tlog of SET_POSITION_TARGET_LOCAL_NED with heartbeats).

Frames: the plan is ENU (x east, y north, z up) in the site's local frame; mission items are WGS84 with
altitude relative to home (MAV_FRAME_GLOBAL_RELATIVE_ALT, up above home); setpoints are local NED
(x north, y east, z down; yaw_ned = pi/2 - yaw_enu).
"""

from __future__ import annotations

import json
import math
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pymap3d
from numpy.typing import NDArray

from uavplan.trajectory import Trajectory

from .atomic import atomic_write

Array = NDArray[np.float64]

MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LAND, MAV_CMD_NAV_TAKEOFF, MAV_CMD_DO_CHANGE_SPEED = 16, 21, 22, 178
MAV_FRAME_GLOBAL, MAV_FRAME_MISSION, MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_FRAME_LOCAL_NED = 0, 2, 3, 1
TYPE_MASK_POS_VEL_ACC_YAW = 2048  # ignore only the yaw rate


@dataclass(frozen=True)
class Origin:
    """Geodetic origin of the local ENU frame (WGS84 degrees, altitude above mean sea level in m)."""

    latitude_deg: float
    longitude_deg: float
    altitude_amsl_m: float


@dataclass(frozen=True)
class MissionItem:
    command: int
    frame: int
    params: tuple[float, float, float, float, float, float, float]  # p1..p4, x/lat, y/lon, z/alt


def enu_to_ned(p_enu: Array) -> Array:
    """(..., 3) ENU -> NED: (north, east, down) = (y, x, -z)."""
    p = np.asarray(p_enu, float)
    return np.stack([p[..., 1], p[..., 0], -p[..., 2]], axis=-1)


def yaw_enu_to_ned(yaw_enu_rad: Array) -> Array:
    """Yaw from +x_E towards +y_N (ENU) to heading from north towards east (NED), wrapped to (-pi, pi]."""
    y = math.pi / 2 - np.asarray(yaw_enu_rad, float)
    return np.mod(y + math.pi, 2 * math.pi) - math.pi


def simplify(points: Array, tol_m: float) -> NDArray[np.intp]:
    """Indices of a subset of points (N, 3), first and last included, such that every point lies within
    tol_m of the polyline through the subset (Douglas-Peucker, 3-D)."""
    n = points.shape[0]
    keep = np.zeros(n, bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        seg = points[b] - points[a]
        rel = points[a + 1:b] - points[a]
        ll = float(seg @ seg)
        if ll == 0.0:
            d = np.linalg.norm(rel, axis=1)
        else:
            u = np.clip(rel @ seg / ll, 0.0, 1.0)
            d = np.linalg.norm(rel - u[:, None] * seg, axis=1)
        i = int(np.argmax(d))
        if d[i] > tol_m:
            m = a + 1 + i
            keep[m] = True
            stack.extend([(a, m), (m, b)])
    return np.flatnonzero(keep)


MAX_ITEM_TURN_RAD = math.pi / 2
"""Largest heading change between consecutive mission items: an autopilot turns to each item's heading the
shorter way, so items at most a quarter turn apart make it fly the planned turn (a long or a one-way turn too)."""


def keep_turns(yaw_rad: Array, keep: NDArray[np.intp], max_turn_rad: float = MAX_ITEM_TURN_RAD) -> NDArray[np.intp]:
    """``keep`` (sorted sample indices) plus samples where the continuous yaw (rad) has turned more than
    ``max_turn_rad`` since the last kept sample, so that consecutive kept headings differ by less than a half turn
    and the shorter way between them is the planned one."""
    mark = np.zeros(yaw_rad.size, bool)
    mark[keep] = True
    last = float(yaw_rad[0])
    for i in range(1, yaw_rad.size):
        if mark[i] or abs(float(yaw_rad[i]) - last) > max_turn_rad:
            mark[i] = True
            last = float(yaw_rad[i])
    return np.flatnonzero(mark)


def mission_items(traj: Trajectory, origin: Origin, *, tolerance_m: float = 0.25, dt_s: float = 0.02
                  ) -> tuple[list[MissionItem], Array]:
    """Takeoff, speed change, the trajectory reduced to waypoints within ``tolerance_m`` cross-track (and at most
    a quarter turn of heading apart, :func:`keep_turns`), land.

    Returns the items and the ENU positions (K, 3) of the waypoints kept (start and goal included)."""
    t = np.linspace(0.0, traj.t_f, max(2, int(math.ceil(traj.t_f / dt_s)) + 1))
    d = traj.derivatives(t)
    pos, yaw = d[0, :, :3], d[0, :, 3]
    speed = float(np.max(np.linalg.norm(d[1, :, :3], axis=-1)))
    idx = keep_turns(yaw, simplify(pos, tolerance_m))
    lat, lon, _ = pymap3d.enu2geodetic(pos[idx, 0], pos[idx, 1], pos[idx, 2], origin.latitude_deg,
                                       origin.longitude_deg, origin.altitude_amsl_m)
    heading = np.degrees(yaw_enu_to_ned(yaw[idx]))
    items = [MissionItem(MAV_CMD_NAV_TAKEOFF, MAV_FRAME_GLOBAL_RELATIVE_ALT,
                         (0.0, 0.0, 0.0, float(heading[0]), float(lat[0]), float(lon[0]), float(pos[idx[0], 2]))),
             MissionItem(MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION, (1.0, round(speed, 3), -1.0, 0.0, 0.0, 0.0, 0.0))]
    for k in range(1, len(idx) - 1):
        items.append(MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                 (0.0, tolerance_m, 0.0, float(heading[k]), float(lat[k]), float(lon[k]),
                                  float(pos[idx[k], 2]))))
    items.append(MissionItem(MAV_CMD_NAV_WAYPOINT, MAV_FRAME_GLOBAL_RELATIVE_ALT,
                             (0.0, tolerance_m, 0.0, float(heading[-1]), float(lat[-1]), float(lon[-1]),
                              float(pos[idx[-1], 2]))))
    items.append(MissionItem(MAV_CMD_NAV_LAND, MAV_FRAME_GLOBAL_RELATIVE_ALT,
                             (0.0, 0.0, 0.0, float(heading[-1]), float(lat[-1]), float(lon[-1]), 0.0)))
    return items, pos[idx]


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
               firmware: int = 12) -> None:
    """QGroundControl .plan (JSON, no NaN): PX4 (12) by default, multirotor."""
    def finite(v: float) -> float | None:
        return v if math.isfinite(v) else None

    plan = {
        "fileType": "Plan", "version": 1, "groundStation": "uavplan",
        "mission": {
            "version": 2, "firmwareType": firmware, "vehicleType": 2,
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


def write_setpoints(path: Path, traj: Trajectory, *, rate_hz: float = 50.0, start_time_us: int = 0,
                    system_id: int = 255, component_id: int = 190, target_system: int = 1,
                    target_component: int = 1) -> int:
    """A .tlog of SET_POSITION_TARGET_LOCAL_NED at ``rate_hz`` (position, velocity, acceleration, yaw; NED)
    with a HEARTBEAT every second. Each record: 8-byte big-endian microseconds, then one MAVLink 2 frame.
    Returns the number of setpoints."""
    from pymavlink.dialects.v20 import common as mavlink2

    mav = mavlink2.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    n = int(math.floor(traj.t_f * rate_hz + 1e-9)) + 1
    t = np.arange(n) / rate_hz
    d = traj.derivatives(t)
    p, v, a = enu_to_ned(d[0, :, :3]), enu_to_ned(d[1, :, :3]), enu_to_ned(d[2, :, :3])
    yaw = yaw_enu_to_ned(d[0, :, 3])
    next_hb = 0.0
    with atomic_write(path, "wb") as fh:
        for k in range(n):
            t_us = start_time_us + int(round(t[k] * 1e6))
            if t[k] >= next_hb:
                hb = mav.heartbeat_encode(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                fh.write(struct.pack(">Q", t_us) + hb.pack(mav))
                next_hb += 1.0
            msg = mav.set_position_target_local_ned_encode(
                int(round(t[k] * 1e3)), target_system, target_component, MAV_FRAME_LOCAL_NED,
                TYPE_MASK_POS_VEL_ACC_YAW, *map(float, p[k]), *map(float, v[k]), *map(float, a[k]),
                float(yaw[k]), 0.0)
            fh.write(struct.pack(">Q", t_us) + msg.pack(mav))
    return n


def export_vehicle(out_dir: Path, vehicle_id: str, traj: Trajectory, origin: Origin, *, tolerance_m: float = 0.25,
                   rate_hz: float = 50.0) -> dict[str, Any]:
    """Write <id>.waypoints, <id>.plan and <id>.tlog for one certified plan; returns what was written."""
    items, kept = mission_items(traj, origin, tolerance_m=tolerance_m)
    speed = float(items[1].params[1])
    write_waypoints(out_dir / f"{vehicle_id}.waypoints", items, origin)
    write_plan(out_dir / f"{vehicle_id}.plan", items, origin, cruise_speed_mps=speed)
    n = write_setpoints(out_dir / f"{vehicle_id}.tlog", traj, rate_hz=rate_hz)
    return {"waypoints": len(kept), "mission_items": len(items), "setpoints": n, "tolerance_m": tolerance_m,
            "rate_hz": rate_hz}
