"""A fleet run for ROS 2 users: its certified plans as ROS 2 topics on rmw_zenoh's wire, its rosbag2 export, and
PX4 offboard setpoint streams on the mission clock (the wire and the messages: :mod:`uavplan.io.ros2`).

Names: one node ``planner`` per site in the namespace ``/uavplan/<site>``; per vehicle ``<vehicle>/path``
(nav_msgs/Path) and ``<vehicle>/trajectory`` (trajectory_msgs/MultiDOFJointTrajectory), ENU in ``frame_id``
(default ``map``), stamps on the mission clock (t = 0 at the mission start), transient-local. PX4's inputs
``/fmu/in/trajectory_setpoint`` and ``/fmu/in/offboard_control_mode`` (NED, us) per vehicle under PX4's own
namespace rule: none for MAV_SYS_ID 1, ``/px4_<MAV_SYS_ID - 1>`` for the others (PX4's multi-vehicle default).
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from uavplan.frames import enu_to_ned, yaw_enu_to_ned
from uavplan.io import ros2
from uavplan.io.mavlink import read_setpoint_records, setpoint_samples

from .errors import UsageError

if TYPE_CHECKING:
    import zenoh

    from uavplan.trajectory import Trajectory

    from .flights import FlightPlan
    from .mission import Ros2Spec
    from .run import FleetRun

NODE = "planner"
PLAN_DT_S = 0.1
"""Spacing of the poses of a Path and the points of a MultiDOFJointTrajectory, s."""
TF_DT_S = 0.1
"""Spacing of the bag's transforms map -> <vehicle>, s."""
BAG = "bag"
"""The rosbag2 folder of a run folder."""


@dataclass(frozen=True)
class Ros2Settings:
    """Domain id (``ROS_DOMAIN_ID``), Humble's wire (no type hashes) and the plans' frame id."""

    domain_id: int = 0
    humble: bool = False
    frame_id: str = "map"


def settings_of(spec: Ros2Spec | None = None, *, domain_id: int | None = None, humble: bool | None = None,
                frame_id: str | None = None, env: Mapping[str, str] = os.environ) -> Ros2Settings:
    """The options given, else the mission's ``outputs.ros2``, else ``ROS_DOMAIN_ID`` (domain) and the defaults."""
    if domain_id is None and spec is not None:
        domain_id = spec.domain_id
    if domain_id is None and env.get("ROS_DOMAIN_ID", "").strip():
        text = env["ROS_DOMAIN_ID"].strip()
        if not text.isdigit() or int(text) > ros2.MAX_DOMAIN_ID:
            raise UsageError(f"ROS_DOMAIN_ID must be a whole number in [0, {ros2.MAX_DOMAIN_ID}], got {text!r}")
        domain_id = int(text)
    if domain_id is not None and not 0 <= domain_id <= ros2.MAX_DOMAIN_ID:
        raise UsageError(f"--ros-domain-id must be in [0, {ros2.MAX_DOMAIN_ID}], got {domain_id}")
    return Ros2Settings(domain_id=domain_id or 0,
                        humble=humble if humble is not None else bool(spec is not None and spec.humble),
                        frame_id=frame_id or (spec.frame_id if spec is not None else "map"))


def namespace(site: str) -> str:
    return f"/uavplan/{site}"


def plan_topics(site: str, vehicle: str) -> tuple[str, str]:
    """The Path and the MultiDOFJointTrajectory topic of a vehicle's plan."""
    return f"{namespace(site)}/{vehicle}/path", f"{namespace(site)}/{vehicle}/trajectory"


def px4_namespace(system_id: int) -> str:
    """PX4's topic prefix of a vehicle: none for MAV_SYS_ID 1 (instance 0), else ``/px4_<instance>``."""
    return "" if system_id == 1 else f"/px4_{system_id - 1}"


def px4_topics(system_id: int) -> tuple[str, str]:
    """The TrajectorySetpoint and OffboardControlMode topics of a vehicle."""
    ns = px4_namespace(system_id)
    return f"{ns}/fmu/in/trajectory_setpoint", f"{ns}/fmu/in/offboard_control_mode"


def start_ns(flights: FlightPlan) -> int:
    """t = 0 of the mission clock, ns since the epoch (whole seconds, as the .tlog's)."""
    return int(round(flights.start_at.timestamp())) * 1_000_000_000


def plan_derivatives(traj: Trajectory) -> tuple[np.ndarray, np.ndarray]:
    """(t (n,) s every PLAN_DT_S from 0 to t_f, the plan's (5, n, 4) derivatives of ENU x, y, z, yaw there)."""
    t = np.arange(0.0, traj.t_f + 1e-9, PLAN_DT_S)
    return t, traj.derivatives(t)


def plan_messages(vehicle: str, t_s: np.ndarray, d: np.ndarray, t0_ns: int, frame_id: str) -> tuple[bytes, bytes]:
    """A plan's Path and MultiDOFJointTrajectory (CDR) from its derivatives ``d`` (>= 3, n, 4) at ``t_s``."""
    times = t0_ns + np.round(np.asarray(t_s) * 1e9).astype(np.int64)
    return (ros2.path_message(t0_ns, frame_id, times, d[0, :, :3], d[0, :, 3]),
            ros2.multidof_message(t0_ns, frame_id, vehicle, t_s, d))


class Ros2Plans:
    """A site's certified plans as ROS 2 topics: one node, two transient-local publishers per vehicle, the
    latest plan of each kept for late joiners for as long as the session lives."""

    def __init__(self, session: zenoh.Session | None, site: str, settings: Ros2Settings) -> None:
        self.site, self.settings = site, settings
        self.node = None if session is None else ros2.Ros2Node(
            session, name=NODE, namespace=namespace(site), domain_id=settings.domain_id, humble=settings.humble)
        self.sent = self.matched = 0

    def publish_vehicle(self, vehicle: str, path: bytes, trajectory: bytes) -> bool:
        """Publish one vehicle's two plan messages; True if a remote subscriber matched its Path topic."""
        assert self.node is not None  # a publisher without a session overrides this (the service's worker)
        p_topic, t_topic = plan_topics(self.site, vehicle)
        pp = self.node.publisher(p_topic, ros2.PATH, ros2.PLAN_QOS)
        tp = self.node.publisher(t_topic, ros2.MULTIDOF, ros2.PLAN_QOS)
        matched = pp.matched(timeout_s=1.0 if self.sent == 0 else 0.2)  # a client learns of subscribers in ms
        pp.publish(path)
        tp.publish(trajectory)
        self.sent += 1
        self.matched += matched
        return matched

    def publish_run(self, run: FleetRun, flights: FlightPlan) -> dict[str, Any]:
        """Every certified plan of the run; returns the record of ``summary.json``."""
        t0 = start_ns(flights)
        vehicles = []
        for task in run.tasks:
            plan = run.result.plans[task.id]
            if not plan.certified or plan.trajectory is None:
                continue
            t, d = plan_derivatives(plan.trajectory)
            self.publish_vehicle(task.id, *plan_messages(task.id, t, d, t0, self.settings.frame_id))
            vehicles.append(task.id)
        return self.record(vehicles)

    def record(self, vehicles: Sequence[str]) -> dict[str, Any]:
        s = self.settings
        return {"domain_id": s.domain_id, "type_hashes": "TypeHashNotSupported" if s.humble else "RIHS01",
                "node": f"{namespace(self.site)}/{NODE}", "frame_id": s.frame_id,
                "topics": [t for v in vehicles for t in plan_topics(self.site, v)],
                "sent": len(vehicles), "matched": self.matched}

    def close(self) -> None:
        if self.node is not None:
            self.node.close()


class Ros2Collector(Ros2Plans):
    """A stand-in inside a worker process (the planner service's): records the plan messages for the service
    to publish from its own node."""

    def __init__(self, site: str, settings: Ros2Settings) -> None:
        super().__init__(None, site, settings)
        self.records: list[tuple[str, bytes, bytes]] = []

    def publish_vehicle(self, vehicle: str, path: bytes, trajectory: bytes) -> bool:
        self.records.append((vehicle, path, trajectory))
        return False


def archived_plan(setpoints: Sequence[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
    """(t s, (3, n, 4) ENU derivatives) of a vehicle's archived setpoints (``/<vehicle>/setpoints``: the plan's
    NED position, velocity, acceleration and yaw every 0.1 s); yaw rate and acceleration by finite differences
    (the archive keeps neither)."""
    t = np.array([m["t_s"] for m in setpoints], float)
    d = np.zeros((3, len(t), 4))
    for k, key in enumerate(("position_ned_m", "velocity_ned_mps", "acceleration_ned_mps2")):
        d[k, :, :3] = enu_to_ned(np.array([m[key] for m in setpoints], float))  # its own inverse
    yaw = np.unwrap(yaw_enu_to_ned(np.array([m["yaw_ned_rad"] for m in setpoints], float)))
    d[0, :, 3] = np.angle(np.exp(1j * yaw))
    if len(t) > 1:
        d[1, :, 3] = np.gradient(yaw, t)
        d[2, :, 3] = np.gradient(d[1, :, 3], t)
    return t, d


# --- rosbag2 export ---------------------------------------------------------------------------------------


def write_run_bag(folder: Path, run: FleetRun, flights: FlightPlan, settings: Ros2Settings, *, rate_hz: float,
                  preroll_s: float) -> dict[str, Any]:
    """The run as a rosbag2 bag (MCAP storage) in ``folder``: per certified vehicle its plan (Path and
    MultiDOFJointTrajectory, logged at the start of its setpoint stream), PX4's TrajectorySetpoint and
    OffboardControlMode at the setpoint rate (the .tlog's samples and record times), /tf map -> <vehicle> every
    TF_DT_S along the plan; the scene as a MarkerArray, logged first. Returns the record of ``summary.json``."""
    t0, frame = start_ns(flights), settings.frame_id
    start_us = t0 // 1000
    topics: list[ros2.BagTopic] = []
    tf_times, tf_payloads = [], []
    first = None
    for task in run.tasks:
        plan = run.result.plans[task.id]
        traj = plan.trajectory
        if not plan.certified or traj is None:
            continue
        s = setpoint_samples(traj, rate_hz=rate_hz, preroll_s=preroll_s)
        t_us = s.times_us(start_us)
        stream0 = np.array([t_us[0] * 1000], np.int64)
        first = int(stream0[0]) if first is None else min(first, int(stream0[0]))
        t, d = plan_derivatives(traj)
        path, trajectory = plan_messages(task.id, t, d, t0, frame)
        p_topic, t_topic = plan_topics(run.mission.site.name, task.id)
        topics += [ros2.BagTopic(p_topic, ros2.PATH, ros2.PLAN_QOS, stream0, [path]),
                   ros2.BagTopic(t_topic, ros2.MULTIDOF, ros2.PLAN_QOS, stream0, [trajectory])]
        sp_topic, mode_topic = px4_topics(flights.vehicles[task.id].system_id)
        times_ns = t_us * 1000
        topics += [ros2.BagTopic(sp_topic, ros2.SETPOINT, ros2.STREAM_QOS, times_ns, ros2.trajectory_setpoints(
                       t_us, s.position_ned_m, s.velocity_ned_mps, s.acceleration_ned_mps2, s.yaw_ned_rad)),
                   ros2.BagTopic(mode_topic, ros2.OFFBOARD, ros2.STREAM_QOS, times_ns, ros2.offboard_modes(t_us))]
        tt = np.arange(0.0, traj.t_f + 1e-9, TF_DT_S)
        dt = traj.derivatives(tt)
        tns = t0 + np.round(tt * 1e9).astype(np.int64)
        tf_times.append(tns)
        tf_payloads += ros2.tf_messages(tns, frame, task.id, dt[0, :, :3], dt[0, :, 3])
    if first is None:
        raise ValueError("no certified plan to export")
    times = np.concatenate(tf_times)
    order = np.argsort(times, kind="stable")
    topics.append(ros2.BagTopic("/tf", ros2.TF, ros2.Qos(depth=100), times[order], [tf_payloads[k] for k in order]))
    world = run.site.world
    lo, hi = world.bounds_min_m[2], world.bounds_max_m[2]
    span = (lo, hi) if math.isfinite(lo) and math.isfinite(hi) else (0.0, 10.0)
    topics.append(ros2.BagTopic(f"{namespace(run.mission.site.name)}/scene", ros2.MARKERS, ros2.PLAN_QOS,
                                np.array([first], np.int64),
                                [ros2.scene_markers(world.obstacles, first, frame, z_span_m=span)]))
    return ros2.write_bag(folder, topics)


# --- PX4 offboard streaming --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Px4Stream:
    """One vehicle's offboard stream: its topics and the CDR messages with their mission-clock times (us)."""

    vehicle: str
    system_id: int
    times_us: np.ndarray
    setpoints: list[bytes]
    modes: list[bytes]


def run_summary(run_dir: Path) -> dict[str, Any]:
    """The ``summary.json`` of a run folder (UsageError if there is none)."""
    path = run_dir / "summary.json"
    try:
        summary = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise UsageError(f"{path}: not a uavplan run's summary ({exc})") from None
    if not isinstance(summary, dict):
        raise UsageError(f"{path}: not a uavplan run's summary (a JSON object)")
    return summary


def mission_start_us(run_dir: Path, summary: Mapping[str, Any]) -> int:
    """t = 0 of a run's mission clock (``flown.start_at``), us since the epoch."""
    from datetime import datetime

    start = (summary.get("flown") or {}).get("start_at")
    if not start:
        raise UsageError(f"{run_dir / 'summary.json'}: no mission start (flown.start_at): not a certified run")
    return int(datetime.fromisoformat(start.replace("Z", "+00:00")).timestamp()) * 1_000_000


def px4_streams(run_dir: Path, summary: Mapping[str, Any], vehicles: Sequence[str] | None = None, *,
                shift_us: int = 0) -> list[Px4Stream]:
    """The certified setpoint streams of a run folder (``summary.json`` and each ``<vehicle>.tlog``) as PX4
    messages: the .tlog's records (its certified samples and times) become TrajectorySetpoint and
    OffboardControlMode, one each per record, stamped with the record's time plus ``shift_us`` (a later common
    start for every vehicle alike: the fleet keeps its certified separation). Raises UsageError on a folder that
    is not a certified run."""
    summary_path = run_dir / "summary.json"
    exports = summary.get("exports") or {}
    if not exports:
        raise UsageError(f"{summary_path}: no setpoint streams in this run (exports: none; was the fleet "
                         f"certified?)")
    chosen = list(vehicles) if vehicles else sorted(exports)
    unknown = [v for v in chosen if v not in exports]
    if unknown:
        raise UsageError(f"{summary_path}: no setpoint stream for {', '.join(map(repr, unknown))} (it has "
                         f"{', '.join(sorted(exports))})")
    out = []
    for vid in chosen:
        e = exports[vid]
        if e.get("frame", "local_ned") != "local_ned":
            raise UsageError(f"{run_dir / (vid + '.tlog')}: a {e['frame']!r} setpoint stream; PX4's "
                             f"TrajectorySetpoint is local NED: plan with outputs.setpoint_frame: local_ned")
        try:
            r = read_setpoint_records(run_dir / f"{vid}.tlog")
        except ValueError as exc:
            raise UsageError(str(exc)) from None
        if len(r.times_us) != int(e["setpoints"]) or int(r.times_us[0]) != int(e["first_record_us"]):
            raise UsageError(f"{run_dir / (vid + '.tlog')}: {len(r.times_us)} setpoints from {r.times_us[0]} us, "
                             f"but summary.json says {e['setpoints']} from {e['first_record_us']} us: not this "
                             f"run's stream")
        t_us = r.times_us + shift_us
        out.append(Px4Stream(vid, r.target_system, t_us, ros2.trajectory_setpoints(
            t_us, r.position_ned_m, r.velocity_ned_mps, r.acceleration_ned_mps2, r.yaw_ned_rad),
            ros2.offboard_modes(t_us)))
    return out


def stream_px4(session: zenoh.Session, streams: Sequence[Px4Stream], settings: Ros2Settings, *,
               time_scale: float = 1.0, clock: Callable[[], float] = time.time,
               sleep: Callable[[float], None] = time.sleep, match_wait_s: float = 2.0) -> dict[str, Any]:
    """Stream every vehicle's offboard messages on the mission clock: each record (OffboardControlMode, then
    TrajectorySetpoint) when the clock reaches its stamp; with ``time_scale`` != 1, from now on and that many
    times faster than real time (simulators in lockstep, tests), stamps unchanged. Returns counts and stamps."""
    node = ros2.Ros2Node(session, name="px4_offboard", namespace="/uavplan", domain_id=settings.domain_id,
                         humble=settings.humble)
    try:
        pubs = []
        for s in streams:
            sp_topic, mode_topic = px4_topics(s.system_id)
            pubs.append((node.publisher(sp_topic, ros2.SETPOINT, ros2.STREAM_QOS),
                         node.publisher(mode_topic, ros2.OFFBOARD, ros2.STREAM_QOS)))
        matched = 0
        for p, _ in pubs:  # after one topic found nobody in the full wait, the others look briefly
            matched += p.matched(timeout_s=match_wait_s if matched or p is pubs[0][0] else 0.2 * match_wait_s)
        times = np.concatenate([s.times_us for s in streams])
        which = np.concatenate([np.full(len(s.times_us), i) for i, s in enumerate(streams)])
        index = np.concatenate([np.arange(len(s.times_us)) for s in streams])
        order = np.argsort(times, kind="stable")
        t_first = int(times[order[0]])
        if time_scale == 1.0:
            late_s = clock() - t_first / 1e6
            if late_s > 0.5:
                raise UsageError(f"the first setpoint was due {late_s:.1f} s ago ({_iso(t_first)}): start the "
                                 f"mission later with --start-in, or re-plan with a later --start-at")
            wall_first = t_first / 1e6
            if -late_s > 1.0:
                print(f"uavplan-fleet px4: waiting {-late_s:.0f} s for the first setpoint ({_iso(t_first)})",
                      file=sys.stderr, flush=True)
        else:
            wall_first = clock()
        due_s = wall_first + (times[order] - t_first) / 1e6 / time_scale
        for k, due in zip(order, due_s, strict=True):
            wait = due - clock()
            if wait > 0:
                sleep(wait)
            i, j = int(which[k]), int(index[k])
            sp, mode = pubs[i]
            mode.publish(streams[i].modes[j])  # PX4 needs the mode at least as often as the setpoint
            sp.publish(streams[i].setpoints[j])
        return {"vehicles": {s.vehicle: {"system_id": s.system_id, "topics": list(px4_topics(s.system_id)),
                                         "setpoints": len(s.times_us), "first_us": int(s.times_us[0]),
                                         "last_us": int(s.times_us[-1])} for s in streams},
                "matched": int(matched), "messages": int(2 * len(order)), "time_scale": time_scale}
    finally:
        node.close()


def _iso(t_us: int) -> str:
    from datetime import UTC, datetime

    return datetime.fromtimestamp(t_us / 1e6, UTC).isoformat().replace("+00:00", "Z")
