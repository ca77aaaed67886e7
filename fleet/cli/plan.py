"""``uavplan-fleet plan FILE``: plan, deconflict and certify every vehicle of a mission file, deliver the
certified fleet (exports, archive, Zenoh, ledger) and print the summary."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING

from .common import EXIT_INFEASIBLE, EXIT_OK, STATE_HELP, Parser, fail, zenoh_session

if TYPE_CHECKING:
    from uavplan.io.zenoh_io import PlanPublisher

    from ..mission import Mission
    from ..ros2 import Ros2Plans
    from ..summary import FleetSummary


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    p = sub.add_parser("plan", help="plan, deconflict and certify every vehicle of a mission file",
                       description="Plan every vehicle of a mission file with the decomposition PSO, deconflict "
                                   "the fleet, certify every plan with FCL, print a summary and write "
                                   "summary.json. Exit 0: all certified; 1: infeasible; 2: bad input.")
    p.add_argument("file", help="mission file (YAML)")
    p.add_argument("-o", "--output", default=None, help="output folder (default: the mission's outputs.dir)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: the mission's planner.seed)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    p.add_argument("--cluster", default=None, metavar="ADDRESS",
                   help="plan on Dask: tcp://HOST:PORT of a running scheduler, or local:N to start N local worker "
                        "processes on 127.0.0.1 for this run (instead of --workers)")
    p.add_argument("--no-publish", action="store_true", help="do not publish the certified plans over Zenoh")
    p.add_argument("--zenoh-config", default=None, metavar="FILE",
                   help="a Zenoh JSON5 config file, used unchanged (default: the mission's outputs.zenoh, else a "
                        "client of the loopback rendezvous tcp/127.0.0.1:7457 that serve/watch host, else of a "
                        "zenohd on tcp/127.0.0.1:7447; no scouting)")
    p.add_argument("--commit", action="store_true",
                   help="record the certified plans as flown in the aging ledger (planning alone ages nothing)")
    p.add_argument("--state", default=None, metavar="DIR", help=STATE_HELP)
    p.add_argument("--allow-partial", action="store_true",
                   help="if the fleet is not certified as a whole, still export, archive and publish the certified "
                        "vehicles that are separated from each other; name those left on the ground; exit 1")
    p.add_argument("--start-at", default=None, metavar="TIME",
                   help="mission start (t = 0 of every plan; the mission files wait for it and the setpoint "
                        "streams are stamped on it): ISO 8601 with a time zone in whole seconds, e.g. "
                        "2026-05-01T09:30:00Z (default: the mission's outputs.start_at, else the next whole minute "
                        "at least 5 minutes from now)")
    add_ros2_arguments(p)
    p.add_argument("--rosbag", action="store_true",
                   help="also write the run as a rosbag2 bag (MCAP storage) into bag/ of the output folder "
                        "(default: the mission's outputs.ros2.bag)")
    p.set_defaults(run=run)


def add_ros2_arguments(p: argparse.ArgumentParser, *, topics: bool = True) -> None:
    """``topics``: the options of publishing plans (``--ros2``, ``--ros-frame-id``); PX4's messages have neither."""
    if topics:
        p.add_argument("--ros2", action="store_true",
                       help="also publish every certified plan as ROS 2 topics over rmw_zenoh on the same Zenoh "
                            "session (/uavplan/<site>/<vehicle>/path and /trajectory, transient-local; default: "
                            "the mission's outputs.ros2.topics)")
    p.add_argument("--ros-domain-id", type=int, default=None, metavar="N",
                   help="ROS domain id, in [0, 232] (default: the mission's outputs.ros2.domain_id, else "
                        "$ROS_DOMAIN_ID, else 0)")
    p.add_argument("--ros-humble", action="store_true", default=None,
                   help="ROS 2 Humble's rmw_zenoh: 'TypeHashNotSupported' in place of the RIHS01 type hashes")
    if topics:
        p.add_argument("--ros-frame-id", default=None, metavar="FRAME",
                       help="frame id of the plans (ENU about the site origin; default: the mission's, else 'map')")


def parse_start(text: str | None) -> datetime | None:
    """--start-at as an aware datetime, or None; raises ValueError with the reason."""
    if text is None:
        return None
    try:
        t = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise ValueError(f"--start-at must be an ISO 8601 time such as 2026-05-01T09:30:00Z, got {text!r}") from None
    if t.tzinfo is None or t.microsecond:
        raise ValueError(f"--start-at must have a time zone (e.g. Z) and whole seconds, got {text!r}")
    return t


@contextmanager
def _progress(site: str, vehicles: list[str]) -> Iterator[Callable[[str, str], None] | None]:
    """A live table of every vehicle's state on a terminal (stderr); otherwise plain lines, one per phase with its
    time and at most one every 10 s with the count done and the time left (:class:`..progress.ProgressLog`)."""
    from ..progress import PHASE, ProgressLog, parse_phase

    if not sys.stderr.isatty():
        log = ProgressLog(site, sys.stderr)
        try:
            yield log
        finally:
            log.close()
        return
    from rich.console import Console
    from rich.live import Live
    from rich.table import Table

    state = {v: "waiting" for v in vehicles}
    phase = ["starting"]

    def render() -> Table:
        t = Table(title=f"{site}: {phase[0]}", show_edge=False)
        t.add_column("vehicle")
        t.add_column("status")
        for k, v in state.items():
            t.add_row(k, v)
        return t

    live = Live(render(), console=Console(stderr=True), refresh_per_second=8, transient=True)
    live.start()

    def progress(vid: str, event: str) -> None:
        if vid == PHASE:
            phase[0] = parse_phase(event)[0]
        else:
            state[vid] = event
        live.update(render())

    try:
        yield progress
    finally:
        live.stop()


@contextmanager
def _publisher(args: argparse.Namespace, mission: Mission) -> Iterator[tuple[PlanPublisher | None,
                                                                             Ros2Plans | None]]:
    """The Zenoh publisher of this run and, when asked, its ROS 2 publisher on the same session, open for as
    long as the block (None with --no-publish)."""
    if args.no_publish:
        yield None, None
        return
    from uavplan.io.zenoh_io import PlanPublisher

    from ..ros2 import Ros2Plans, settings_of

    spec = mission.outputs.ros2
    settings = settings_of(spec, domain_id=args.ros_domain_id, humble=args.ros_humble, frame_id=args.ros_frame_id)
    session, via = zenoh_session(args.zenoh_config, mission.outputs.zenoh, host=False)
    try:
        pub = PlanPublisher(session, mission.site.name, via=via)
        ros = Ros2Plans(session, mission.site.name, settings) if args.ros2 or (spec and spec.topics) else None
        try:
            yield pub, ros
        finally:
            if ros is not None:
                ros.close()
            pub.close()
    finally:
        session.close()


def run(args: argparse.Namespace) -> int:
    from ..executors import parse_executor
    from ..mission import load_mission, mesh_warnings
    from ..outputs import OUTPUTS, Rosbag2Bag
    from ..pipeline import plan_and_deliver

    if args.seed is not None and args.seed < 0:
        return fail("plan", f"--seed must be >= 0, got {args.seed}")
    try:
        start_at = parse_start(args.start_at)
    except ValueError as exc:
        return fail("plan", str(exc))
    if args.no_publish and args.ros2:
        return fail("plan", "--ros2 publishes over Zenoh: it cannot go with --no-publish")
    parse_executor(args.workers, args.cluster)  # usage errors before the mission is read
    mission = load_mission(args.file)
    for note in mesh_warnings(mission):  # an open mesh is flown as closed across its openings: say so
        print(f"uavplan-fleet: warning: {note}", file=sys.stderr)
    out_dir = Path(args.output) if args.output else Path(mission.outputs.dir)
    outputs = tuple(Rosbag2Bag(enabled=True) if args.rosbag and o.name == Rosbag2Bag.name else o for o in OUTPUTS)
    with _progress(mission.site.name, [v.id for v in mission.vehicles]) as progress, \
            _publisher(args, mission) as (pub, ros):
        outcome = plan_and_deliver(mission, seed=args.seed, workers=args.workers, cluster=args.cluster,
                                   progress=progress, state=args.state, out_dir=out_dir,
                                   publisher=pub, commit=args.commit, start_at=start_at,
                                   allow_partial=args.allow_partial, outputs=outputs, ros2=ros)
    summary, delivery = outcome.summary, outcome.delivery
    print_summary(summary)
    for note in [*(summary.execution or {}).get("notes", []), *delivery.notes]:  # e.g. a lost worker
        print(f"uavplan-fleet: {note}", file=sys.stderr)
    flown, exports, ledger = summary.flown, delivery.get("exports"), delivery.get("ledger")
    if exports and flown is not None:
        print(f"wrote {out_dir / 'summary.json'}, {len(exports)} setpoint streams (.tlog) and {flown.mission_files} "
              f"mission files (.plan, .waypoints) certified as flown ({flown.model['name']}); mission start "
              f"{flown.start_at}")
        for line in flown.messages:
            print(f"uavplan-fleet: {line}", file=sys.stderr)
    else:
        print(f"wrote {out_dir / 'summary.json'}")
    if (bag := delivery.get("rosbag2")) is not None:
        print(f"wrote {out_dir / bag['folder']} (rosbag2, {bag['messages']} messages on {len(bag['topics'])} "
              f"topics)")
    if (ros := delivery.get("ros2")) is not None:
        print(f"published {ros['sent']} plans as ROS 2 topics under {ros['node'].rsplit('/', 1)[0]} (domain "
              f"{ros['domain_id']}), {ros['matched']} to a matching subscriber")
    if ledger is not None:
        print(f"recorded run {summary.run_id} for {len(ledger['after'])} airframes in {ledger['path']}")
    if delivery.partial is not None:
        part = delivery.partial
        print(f"uavplan-fleet: partial fleet: {len(part['flying'])} of {len(summary.vehicles)} vehicles delivered; "
              f"{len(part['grounded'])} left on the ground", file=sys.stderr)
        for vid, why in part["grounded"].items():
            print(f"uavplan-fleet: vehicle {vid!r} stays on the ground: {why}", file=sys.stderr)
    if not summary.success:
        for v in summary.uncertified:
            print(f"uavplan-fleet: vehicle {v.id!r} not certified: {v.message}", file=sys.stderr)
        if summary.min_separation_margin_m < 0:
            print(f"uavplan-fleet: vehicles {summary.closest_pair} keep {summary.min_separation_margin_m:.3f} m "
                  f"less than the required separation", file=sys.stderr)
        return EXIT_INFEASIBLE
    return EXIT_OK


def print_summary(summary: FleetSummary) -> None:
    """The run as a table per vehicle and a line each for separation and time by phase."""
    from rich.console import Console
    from rich.table import Table

    def f(x: float | None, d: int = 3) -> str:
        return "-" if x is None else f"{x:.{d}f}"

    from uavplan.problem import OBJECTIVE_SPECS

    def g(x: float | None, d: int) -> str:  # an objective: d decimals, or scientific notation for d = 0
        return "-" if x is None else f"{x:.2e}" if d == 0 else f"{x:.{d}f}"

    t = Table(title=f"site {summary.site}: {len(summary.vehicles)} vehicles, seed {summary.seed}")
    for col in ("vehicle", *(o.label for o in OBJECTIVE_SPECS), "min clear. m", "plan s", "certified"):
        t.add_column(col, justify="right" if col != "vehicle" else "left")
    for v in summary.vehicles:
        t.add_row(v.id, *(g(v.figure(o.key), o.digits) for o in OBJECTIVE_SPECS), f(v.min_clearance_m),
                  f(v.plan_time_s, 2), "yes" if v.certified else "NO")
    console = Console(width=120)
    console.print(t)
    clearances = [v.min_clearance_m for v in summary.vehicles if v.min_clearance_m is not None]
    sep = summary.min_separation_margin_m
    console.print(f"min separation margin {f(sep if sep != float('inf') else None)} m "
                  f"(closest pair {summary.closest_pair}); conflicts resolved {summary.conflicts_resolved} in "
                  f"{summary.deconfliction_rounds} rounds; min clearance {f(min(clearances, default=None))} m")
    console.print("time (s): " + ", ".join(f"{k} {v:.2f}" for k, v in summary.timings_s.items()))
