"""The ``uavplan-fleet`` command line. Exit codes: 0 every plan certified, 1 infeasible, 2 bad input or usage."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from typing import Any, NoReturn

from uavplan import __version__
from uavplan.errors import UavplanError

EXIT_OK, EXIT_INFEASIBLE, EXIT_USAGE = 0, 1, 2
STATE_HELP = "folder of the aging ledger (default: $UAVPLAN_STATE_DIR, else the user's data folder)"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # argparse exits 2 too; keep its one-line form
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="uavplan-fleet", description="Multi-vehicle mission planning for electric quadrotors.")
    parser.add_argument("--version", action="version", version=f"uavplan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    paper = sub.add_parser("paper", help="plan the seed paper's Table 2 scenario and print the selected plan",
                           description="Plan the seed paper's Table 2 scenario (one vehicle) and print the "
                                       "selected plan's objectives and certificate.")
    paper.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    paper.add_argument("--method", choices=("svr", "bspline"), default="svr", help="trajectory model")
    paper.add_argument("--time-law", choices=("cruise", "linear"), default="cruise",
                       help="cruise: hover to hover (default); linear: paper-faithful SVR in time")
    paper.add_argument("--favour", choices=("balanced", "length", "harshness", "time", "energy", "aging"),
                       default="balanced", help="objective the selection favours (default: equal weights)")
    paper.add_argument("--particles", type=int, default=None, help="swarm size (default 48)")
    paper.add_argument("--iterations", type=int, default=None, help="PSO iterations (default 100)")
    paper.add_argument("--json", action="store_true", help="print the result as JSON")

    plan = sub.add_parser("plan", help="plan, deconflict and certify every vehicle of a mission file",
                          description="Plan every vehicle of a mission file with the decomposition PSO, "
                                      "deconflict the fleet, certify every plan with FCL, print a summary and "
                                      "write summary.json. Exit 0: all certified; 1: infeasible; 2: bad input.")
    plan.add_argument("file", help="mission file (YAML)")
    plan.add_argument("-o", "--output", default=None, help="output folder (default: the mission's outputs.dir)")
    plan.add_argument("--seed", type=int, default=None, help="random seed (default: the mission's planner.seed)")
    plan.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    plan.add_argument("--cluster", default=None, metavar="ADDRESS",
                      help="plan on Dask: tcp://HOST:PORT of a running scheduler, or local:N to start N local "
                           "worker processes on 127.0.0.1 for this run (instead of --workers)")
    plan.add_argument("--no-publish", action="store_true", help="do not publish the certified plans over Zenoh")
    plan.add_argument("--zenoh-config", default=None, metavar="FILE",
                      help="a Zenoh JSON5 config file, used unchanged (default: the mission's outputs.zenoh, "
                           "else a peer on 127.0.0.1 without scouting)")
    plan.add_argument("--commit", action="store_true",
                      help="record the certified plans as flown in the aging ledger (planning alone ages nothing)")
    plan.add_argument("--state", default=None, metavar="DIR", help=STATE_HELP)

    srv = sub.add_parser("serve", help="a long-running planner service over Zenoh",
                         description="Serve planning requests: a queryable uavplan/<site>/request takes a mission "
                                     "(YAML or JSON) and replies with the summary or an error; certified plans are "
                                     "published. Stops on SIGINT/SIGTERM.")
    srv.add_argument("--site", default="default", help="site name this service plans (default 'default')")
    srv.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                     help="Zenoh endpoint to listen on (default tcp/127.0.0.1:7447; repeatable)")
    srv.add_argument("--zenoh-config", default=None, metavar="FILE", help="a Zenoh JSON5 config file, unchanged")
    srv.add_argument("--missions-dir", default=".", help="folder that mesh paths in requests are relative to")
    srv.add_argument("--workers", type=int, default=1, help="worker processes per request (default 1)")
    srv.add_argument("--state", default=None, metavar="DIR", help=STATE_HELP + "; read for wear, never written")

    wat = sub.add_parser("watch", help="print (and record) plans as they arrive over Zenoh",
                         description="Ground-station subscriber: prints each plan (vehicle, length, t_f, "
                                     "certified) as it arrives; --record writes what it received to MCAP.")
    wat.add_argument("site", nargs="?", default=None, help="site to watch (default: every site)")
    wat.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                     help="Zenoh endpoint to connect to (default tcp/127.0.0.1:7447; repeatable)")
    wat.add_argument("--zenoh-config", default=None, metavar="FILE", help="a Zenoh JSON5 config file, unchanged")
    wat.add_argument("--record", default=None, metavar="FILE.mcap", help="record what is received to MCAP")
    wat.add_argument("--count", type=int, default=None, help="stop after this many plans")
    wat.add_argument("--timeout", type=float, default=None, help="stop after this many seconds")

    rep = sub.add_parser("replay", help="summarise, plot and check an archived run against a flight log",
                         description="Post-flight analysis of an MCAP archive: a summary per vehicle, PNG plots, "
                                     "tracking error against a flight log of LOCAL_POSITION_NED, re-publishing.")
    rep.add_argument("file", help="archive (.mcap) written by uavplan-fleet plan")
    rep.add_argument("--plots", default=None, metavar="DIR", help="write PNG plots to DIR")
    rep.add_argument("--flight", default=None, metavar="FLIGHT.tlog",
                     help="flight log (LOCAL_POSITION_NED, t = 0 at its first sample = the plan's take-off)")
    rep.add_argument("--vehicle", default=None, help="vehicle the flight log belongs to (default: the first)")
    rep.add_argument("--publish", action="store_true", help="re-publish the archived plans over Zenoh")
    rep.add_argument("--listen", action="append", default=None, metavar="ENDPOINT",
                     help="with --publish: Zenoh endpoint to listen on (default tcp/127.0.0.1:0)")
    rep.add_argument("--connect", action="append", default=None, metavar="ENDPOINT",
                     help="with --publish: Zenoh endpoint to connect to")
    rep.add_argument("--zenoh-config", default=None, metavar="FILE", help="a Zenoh JSON5 config file, unchanged")
    rep.add_argument("--commit", action="store_true",
                     help="record the run in the aging ledger: with --flight, the flown trajectory of --vehicle "
                          "(replacing its planned record); without, the archived plans")
    rep.add_argument("--state", default=None, metavar="DIR", help=STATE_HELP)

    age = sub.add_parser("aging", help="show the aging ledger: damage per component, remaining life, history",
                         description="Accumulated damage per airframe (serial) from the aging ledger, remaining "
                                     "life estimates and, for one airframe, its history of missions.")
    age.add_argument("serial", nargs="?", default=None, help="one airframe's serial (default: every airframe)")
    age.add_argument("--state", default=None, metavar="DIR", help=STATE_HELP)
    age.add_argument("--export", default=None, metavar="FILE.csv", help="write every record (or the airframe's) "
                                                                        "as CSV")
    age.add_argument("--replace", default=None, metavar="COMPONENT",
                     help="record that a part (arm1..4, bearing1..4, battery, exposure) was replaced: its damage "
                          "restarts from zero")
    age.add_argument("--json", action="store_true", help="print the state as JSON")

    val = sub.add_parser("validate", help="check a mission file and exit", description="Check a mission file: "
                         "exit 0 and one OK line, or exit 2 with one line naming file, line and field.")
    val.add_argument("file", help="mission file (YAML)")
    sub.add_parser("schema", help="print the mission file's JSON Schema",
                   description="Print the JSON Schema of mission files (for editor completion).")
    return parser


def _cmd_paper(args: argparse.Namespace) -> int:
    from uavplan import DecompositionPSO, MaxIterations, PlannerSettings, Weighting, minimize
    from uavplan.scenarios import paper_problem

    weighting = Weighting() if args.favour == "balanced" else Weighting.favouring(args.favour)
    algo = DecompositionPSO(**({"n_particles": args.particles} if args.particles else {}))
    term = MaxIterations(args.iterations) if args.iterations is not None else MaxIterations(100)
    t0 = time.perf_counter()
    result = minimize(paper_problem(weighting), algo, term, seed=args.seed,
                      planner=PlannerSettings(method=args.method, time_law=args.time_law))
    elapsed = time.perf_counter() - t0
    out = {"status": result.status.name, "message": result.message, "seed": args.seed, "method": args.method,
           "time_law": args.time_law, "plan_time_s": round(elapsed, 4), "evaluations": result.n_evaluations}
    if result.selected is not None:
        out.update({k: v for k, v in result.selected.summary().items()})
        cert = result.selected.certificate
        if cert is not None:
            out.update(min_clearance_m=cert.min_clearance_m, max_speed_mps=list(cert.max_speed_mps),
                       rotor_torque_range_nm=[cert.min_rotor_torque_nm, cert.max_rotor_torque_nm])
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k:>22}: {v:.6g}" if isinstance(v, float) else f"{k:>22}: {v}")
    return EXIT_OK if result.success else EXIT_INFEASIBLE


def _cmd_plan(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .executor import parse_executor
    from .fleetplan import finite, run_mission, summary, write_json_atomic
    from .mission import load_mission

    if args.workers < 1:
        print(f"uavplan-fleet plan: --workers must be >= 1, got {args.workers}", file=sys.stderr)
        return EXIT_USAGE
    parse_executor(args.workers, args.cluster)  # usage errors before the mission is read
    if args.seed is not None and args.seed < 0:
        print(f"uavplan-fleet plan: --seed must be >= 0, got {args.seed}", file=sys.stderr)
        return EXIT_USAGE
    mission = load_mission(args.file)
    for note in mission.mesh_warnings():
        print(f"uavplan-fleet: warning: {note}", file=sys.stderr)
    out_dir = Path(args.output) if args.output else Path(mission.outputs.dir)
    from .ledger import Ledger, state_dir

    with Ledger(state_dir(args.state), create=False) as ledger:  # planning reads the ledger, never creates it
        wear = {v.id: ledger.state(mission.identity(v.id)).damage for v in mission.vehicles}
    tty = sys.stderr.isatty()
    progress = None
    live = None
    if tty:
        from rich.console import Console
        from rich.live import Live
        from rich.table import Table

        state = {v.id: "waiting" for v in mission.vehicles}

        def render() -> Table:
            t = Table(title=f"planning {mission.site.name}", show_edge=False)
            t.add_column("vehicle")
            t.add_column("status")
            for k, v in state.items():
                t.add_row(k, v)
            return t

        live = Live(render(), console=Console(stderr=True), refresh_per_second=8, transient=True)
        live.start()

        def progress(vid: str, event: str) -> None:
            state[vid] = event
            live.update(render())  # type: ignore[union-attr]

    try:
        run = run_mission(mission, seed=args.seed, workers=args.workers, progress=progress, wear=wear,
                          cluster=args.cluster)
    finally:
        if live is not None:
            live.stop()
    data = finite(summary(run))
    if run.result.success:  # only a fleet certified as a whole is exported
        from uavplan.io.mavlink import Origin, export_vehicle

        o = mission.site.origin
        origin = Origin(o.latitude_deg, o.longitude_deg, o.altitude_amsl_m)
        data["exports"] = {}
        for vid, plan in run.result.plans.items():
            assert plan.trajectory is not None and plan.certified
            data["exports"][vid] = export_vehicle(out_dir, vid, plan.trajectory, origin,
                                                  rate_hz=float(mission.outputs.setpoint_rate_hz))
        from uavplan.io.archive import write_archive

        archive = write_archive(out_dir / f"{mission.site.name}.mcap", run, mission=mission,
                                origin=(o.latitude_deg, o.longitude_deg, o.altitude_amsl_m), committed=args.commit)
        data["archive"] = archive.name
        if not args.no_publish:
            data["published"] = _publish(args, mission, run, data)
        if args.commit:  # last: the run counts as flown only once everything a flight needs is written
            from .fleetplan import ledger_records

            with Ledger(state_dir(args.state)) as ledger:
                try:
                    after = ledger.commit(ledger_records(run))
                except UavplanError as exc:
                    write_json_atomic(out_dir / "summary.json", data)
                    raise type(exc)(f"{exc}; the outputs are written but run {run.run_id} is not recorded: record "
                                    f"it with 'uavplan-fleet replay {archive} --commit'") from None
            data["ledger"] = {"path": str(ledger.path), "run_id": run.run_id,
                              "after": {k: finite(v.to_dict()) for k, v in after.items()}}
    elif args.commit:
        print("uavplan-fleet: not every plan is certified: nothing recorded in the aging ledger", file=sys.stderr)
    write_json_atomic(out_dir / "summary.json", data)
    _print_summary(data)
    for note in (data.get("execution") or {}).get("notes", []):  # e.g. a lost worker and what was re-run
        print(f"uavplan-fleet: {note}", file=sys.stderr)
    print(f"wrote {out_dir / 'summary.json'}" + (
        f" and {len(data.get('exports', {}))} vehicles' .waypoints, .plan and .tlog" if data.get("exports") else ""))
    if "ledger" in data:
        print(f"recorded run {run.run_id} for {len(data['ledger']['after'])} airframes in {data['ledger']['path']}")
    if not run.result.success:
        for v in data["vehicles"]:
            if not v["certified"]:
                print(f"uavplan-fleet: vehicle {v['id']!r} not certified: {v['message']}", file=sys.stderr)
        if (data["min_separation_margin_m"] or 0.0) < 0:
            print(f"uavplan-fleet: vehicles {data['closest_pair']} keep {data['min_separation_margin_m']:.3f} m "
                  f"less than the required separation", file=sys.stderr)
        return EXIT_INFEASIBLE
    return EXIT_OK


def _zenoh_conf(args: argparse.Namespace, zs: Any = None, *, listen: Sequence[str] = ("tcp/127.0.0.1:0",),
                connect: Sequence[str] = ()) -> Any:
    from uavplan.io.zenoh_io import session_config

    if getattr(args, "zenoh_config", None):
        return session_config(config_file=args.zenoh_config)
    if zs is not None:
        return session_config(mode=zs.mode, listen=zs.listen or listen, connect=zs.connect or connect)
    return session_config(listen=listen, connect=connect)


def _publish(args: argparse.Namespace, mission: Any, run: Any, data: dict) -> int:
    """Publish every certified plan and the fleet summary over Zenoh; returns the number of plans sent."""
    import zenoh

    from uavplan.io.zenoh_io import PlanPublisher, publish_run, wait_for_peers

    zs = mission.outputs.zenoh
    session = zenoh.open(_zenoh_conf(args, zs))
    try:
        if zs is not None and zs.connect:
            wait_for_peers(session)
        pub = PlanPublisher(session, mission.site.name)
        sent = publish_run(pub, mission, run, data)
        pub.close()
        return sent
    finally:
        session.close()


def _print_summary(data: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    def f(x: float | None, d: int = 3) -> str:
        return "-" if x is None else f"{x:.{d}f}"

    t = Table(title=f"site {data['site']}: {len(data['vehicles'])} vehicles, seed {data['seed']}")
    for col in ("vehicle", "length m", "t_f s", "energy", "harshness", "aging", "min clear. m", "plan s",
                "certified"):
        t.add_column(col, justify="right" if col != "vehicle" else "left")
    for v in data["vehicles"]:
        t.add_row(v["id"], f(v["length_m"], 2), f(v["t_f_s"], 2), f(v["energy"], 4), f(v["harshness"], 2),
                  "-" if v["aging"] is None else f"{v['aging']:.2e}", f(v["min_clearance_m"]), f(v["plan_time_s"], 2),
                  "yes" if v["certified"] else "NO")
    console = Console(width=120)
    console.print(t)
    tm = data["timings_s"]
    clearances = [v["min_clearance_m"] for v in data["vehicles"] if v["min_clearance_m"] is not None]
    console.print(f"min separation margin {f(data['min_separation_margin_m'])} m "
                  f"(closest pair {data['closest_pair']}); conflicts resolved {data['conflicts_resolved']} in "
                  f"{data['deconfliction_rounds']} rounds; min clearance {f(min(clearances, default=None))} m")
    console.print("time (s): " + ", ".join(f"{k} {v:.2f}" for k, v in tm.items()))


def main(argv: Sequence[str] | None = None) -> int:
    args = _build_parser().parse_args(argv)
    try:
        if args.command == "paper":
            return _cmd_paper(args)
        if args.command == "plan":
            return _cmd_plan(args)
        if args.command == "serve":
            from pathlib import Path

            from .service import serve

            conf = _zenoh_conf(args, listen=args.listen or ["tcp/127.0.0.1:7447"])
            return serve(conf, args.site, base_dir=Path(args.missions_dir), workers=args.workers, state=args.state)
        if args.command == "watch":
            from pathlib import Path

            from .service import watch

            conf = _zenoh_conf(args, listen=[], connect=args.connect or ["tcp/127.0.0.1:7447"])
            return watch(conf, args.site, record=Path(args.record) if args.record else None, count=args.count,
                         timeout_s=args.timeout)
        if args.command == "replay":
            from pathlib import Path

            from .replay import replay

            conf = _zenoh_conf(args, listen=args.listen or ["tcp/127.0.0.1:0"], connect=args.connect or []) \
                if args.publish else None
            return replay(Path(args.file), plots_dir=Path(args.plots) if args.plots else None,
                          flight=Path(args.flight) if args.flight else None, vehicle=args.vehicle, publish_conf=conf,
                          commit_state=(args.state or "") if args.commit else None)
        if args.command == "aging":
            from .agingcli import aging_command

            return aging_command(args.serial, state=args.state, export=args.export, replace=args.replace,
                                 as_json=args.json)
        if args.command == "validate":
            from .mission import validate_command

            return validate_command(args.file)
        if args.command == "schema":
            from .mission import schema_command

            return schema_command()
    except UavplanError as exc:
        print(f"uavplan-fleet: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_USAGE  # pragma: no cover - argparse requires a command


if __name__ == "__main__":
    raise SystemExit(main())
