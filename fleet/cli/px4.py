"""``uavplan-fleet px4 RUN_DIR``: stream a planned run's certified setpoints to PX4 as ROS 2 offboard messages
(px4_msgs/TrajectorySetpoint and OffboardControlMode over rmw_zenoh) on the mission clock."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .common import EXIT_OK, Parser, fail, zenoh_session
from .plan import add_ros2_arguments


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    p = sub.add_parser("px4", help="stream a run's certified setpoints to PX4 offboard over ROS 2 (rmw_zenoh)",
                       description="Stream every vehicle's certified setpoint stream of a run folder (its .tlog: "
                                   "the same samples and times) as px4_msgs/TrajectorySetpoint and "
                                   "OffboardControlMode on /fmu/in/... (/px4_<MAV_SYS_ID - 1>/fmu/in/... for "
                                   "MAV_SYS_ID > 1), NED, on the mission clock. Arming and switching to offboard "
                                   "stay with the operator.")
    p.add_argument("run_dir", metavar="RUN_DIR", help="output folder of 'uavplan-fleet plan' (summary.json, .tlog)")
    p.add_argument("--vehicle", action="append", default=None, metavar="ID",
                   help="stream this vehicle only (repeatable; default: every vehicle of the run)")
    p.add_argument("--start-in", type=float, default=None, metavar="S",
                   help="move the mission start (t = 0) to S seconds from now, every vehicle alike (the "
                        "separation is certified relative to the common start); default: the planned start")
    p.add_argument("--time-scale", type=float, default=1.0, metavar="K",
                   help="stream K times faster than real time, starting now (a simulator in lockstep; the stamps "
                        "stay on the mission clock); default 1: on the wall clock")
    p.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                   help="Zenoh endpoint to listen on as a peer (default: a client of the loopback rendezvous)")
    p.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                   help="Zenoh endpoint to connect to (e.g. the rmw_zenoh router, tcp/127.0.0.1:7447)")
    p.add_argument("--zenoh-config", default=None, metavar="FILE", help="a Zenoh JSON5 config file, unchanged")
    add_ros2_arguments(p, topics=False)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..ros2 import mission_start_us, px4_streams, run_summary, settings_of, stream_px4

    if not 0.1 <= args.time_scale <= 1000:
        return fail("px4", f"--time-scale must be in [0.1, 1000], got {args.time_scale:g}")
    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        return fail("px4", f"{run_dir}: no such folder (give the output folder of 'uavplan-fleet plan')")
    summary = run_summary(run_dir)
    shift_us = 0
    if args.start_in is not None:
        if not 0 <= args.start_in <= 86_400:
            return fail("px4", f"--start-in must be in [0, 86400] s, got {args.start_in:g}")
        shift_us = int(round((time.time() + args.start_in) * 1e6)) - mission_start_us(run_dir, summary)
    settings = settings_of(None, domain_id=args.ros_domain_id, humble=args.ros_humble)
    streams = px4_streams(run_dir, summary, args.vehicle, shift_us=shift_us)
    session, via = zenoh_session(args.zenoh_config, host=False, listen=args.listen, connect=args.connect)
    try:
        print(f"uavplan-fleet px4: {via}; streaming {len(streams)} vehicles of site {summary.get('site')!r}",
              file=sys.stderr, flush=True)
        rep = stream_px4(session, streams, settings, time_scale=args.time_scale)
    finally:
        session.close()
    for vid, v in rep["vehicles"].items():
        print(f"{vid}: {v['setpoints']} setpoints on {v['topics'][0]} (MAV_SYS_ID {v['system_id']}), "
              f"stamps {v['first_us']} .. {v['last_us']} us")
    if rep["matched"] < len(streams):
        print(f"uavplan-fleet px4: warning: {len(streams) - rep['matched']} of {len(streams)} setpoint topics had "
              f"no subscriber (is PX4's uXRCE-DDS agent, its Zenoh bridge or ROS 2 on this rendezvous?)",
              file=sys.stderr)
    return EXIT_OK
