"""``uavplan-fleet serve``: the planner service over Zenoh."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import STATE_HELP, Parser, zenoh_config

SERVICE_ENDPOINT = "tcp/127.0.0.1:7447"
"""Where ``serve`` listens (and ``watch`` connects) by default."""


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    srv = sub.add_parser("serve", help="a long-running planner service over Zenoh",
                         description="Serve planning requests: a queryable uavplan/<site>/request takes a mission "
                                     "(YAML or JSON) and replies with the summary or an error; certified plans are "
                                     "published. Stops on SIGINT/SIGTERM.")
    srv.add_argument("--site", default="default", help="site name this service plans (default 'default')")
    srv.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                     help=f"Zenoh endpoint to listen on (default {SERVICE_ENDPOINT}; repeatable)")
    srv.add_argument("--zenoh-config", default=None, metavar="FILE", help="a Zenoh JSON5 config file, unchanged")
    srv.add_argument("--missions-dir", default=".", help="folder that mesh paths in requests are relative to")
    srv.add_argument("--workers", type=int, default=1, help="worker processes per request (default 1)")
    srv.add_argument("--state", default=None, metavar="DIR", help=STATE_HELP + "; read for wear, never written")
    srv.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..service import serve

    conf = zenoh_config(args.zenoh_config, listen=args.listen or [SERVICE_ENDPOINT])
    return serve(conf, args.site, base_dir=Path(args.missions_dir), workers=args.workers, state=args.state)
