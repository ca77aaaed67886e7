"""MAVLink exports read back by pymavlink's own readers and checked against independent computations."""

from __future__ import annotations

import json
import math
import struct
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil, mavwp

from uavplan import DecompositionPSO, MaxIterations, minimize
from uavplan.autopilot import AutopilotModel, fly, timed_mission
from uavplan.frames import Origin, enu_to_ned, yaw_enu_to_ned
from uavplan.io.mavlink import (
    MissionStart,
    export_vehicle,
    mission_from_items,
    read_plan,
    read_waypoints,
    write_setpoints,
)
from uavplan.scenarios import paper_problem
from uavplan.waypoints import plan_waypoints

ORIGIN = Origin(46.6167, 14.2650, 446.0)
A, F = 6378137.0, 1 / 298.257223563  # WGS84
E2 = F * (2 - F)


def enu_to_geodetic_reference(e, n, u, lat0, lon0, h0):
    """ENU -> ECEF -> geodetic (Bowring-free fixed-point iteration), written from the WGS84 definitions."""
    la, lo = math.radians(lat0), math.radians(lon0)
    nn = A / math.sqrt(1 - E2 * math.sin(la) ** 2)
    x0 = (nn + h0) * math.cos(la) * math.cos(lo)
    y0 = (nn + h0) * math.cos(la) * math.sin(lo)
    z0 = (nn * (1 - E2) + h0) * math.sin(la)
    x = x0 - math.sin(lo) * e - math.sin(la) * math.cos(lo) * n + math.cos(la) * math.cos(lo) * u
    y = y0 + math.cos(lo) * e - math.sin(la) * math.sin(lo) * n + math.cos(la) * math.sin(lo) * u
    z = z0 + math.cos(la) * n + math.sin(la) * u
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    lat = math.atan2(z, p * (1 - E2))
    for _ in range(10):
        nn = A / math.sqrt(1 - E2 * math.sin(lat) ** 2)
        h = p / math.cos(lat) - nn
        lat = math.atan2(z, p * (1 - E2 * nn / (nn + h)))
    return math.degrees(lat), math.degrees(lon)


START = datetime(2026, 5, 1, 9, 30, 0, tzinfo=UTC)
MODEL = AutopilotModel()
TOL_M = 0.1


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    res = minimize(paper_problem(), DecompositionPSO(n_particles=24, n_subproblems=4), MaxIterations(30), seed=0)
    assert res.success
    out = tmp_path_factory.mktemp("mav")
    traj = res.selected.trajectory
    wp, times, yaw = plan_waypoints(traj, TOL_M)
    mission = timed_mission(wp, times, yaw, (2.0, 2.0, 2.0), MODEL)
    start = MissionStart(START, -10.0, MODEL.climb_time_s(2.0))
    info = export_vehicle(out, "uav1", traj, ORIGIN, start_at_us=int(START.timestamp()) * 1_000_000,
                          system_id=7, mission=mission, start=start, acceptance_radius_m=0.5, rate_hz=50.0)
    info["tolerance_m"] = TOL_M
    return out, traj, info


def test_waypoints_load_with_pymavlink(exported):
    out, traj, info = exported
    text = (out / "uav1.waypoints").read_text().splitlines()
    assert text[0] == "QGC WPL 110" and all(len(r.split("\t")) == 12 for r in text[1:])
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(out / "uav1.waypoints")) == info["mission_items"] + 1  # + home
    home = loader.wp(0)
    assert (home.x, home.y, home.z) == pytest.approx((ORIGIN.latitude_deg, ORIGIN.longitude_deg, 446.0), abs=1e-9)
    nav = [loader.wp(i) for i in range(1, loader.count()) if loader.wp(i).command in (22, 16)]
    kept, _, _ = plan_waypoints(traj, TOL_M)  # the ENU points the export kept
    assert len(nav) == len(kept) == info["waypoints"]
    delay = [loader.wp(i) for i in range(1, loader.count()) if loader.wp(i).command == 93]
    # ArduPilot flavour: NAV_DELAY until the UTC time of day of the start (p1 = -1)
    assert len(delay) == 1 and (delay[0].param1, delay[0].param2, delay[0].param3, delay[0].param4) == (-1, 9, 30, 0)
    for wp, q in zip(nav, kept, strict=True):
        ref = enu_to_geodetic_reference(*q, ORIGIN.latitude_deg, ORIGIN.longitude_deg, ORIGIN.altitude_amsl_m)
        assert (wp.x, wp.y) == pytest.approx(ref, abs=1e-7)  # degrees (1e-7 deg ~ 1 cm); 8 decimals written
        assert wp.z == pytest.approx(q[2], abs=1e-3)  # relative altitude = ENU up above home
    # and the kept points lie on the plan
    d = np.linalg.norm(traj.positions(np.linspace(0.0, traj.t_f, 20001))[None] - kept[:, None], axis=-1)
    assert d.min(axis=1).max() < 1e-3
    last = loader.wp(loader.count() - 1)
    goal = enu_to_geodetic_reference(6.0, 6.0, 2.0, ORIGIN.latitude_deg, ORIGIN.longitude_deg, 446.0)
    assert last.command == 21 and (last.x, last.y) == pytest.approx(goal, abs=1e-7)


def test_waypoints_stay_within_the_cross_track_tolerance(exported):
    out, traj, info = exported
    loader = mavwp.MAVWPLoader()
    loader.load(str(out / "uav1.waypoints"))
    pts = []
    for i in range(1, loader.count()):
        wp = loader.wp(i)
        if wp.command in (22, 16):
            pts.append((wp.x, wp.y, wp.z))
    # back to local metres with a small-angle map about the origin (error << 1 mm over 10 m)
    la = math.radians(ORIGIN.latitude_deg)
    m_lat = 111132.92 - 559.82 * math.cos(2 * la) + 1.175 * math.cos(4 * la)
    m_lon = 111412.84 * math.cos(la) - 93.5 * math.cos(3 * la)
    poly = np.array([((lon - ORIGIN.longitude_deg) * m_lon, (lat - ORIGIN.latitude_deg) * m_lat, z)
                     for lat, lon, z in pts])
    p = traj.positions(np.linspace(0.0, traj.t_f, 5000))
    d = np.full(len(p), np.inf)
    for a, b in zip(poly[:-1], poly[1:], strict=True):
        s = b - a
        u = np.clip((p - a) @ s / (s @ s), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(p - (a + u[:, None] * s), axis=1))
    assert d.max() <= info["tolerance_m"] + 0.01  # + the metric approximation and the 20 ms sampling


def test_plan_file_is_valid_qgc_json(exported):
    out, _, info = exported

    def no_nan(name):
        raise AssertionError(f"non-JSON constant {name}")

    plan = json.loads((out / "uav1.plan").read_text(), parse_constant=no_nan)
    assert plan["fileType"] == "Plan" and plan["mission"]["version"] == 2
    for key in ("firmwareType", "vehicleType", "cruiseSpeed", "hoverSpeed", "plannedHomePosition", "items"):
        assert key in plan["mission"]
    assert len(plan["mission"]["items"]) == info["mission_items"]
    assert all(len(it["params"]) == 7 and it["type"] == "SimpleItem" for it in plan["mission"]["items"])
    assert plan["geoFence"]["version"] == 2 and plan["rallyPoints"]["version"] == 2


def test_setpoint_stream_reads_back_at_rate_and_matches_the_plan(exported):
    out, traj, info = exported
    path = out / "uav1.tlog"
    conn = mavutil.mavlink_connection(str(path))
    msgs = []
    while (m := conn.recv_match(type=["SET_POSITION_TARGET_LOCAL_NED", "HEARTBEAT"])) is not None:
        msgs.append(m)
    sp = [m for m in msgs if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    hb = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    pre = 100  # 2 s of the start pose at 50 Hz before t = 0: an autopilot needs a stream to enter offboard mode
    assert len(sp) == info["setpoints"] == int(math.floor(traj.t_f * 50.0 + 1e-9)) + 1 + pre
    assert len(hb) == int(math.floor(traj.t_f + 2.0)) + 1  # 1 Hz over the whole stream
    # the tlog's own record timestamps (8-byte big-endian microseconds) are 20 ms apart between setpoints
    raw = path.read_bytes()
    stamps, off = [], 0
    while off < len(raw):
        (t_us,) = struct.unpack(">Q", raw[off:off + 8])
        length = raw[off + 9] + 12  # MAVLink 2: STX, len, ... header 10 + payload + CRC 2 (unsigned)
        if raw[off + 8] == 0xFD and raw[off + 15] | raw[off + 16] << 8 | raw[off + 17] << 16 == 84:
            stamps.append(t_us)
        off += 8 + length
    assert np.allclose(np.diff(stamps), 20000, atol=1)
    # on the mission clock: the plan's t = 0 is stamped at the mission start
    assert stamps[pre] == int(START.timestamp()) * 1_000_000
    t = (np.array(stamps) - stamps[pre]) / 1e6
    p_enu = traj.positions(t)
    ned = np.array([(m.x, m.y, m.z) for m in sp])
    back = np.column_stack([ned[:, 1], ned[:, 0], -ned[:, 2]])  # NED -> ENU, written out here
    assert np.abs(back - p_enu).max() < 1e-3  # float32 in the message: well under 1 mm at 10 m
    assert all(m.coordinate_frame == 1 and m.type_mask == 2048 and m.target_system == 7 for m in sp)


def test_setpoint_stream_states_its_origin_and_home(exported):
    out, traj, _ = exported
    conn = mavutil.mavlink_connection(str(out / "uav1.tlog"))
    first = {}
    while (m := conn.recv_match(type=["SET_GPS_GLOBAL_ORIGIN", "HOME_POSITION"])) is not None:
        first.setdefault(m.get_type(), m)
    origin, home = first["SET_GPS_GLOBAL_ORIGIN"], first["HOME_POSITION"]
    assert origin.target_system == 7
    assert (origin.latitude, origin.longitude, origin.altitude) == (466167000, 142650000, 446000)  # 1e-7 deg, mm
    # home is the launch point below the start (0, 0, 2): the origin's latitude and longitude, on the ground
    assert (home.latitude, home.longitude, home.altitude) == (466167000, 142650000, 446000)
    assert (home.x, home.y, home.z) == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)


def _run_tool(name: str, *args: str) -> str:
    import os
    import shutil
    import subprocess
    import sys

    exe = shutil.which(name, path=str(Path(sys.executable).parent)) or shutil.which(name)
    assert exe is not None, f"{name} (pymavlink's tool) not found"
    proc = subprocess.run([sys.executable, exe, *args], capture_output=True, text=True, timeout=120,
                          env={**os.environ, "TZ": "UTC"})
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_pymavlink_tools_read_the_stream(exported):
    out, traj, info = exported
    path = str(out / "uav1.tlog")
    n = info["setpoints"]
    dump = _run_tool("mavlogdump.py", "--types", "SET_POSITION_TARGET_LOCAL_NED", path)
    assert sum(1 for line in dump.splitlines() if "SET_POSITION_TARGET_LOCAL_NED" in line) == n
    assert "2026-05-01 09:29:58" in dump.splitlines()[0]  # the first record, 2 s before the mission start
    summary = _run_tool("mavsummarize.py", path)
    assert "Log started at about 2026-05-01 09:29:58" in summary
    gpx = _run_tool("mavtogpx.py", "--nofixcheck", path)  # a stream carries no GPS fix
    assert f"with {n} points" in gpx
    text = Path(path + ".gpx").read_text()
    assert text.count("<trkpt") == n and "2026-05-01T09:30:00Z" in text


def test_mission_files_read_back_as_the_mission(exported):
    out, traj, info = exported
    wp, times, yaw = plan_waypoints(traj, TOL_M)
    mission = timed_mission(wp, times, yaw, (2.0, 2.0, 2.0), MODEL)
    for path, reader in ((out / "uav1.plan", read_plan), (out / "uav1.waypoints", read_waypoints)):
        items, home = reader(path)
        assert home == ORIGIN
        back, delay = mission_from_items(items, ORIGIN)
        np.testing.assert_allclose(back.waypoints_m, wp, atol=2e-3)  # 8 decimals of a degree, mm altitude
        np.testing.assert_allclose(back.speeds_mps, mission.speeds_mps, atol=1e-4)  # 4 decimals written
        assert delay is not None
    items, _ = read_plan(out / "uav1.plan")
    delay = next(it for it in items if it.command == 93)
    # PX4 flavour: the seconds from the end of the climb (2 m at 1 m/s, 2 m/s^2: 2.5 s) to the start, 10 s after
    # the launch
    assert delay.params[:4] == pytest.approx((10.0 - 2.5, -1.0, -1.0, -1.0))
    # and the nominal flight of what the file says passes the waypoints at the plan's times
    path = fly(back, MODEL, launch_s=-10.0)
    np.testing.assert_allclose(path.waypoint_times_s, times, atol=0.05)  # the ramps at each speed change


def test_plan_imports_with_mavsdk(exported):
    """MAVSDK's own QGroundControl importer (mission_raw, over a loopback link to a MAVSDK autopilot) reads every
    item of the .plan, in order."""
    from tools.bench.flown import mavsdk_import

    out, _, info = exported
    counts = mavsdk_import([out / "uav1.plan"])["uav1"]
    assert counts["imported"] == counts["in_file"] == info["mission_items"]
    assert counts["commands"] == [it["command"] for it in json.loads((out / "uav1.plan").read_text())["mission"]
                                  ["items"]]


def test_frame_conversions_by_hand():
    np.testing.assert_allclose(enu_to_ned(np.array([1.0, 2.0, 3.0])), [2.0, 1.0, -3.0])
    # facing east in ENU (yaw 0) is heading 90 deg in NED; facing north (pi/2) is heading 0
    np.testing.assert_allclose(yaw_enu_to_ned(np.array([0.0, math.pi / 2, math.pi])),
                               [math.pi / 2, 0.0, -math.pi / 2], atol=1e-12)


@pytest.mark.parametrize("frame", ["local_ned", "global"])
@pytest.mark.parametrize("rate_hz", [50.0, 7.0, 0.5])
def test_stream_frames_are_pymavlinks_own(exported, tmp_path, frame, rate_hz):
    """Every frame of a stream (built for all setpoints at once) is the frame pymavlink packs for the message it
    decodes to, with the stream's sequence numbers; heartbeats once a second, whatever the rate."""
    from pymavlink.dialects.v20 import common as mavlink2

    _, traj, _ = exported
    path = tmp_path / "s.tlog"
    info = write_setpoints(path, traj, ORIGIN, start_at_us=int(START.timestamp()) * 1_000_000, target_system=7,
                           rate_hz=rate_hz, frame=frame)
    data = path.read_bytes()
    mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    i, k, kinds, beats = 0, 0, {}, []
    while i < len(data):
        n = 8 + 12 + data[i + 9]
        stamp, raw = struct.unpack(">Q", data[i:i + 8])[0], data[i + 8:i + n]
        msg = mav.parse_char(bytearray(raw))  # checks the CRC as any reader does
        assert msg is not None
        mav.seq = k % 256
        assert msg.pack(mav) == raw, (k, msg.get_type())
        kinds[msg.get_type()] = kinds.get(msg.get_type(), 0) + 1
        if msg.get_type() == "HEARTBEAT":
            beats.append(stamp)
        i, k = i + n, k + 1
    assert kinds == info.counts and kinds["GLOBAL_POSITION_INT"] == info.setpoints
    gaps = np.diff(beats) / 1e6
    assert np.all(gaps >= 1.0 - 1e-6) and (rate_hz < 1.0 or np.all(gaps < 1.0 + 1.0 / rate_hz))
