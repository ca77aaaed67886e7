"""``uavplan-fleet watch``: the ground-station subscriber over Zenoh."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .common import Parser, zenoh_session
from .serve import DEFAULT_HELP


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    wat = sub.add_parser("watch", help="print (and record) plans as they arrive over Zenoh",
                         description="Ground-station subscriber: fetches the plans already published (publishers' "
                                     "caches, a serve's store), then prints each plan (vehicle, length, t_f, "
                                     "certified) as it arrives; --record writes what it received to MCAP.")
    wat.add_argument("site", nargs="?", default=None, help="site to watch (default: every site)")
    wat.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                     help=f"Zenoh endpoint to connect to as a peer (repeatable; {DEFAULT_HELP})")
    wat.add_argument("--zenoh-config", default=None, metavar="FILE", help="a Zenoh JSON5 config file, unchanged")
    wat.add_argument("--record", default=None, metavar="FILE.mcap", help="record what is received to MCAP")
    wat.add_argument("--count", type=int, default=None, help="stop after this many plans")
    wat.add_argument("--timeout", type=float, default=None, help="stop after this many seconds")
    wat.add_argument("--no-history", action="store_true", help="only plans published from now on")
    wat.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..watch import watch

    session, via = zenoh_session(args.zenoh_config, host=True, connect=args.connect)
    print(f"uavplan-fleet watch: {via}", file=sys.stderr, flush=True)
    return watch(session, args.site, record=Path(args.record) if args.record else None, count=args.count,
                 timeout_s=args.timeout, history=not args.no_history)
