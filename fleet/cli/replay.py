"""``uavplan-fleet replay FILE.mcap``: post-flight analysis of an archived run."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import STATE_HELP, Parser, fail, zenoh_session
from .plan import add_ros2_arguments


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    rep = sub.add_parser("replay", help="summarise, plot and check an archived run against a flight log",
                         description="Post-flight analysis of an MCAP archive: a summary per vehicle, PNG plots, "
                                     "tracking error against a flight log of LOCAL_POSITION_NED, re-publishing.")
    rep.add_argument("file", help="archive (.mcap) written by uavplan-fleet plan")
    rep.add_argument("--plots", default=None, metavar="DIR", help="write PNG plots to DIR")
    rep.add_argument("--flight", default=None, metavar="FLIGHT",
                     help="flight log: a MAVLink .tlog (LOCAL_POSITION_NED, t = 0 at its first sample = the plan's "
                          "t = 0) or a PX4 ULog .ulg (vehicle_local_position, vehicle_attitude, put on the plan's "
                          "clock by its trajectory_setpoint)")
    rep.add_argument("--vehicle", default=None, help="vehicle the flight log belongs to (default: the first)")
    rep.add_argument("--publish", action="store_true", help="re-publish the archived plans over Zenoh")
    rep.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                     help="with --publish: Zenoh endpoint to listen on as a peer (default: a client of the "
                          "loopback rendezvous, see serve --help)")
    rep.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                     help="with --publish: Zenoh endpoint to connect to")
    rep.add_argument("--zenoh-config", default=None, metavar="FILE", help="a Zenoh JSON5 config file, unchanged")
    rep.add_argument("--commit", action="store_true",
                     help="record the run in the aging ledger: with --flight, the flown trajectory of --vehicle "
                          "(replacing its planned record); without, the archived plans")
    rep.add_argument("--state", default=None, metavar="DIR", help=STATE_HELP)
    add_ros2_arguments(rep)
    rep.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..replay import replay
    from ..ros2 import settings_of

    if args.ros2 and not args.publish:
        return fail("replay", "--ros2 re-publishes the plans: give it with --publish")
    ros2 = (settings_of(None, domain_id=args.ros_domain_id, humble=args.ros_humble, frame_id=args.ros_frame_id)
            if args.ros2 else None)
    conf = zenoh_session(args.zenoh_config, host=False, listen=args.listen, connect=args.connect)[0] \
        if args.publish else None
    return replay(Path(args.file), plots_dir=Path(args.plots) if args.plots else None,
                  flight=Path(args.flight) if args.flight else None, vehicle=args.vehicle, publish_conf=conf,
                  commit_state=(args.state or "") if args.commit else None, ros2=ros2)
