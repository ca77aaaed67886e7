"""``uavplan-fleet watch``: the ground-station subscriber over Zenoh."""

from __future__ import annotations

import argparse
from pathlib import Path

from .common import Parser, zenoh_config
from .serve import SERVICE_ENDPOINT


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    wat = sub.add_parser("watch", help="print (and record) plans as they arrive over Zenoh",
                         description="Ground-station subscriber: prints each plan (vehicle, length, t_f, "
                                     "certified) as it arrives; --record writes what it received to MCAP.")
    wat.add_argument("site", nargs="?", default=None, help="site to watch (default: every site)")
    wat.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                     help=f"Zenoh endpoint to connect to (default {SERVICE_ENDPOINT}; repeatable)")
    wat.add_argument("--zenoh-config", default=None, metavar="FILE", help="a Zenoh JSON5 config file, unchanged")
    wat.add_argument("--record", default=None, metavar="FILE.mcap", help="record what is received to MCAP")
    wat.add_argument("--count", type=int, default=None, help="stop after this many plans")
    wat.add_argument("--timeout", type=float, default=None, help="stop after this many seconds")
    wat.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..watch import watch

    conf = zenoh_config(args.zenoh_config, listen=[], connect=args.connect or [SERVICE_ENDPOINT])
    return watch(conf, args.site, record=Path(args.record) if args.record else None, count=args.count,
                 timeout_s=args.timeout)
