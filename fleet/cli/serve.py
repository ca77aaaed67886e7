"""``uavplan-fleet serve``: the planner service over Zenoh."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from uavplan.io.zenoh_io import RENDEZVOUS, ROUTER

from .common import STATE_HELP, Parser, zenoh_session

SERVICE_ENDPOINT = RENDEZVOUS
"""Where ``serve`` and ``watch`` host (or join) the default rendezvous."""
DEFAULT_HELP = (f"default: host the loopback rendezvous {RENDEZVOUS} (a Zenoh router, linked to a zenohd on "
                f"{ROUTER} when one runs), or join it if another serve/watch hosts it")


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    srv = sub.add_parser("serve", help="a long-running planner service over Zenoh",
                         description="Serve planning requests: a queryable uavplan/<site>/@planner/request takes a "
                                     "mission (YAML or JSON) and replies with the summary or an error; certified "
                                     "plans are published. Stops on SIGINT/SIGTERM.")
    srv.add_argument("--site", default="default", help="site name this service plans (default 'default')")
    srv.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                     help=f"Zenoh endpoint to listen on as a peer (repeatable; {DEFAULT_HELP})")
    srv.add_argument("--zenoh-config", default=None, metavar="FILE", help="a Zenoh JSON5 config file, unchanged")
    srv.add_argument("--missions-dir", default=".", help="folder that mesh paths in requests are relative to")
    srv.add_argument("--workers", type=int, default=1, help="worker processes per request (default 1)")
    srv.add_argument("--state", default=None, metavar="DIR", help=STATE_HELP + "; read for wear, never written")
    srv.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..service import serve

    session, via = zenoh_session(args.zenoh_config, host=True, listen=args.listen)
    print(f"uavplan-fleet serve: {via}", file=sys.stderr, flush=True)
    return serve(session, args.site, base_dir=Path(args.missions_dir), workers=args.workers, state=args.state)
