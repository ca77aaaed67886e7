"""``uavplan-fleet serve``: the planner service over Zenoh."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from uavplan.io.endpoints import RENDEZVOUS, ROUTER

from .common import STATE_HELP, Parser, fail, zenoh_session
from .plan import add_ros2_arguments

SERVICE_ENDPOINT = RENDEZVOUS
"""Where ``serve`` and ``watch`` host (or join) the default rendezvous."""
DEFAULT_HELP = (f"default: host the loopback rendezvous {RENDEZVOUS} (a Zenoh router, linked to a zenohd on "
                f"{ROUTER} when one runs), or join it if another serve/watch hosts it")


def _whole(least: int) -> Callable[[str], int]:
    """An argparse type: a whole number >= ``least``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
        if value < least:
            raise argparse.ArgumentTypeError(f"must be >= {least}, got {value}")
        return value

    return parse


_positive_int, _count = _whole(1), _whole(0)


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, got {text!r}") from None
    if not 0 < value < 1e6:
        raise argparse.ArgumentTypeError(f"must be in (0, 1e6) s, got {text}")
    return value


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    from ..limits import Limits

    d = Limits()
    srv = sub.add_parser("serve", help="a long-running planner service over Zenoh",
                         description="Serve planning requests: a queryable uavplan/<site>/@planner/request takes a "
                                     "mission (YAML or JSON) and replies with the summary or a one-line JSON error "
                                     "{\"error\": ..., \"code\": ...}; certified plans are published. Mesh paths "
                                     "are confined to --missions-dir. Stops on SIGINT/SIGTERM (exit 0).")
    srv.add_argument("--site", default="default", help="site name this service plans (default 'default')")
    srv.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                     help=f"Zenoh endpoint to listen on as a peer (repeatable; {DEFAULT_HELP})")
    srv.add_argument("--zenoh-config", default=None, metavar="FILE", help="a Zenoh JSON5 config file, unchanged")
    srv.add_argument("--missions-dir", default=".",
                     help="folder that mesh paths in requests are relative to and confined to (must exist and be "
                          "readable and writable)")
    srv.add_argument("--workers", type=_positive_int, default=1, help="worker processes per request (default 1)")
    srv.add_argument("--jobs", type=_positive_int, default=d.jobs,
                     help=f"requests planned at the same time, one process each (default {d.jobs})")
    srv.add_argument("--queue", type=_count, default=d.queue,
                     help=f"requests that may wait for a free process; more are answered 'busy' (default {d.queue})")
    srv.add_argument("--time-limit", type=_seconds, default=d.time_limit_s, metavar="S",
                     help=f"seconds from a request's arrival to its reply; then it is cancelled "
                          f"(default {d.time_limit_s:g})")
    srv.add_argument("--max-budget", type=_positive_int, default=d.max_budget, metavar="N",
                     help=f"largest particles x iterations x subproblems x vehicles of a request "
                          f"(default {d.max_budget:,})")
    srv.add_argument("--max-request-bytes", type=_positive_int, default=d.max_request_bytes, metavar="N",
                     help=f"largest request payload (default {d.max_request_bytes:,})")
    srv.add_argument("--max-memory-mb", type=_count, default=d.max_memory_mb, metavar="MIB",
                     help=f"address space of each planning process, MiB; 0: unlimited (default {d.max_memory_mb})")
    srv.add_argument("--state", default=None, metavar="DIR", help=STATE_HELP + "; read for wear, never written")
    add_ros2_arguments(srv)
    srv.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..ros2 import settings_of
    from ..service import Limits, check_missions_dir, serve, zenoh_error_text

    missions = Path(args.missions_dir)
    problem = check_missions_dir(missions)
    if problem is not None:
        return fail("serve", problem)
    try:
        session, via = zenoh_session(args.zenoh_config, host=True, listen=args.listen)
    except Exception as exc:  # noqa: BLE001 - zenoh reports a bad config file, endpoint or busy port as a ZError
        what = (f"--zenoh-config {args.zenoh_config}" if args.zenoh_config
                else f"--listen {' '.join(args.listen)}" if args.listen else f"the default rendezvous {RENDEZVOUS}")
        return fail("serve", f"cannot open the Zenoh session ({what}): {zenoh_error_text(exc)}")
    print(f"uavplan-fleet serve: {via}", file=sys.stderr, flush=True)
    limits = Limits(jobs=args.jobs, queue=args.queue, time_limit_s=args.time_limit, max_budget=args.max_budget,
                    max_request_bytes=args.max_request_bytes, max_memory_mb=args.max_memory_mb)
    ros2 = (settings_of(None, domain_id=args.ros_domain_id, humble=args.ros_humble, frame_id=args.ros_frame_id)
            if args.ros2 else None)
    return serve(session, args.site, base_dir=missions, workers=args.workers, state=args.state, limits=limits,
                 ros2=ros2)
