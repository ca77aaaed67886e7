"""``uavplan-fleet simulate OUT_DIR``: fly a certified run's exports in a multirotor simulator (rotorpy) before
flying them for real, and say whether what is flown keeps the safety radius and the separation."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from .common import EXIT_INFEASIBLE, EXIT_OK, Parser, fail

if TYPE_CHECKING:
    from ..simulate import SimulationReport


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    p = sub.add_parser("simulate", help="fly a run's setpoint streams and mission files in a quadrotor simulator",
                       description="Fly every vehicle's exports of a certified run (OUT_DIR of 'plan') in rotorpy's "
                                   "quadrotor simulator with the mission's airframes, all vehicles together: the "
                                   "setpoint streams, then the mission files as an autopilot flies them (setpoint "
                                   "streams where a mission file is refused). Prints tracking error, flown "
                                   "clearance and separation, adds them to the run's archive. Exit 0: no "
                                   "violation; 1: a vehicle inside its safety radius or a pair closer than "
                                   "required; 2: bad input.")
    p.add_argument("out_dir", metavar="OUT_DIR", help="output folder of 'uavplan-fleet plan'")
    p.add_argument("--scenario", choices=("both", "setpoints", "missions", "missions-px4"), default="both",
                   help="what to fly: setpoint streams, mission files (.waypoints, ArduPilot: wait for the UTC "
                        "start), missions-px4 (.plan: the delay counts from the end of the climb), or both "
                        "setpoints and missions (default)")
    p.add_argument("--workers", type=int, default=1, help="processes flying vehicles in parallel (default 1)")
    p.add_argument("--no-archive", action="store_true", help="do not add the results to the run's archive")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..simulate import archive_report, load_exports, simulate

    folder = Path(args.out_dir)
    if args.workers < 1:
        return fail("simulate", f"--workers must be >= 1, got {args.workers}")
    if not folder.is_dir():
        return fail("simulate", f"{folder}: not a folder (give the output folder of 'uavplan-fleet plan')")
    ex = load_exports(folder)
    scenarios = ("setpoints", "missions") if args.scenario == "both" else (args.scenario,)
    progress = (lambda line: print(line, file=sys.stderr)) if sys.stderr.isatty() else None
    report = simulate(ex, scenarios=scenarios, workers=args.workers, progress=progress)
    if not args.no_archive:
        archive_report(ex, report)
    if args.json:
        print(json.dumps(report.to_json(), indent=2))
    else:
        print_report(report)
    for line in report.violations:
        print(f"uavplan-fleet: {line}", file=sys.stderr)
    return EXIT_INFEASIBLE if report.violations else EXIT_OK


def print_report(report: SimulationReport) -> None:
    """A row per vehicle and scenario, and each scenario's closest pair."""
    from rich.console import Console
    from rich.table import Table

    t = Table(title="simulated flights (rotorpy, SE(3) control)")
    for col in ("scenario", "vehicle", "flew", "max track. m", "rms track. m", "model dev. m",
                "beyond allowance m", "min clear. m", "flight s"):
        t.add_column(col, justify="left" if col in ("scenario", "vehicle", "flew") else "right")
    for v in report.vehicles:
        t.add_row(v.scenario, v.vehicle, v.flew, f"{v.max_tracking_error_m:.3f}", f"{v.rms_tracking_error_m:.3f}",
                  f"{v.max_model_deviation_m:.3f}", f"{v.model_excess_m:+.3f}", f"{v.min_clearance_m:.3f}",
                  f"{v.flight_time_s:.1f}")
    console = Console(width=120)
    console.print(t)
    for scenario in dict.fromkeys(p.scenario for p in report.pairs):
        pairs = [p for p in report.pairs if p.scenario == scenario]
        worst = min(pairs, key=lambda p: p.min_separation_margin_m)
        console.print(f"{scenario}: min separation margin {worst.min_separation_margin_m:.3f} m "
                      f"({worst.a}, {worst.b}) over {len(pairs)} pairs")
