"""``uavplan-fleet watch``: the ground-station subscriber over Zenoh."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from .common import Parser, zenoh_session
from .serve import DEFAULT_HELP

if TYPE_CHECKING:
    from uavplan.io.foxglove_live import LiveView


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
    wat.add_argument("--foxglove", type=int, nargs="?", const=8765, default=None, metavar="PORT",
                     help="serve a live Foxglove view (scene, trajectories, vehicle poses, margins) on "
                          "ws://127.0.0.1:PORT (default 8765, Foxglove's default; 0: a free port); layout: "
                          "io/layouts/uavplan-live.json")
    wat.add_argument("--mission", default=None, metavar="FILE",
                     help="mission file whose obstacles the live view shows (with --foxglove)")
    wat.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..watch import watch

    view = None
    if args.foxglove is not None:
        view = _live_view(args.foxglove, args.mission)
        print(f"uavplan-fleet watch: Foxglove live view on ws://127.0.0.1:{view.port}", file=sys.stderr, flush=True)
    session, via = zenoh_session(args.zenoh_config, host=True, connect=args.connect)
    print(f"uavplan-fleet watch: {via}", file=sys.stderr, flush=True)
    try:
        return watch(session, args.site, record=Path(args.record) if args.record else None, count=args.count,
                     timeout_s=args.timeout, history=not args.no_history,
                     on_plan=None if view is None else lambda _key, data: _show(view, data))
    finally:
        if view is not None:
            view.close()


def _live_view(port: int, mission_file: str | None) -> LiveView:
    """The live view on 127.0.0.1:``port``, with the obstacles of ``mission_file`` if given."""
    import math

    from uavplan.io.foxglove_live import LiveView

    if mission_file is None:
        return LiveView(port=port)
    from ..mission import load_mission
    from ..site import site_of

    world = site_of(load_mission(mission_file)).world
    lo, hi = world.bounds_min_m[2], world.bounds_max_m[2]
    span = (lo, hi) if math.isfinite(lo) and math.isfinite(hi) else (0.0, 10.0)
    return LiveView(port=port, obstacles=world.obstacles, z_span_m=span)


def _show(view: LiveView, data: bytes) -> None:
    """Give a received plan to the live view; a payload that is not a plan is skipped (watch said so)."""
    import json

    try:
        view.add_plan(json.loads(data))
    except (ValueError, KeyError, TypeError):
        pass
