"""What is flown is what was certified: plan each site, certify its exports as flown, fly them in the simulator,
and read every export with the tools operators use.

    python -m tools.bench flown [--sites site terrace passage knot canyon grove intersection longshort]
                                [--out DIR] [--workers 2] [--base CHECKOUT] [--no-sim] [--allowance]

For each site (the bundled ``missions/site.yaml`` and the sites in ``tools/bench/sites/``: an urban canyon, a
dense grove, an 8-vehicle intersection, a 200 m route with a 2.5 m hop, a terrace whose flight volume starts
1.5 m above the ground, a 3 m passage between walls flown both ways, a knot of crossing and head-on pairs): plan
and deliver (``uavplan-fleet plan``'s pipeline), then

- the mission-file coverage: the share of vehicles whose setpoint streams certify that also get a certified
  mission file; every refusal with the forms its search tried (``summary.json`` ``flown``);
- the as-flown certificate: the smallest clearance of a flown mission beyond the safety radius plus its
  allowance; the fleet's separation as flown;
- ``uavplan-fleet simulate``'s flights (rotorpy): every setpoint stream, then every mission file (setpoint
  streams where refused), all vehicles on one clock: violations, max tracking error, the largest deviation
  beyond the allowance that applies there, smallest flown clearance (full safety radius) and separation, and
  each vehicle's flight time (start to arrival) as a mission against its setpoint stream's;
- pymavlink's ``mavlogdump.py`` (message counts), ``mavsummarize.py`` (start time), ``mavtogpx.py`` (points) on
  every ``.tlog``, and MAVSDK's ``mission_raw.import_qgroundcontrol_mission`` on every ``.plan`` (item count).

``--base CHECKOUT`` also plans every site with that checkout's code (e.g. the previous main; its own
``uavplan-fleet plan`` in a subprocess run from inside it, this tree's site files), in this session, for its
coverage, and times ``uavplan-fleet plan missions/site.yaml`` with both (``--timing-runs``, default 1; 0: no
timing). ``--allowance`` flies the grid of :mod:`tools.bench.allowance` (the model's allowance against the
simulator). Writes ``flown.json`` and ``flown.md`` to ``--out`` (default tools/bench/out/flown).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
SITES = {"site": ROOT / "missions" / "site.yaml", **{p.stem: p for p in sorted((ROOT / "tools" / "bench" /
                                                                               "sites").glob("*.yaml"))}}
START = datetime(2026, 5, 1, 9, 30, 0, tzinfo=UTC)


def _tool(name: str, *args: str) -> str:
    exe = shutil.which(name, path=str(Path(sys.executable).parent)) or shutil.which(name)
    if exe is None:
        raise RuntimeError(f"{name} not found (pymavlink installs it)")
    proc = subprocess.run([sys.executable, exe, *args], capture_output=True, text=True, timeout=600,
                          env={**os.environ, "TZ": "UTC"})
    if proc.returncode != 0:
        raise RuntimeError(f"{name} {' '.join(args)}: {proc.stderr.strip()[-300:]}")
    return proc.stdout


def read_with_tools(folder: Path) -> dict[str, Any]:
    """pymavlink's tools on every .tlog and MAVSDK's importer on every .plan."""
    out: dict[str, Any] = {"tlogs": {}, "plans": {}}
    for tlog in sorted(folder.glob("*.tlog")):
        counts: dict[str, int] = {}
        for line in _tool("mavlogdump.py", str(tlog)).splitlines():
            m = re.match(r"^\S+ \S+: (\w+) ", line)
            if m:
                counts[m.group(1)] = counts.get(m.group(1), 0) + 1
        summary = _tool("mavsummarize.py", str(tlog))
        started = re.search(r"Log started at about (.+)", summary)
        gpx = _tool("mavtogpx.py", "--nofixcheck", str(tlog))
        points = re.search(r"with (\d+) points", gpx)
        out["tlogs"][tlog.stem] = {"messages": counts, "started": started.group(1) if started else None,
                                   "gpx_points": int(points.group(1)) if points else 0,
                                   "setpoints": counts.get("SET_POSITION_TARGET_LOCAL_NED", 0)
                                   + counts.get("SET_POSITION_TARGET_GLOBAL_INT", 0)}
        Path(str(tlog) + ".gpx").unlink(missing_ok=True)
    plans = sorted(folder.glob("*.plan"))
    if plans:
        out["plans"] = mavsdk_import(plans)
    return out


def mavsdk_import(plans: list[Path]) -> dict[str, dict[str, Any]]:
    """Item counts of each .plan as MAVSDK imports it, against the file's own, over a loopback link between a
    MAVSDK ground station and a MAVSDK autopilot (the importer needs a connected system)."""
    from mavsdk import Configuration, Mavsdk
    from mavsdk.component_type import ComponentType
    from mavsdk.plugins.mission_raw import MissionRaw

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    autopilot = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    ground = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        autopilot.add_any_connection(f"udpin://127.0.0.1:{port}")
        ground.add_any_connection(f"udpout://127.0.0.1:{port}")
        system = ground.first_autopilot(10.0)
        if system is None:
            raise RuntimeError("MAVSDK: no autopilot appeared on the loopback link")
        raw = MissionRaw(system)
        out: dict[str, dict[str, Any]] = {}
        for p in plans:
            items = raw.import_qgroundcontrol_mission(str(p)).mission_items
            out[p.stem] = {"imported": len(items), "in_file": len(json.loads(p.read_text())["mission"]["items"]),
                           "commands": [int(m.command) for m in items]}
        return out
    finally:
        ground.destroy()
        autopilot.destroy()


def bench_site(name: str, path: Path, out: Path, *, workers: int, simulate_too: bool) -> dict[str, Any]:
    from uavplan.fleet.mission import load_mission
    from uavplan.fleet.pipeline import plan_and_deliver
    from uavplan.fleet.simulate import load_exports, simulate

    folder = out / name
    folder.mkdir(parents=True, exist_ok=True)
    mission = load_mission(str(path))
    t0 = time.perf_counter()
    outcome = plan_and_deliver(mission, workers=workers, out_dir=folder, start_at=START)
    plan_s = time.perf_counter() - t0
    s = outcome.summary
    row: dict[str, Any] = {"site": name, "vehicles": len(s.vehicles), "success": s.success, "plan_s": plan_s,
                           "timings_s": s.timings_s, "plan_min_separation_m": s.min_separation_margin_m,
                           "plan_min_clearance_m": min((v.min_clearance_m for v in s.vehicles
                                                        if v.min_clearance_m is not None), default=None),
                           "route_lengths_m": {v.id: v.figure("length_m") for v in s.vehicles}}
    if not s.success or s.flown is None:
        row["messages"] = list(s.messages) + [f"{v.id}: {v.message}" for v in s.uncertified]
        return row
    fv = s.flown.vehicles
    files = [v.mission_file for v in fv.values() if v.mission_file.certified]
    row["coverage"] = coverage(s.to_json())
    row["flown"] = {
        "mission_files": len(files), "layered": sum(1 for f in files if f.layer_m),
        "refused": {k: v.mission_file.refused for k, v in fv.items() if not v.mission_file.certified},
        "forms": {k: v.mission_file.form for k, v in fv.items()},
        "attempts": {k: len(v.mission_file.attempts) for k, v in fv.items()},
        "min_clearance_m": min((f.min_clearance_m for f in files if f.min_clearance_m is not None), default=None),
        "min_separation_margin_m": s.flown.min_separation_margin_m, "messages": list(s.flown.messages),
        "tolerance_m": {k: v.mission_file.tolerance_m for k, v in fv.items()},
        "nominal_flight_time_s": {k: v.mission_file.flight_time_s for k, v in fv.items()},
        "plan_t_f_s": {v.id: v.figure("t_f_s") for v in s.vehicles},
        "system_ids": {k: v.system_id for k, v in fv.items()}}
    row["tools"] = read_with_tools(folder)
    if simulate_too:
        t0 = time.perf_counter()
        report = simulate(load_exports(folder), scenarios=("setpoints", "missions"), workers=workers)
        sim: dict[str, Any] = {"simulate_s": time.perf_counter() - t0, "violations": report.violations}
        for scenario in ("setpoints", "missions"):
            vs = [v for v in report.vehicles if v.scenario == scenario]
            ps = [p for p in report.pairs if p.scenario == scenario]
            sim[scenario] = {
                "max_tracking_error_m": max(v.max_tracking_error_m for v in vs),
                "max_model_deviation_m": max(v.max_model_deviation_m for v in vs),
                "deviation_within_allowance": all(v.model_excess_m <= 0 for v in vs),
                "worst_deviation": max(((v.vehicle, v.flew, v.max_model_deviation_m, v.allowance_m,
                                         v.model_excess_m) for v in vs), key=lambda x: x[4]),
                "flight_time_s": {v.vehicle: v.flight_time_s for v in vs},
                "min_clearance_m": min(v.min_clearance_m for v in vs),
                "min_separation_margin_m": min((p.min_separation_margin_m for p in ps), default=None),
                "flew": {v.vehicle: v.flew for v in vs}}
        sp, mi = sim["setpoints"]["flight_time_s"], sim["missions"]["flight_time_s"]
        sim["flight_time_ratio"] = {k: mi[k] / sp[k] for k in sp if sim["missions"]["flew"][k] == "mission"
                                    and sp[k] and sp[k] == sp[k] and mi[k] == mi[k]}
        row["simulate"] = sim
    return row


def coverage(summary: dict[str, Any]) -> dict[str, Any]:
    """Of the vehicles whose plans (setpoint streams) certify, how many also get a certified mission file, from
    a run's ``summary.json`` (any version that has ``flown``)."""
    certified = [v["id"] for v in summary.get("vehicles", []) if v.get("certified")]
    flown = (summary.get("flown") or {}).get("vehicles", {})
    files = [k for k in certified if (flown.get(k) or {}).get("mission_file", {}).get("certified")]
    return {"setpoints": len(certified), "mission_files": len(files),
            "refused": {k: (flown.get(k) or {}).get("mission_file", {}).get("refused") for k in certified
                        if k not in files}}


def base_coverage(checkout: Path, name: str, path: Path, out: Path) -> dict[str, Any]:
    """Plan one site with another checkout's code (its own command line, run from inside it) and read the
    coverage of its summary."""
    root = checkout.resolve()
    folder = (out / f"base-{name}").resolve()
    shutil.rmtree(folder, ignore_errors=True)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "plan", str(path.resolve()), "-o", str(folder),
                           "--no-publish", "--start-at", START.isoformat().replace("+00:00", "Z")],
                          capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(root)}, cwd=root,
                          timeout=3600)
    wall = time.perf_counter() - t0
    summary = folder / "summary.json"
    if not summary.is_file():
        return {"site": name, "exit": proc.returncode, "error": proc.stderr.strip()[-400:], "plan_s": wall}
    return {"site": name, "exit": proc.returncode, "plan_s": wall,
            **coverage(json.loads(summary.read_text()))}


def time_plan(checkout: Path | None, out: Path) -> float:
    """Wall time (s) of one ``uavplan-fleet plan missions/site.yaml --no-publish`` with ``checkout``'s code (run
    from inside it: ``python -m`` puts the working folder first on the path, so its uavplan is the one imported)."""
    root = ROOT if checkout is None else checkout.resolve()
    env = {**os.environ, "PYTHONPATH": str(root)}
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "plan", str(root / "missions" / "site.yaml"),
                           "-o", str(out.resolve()), "--no-publish"], capture_output=True, text=True, env=env,
                          cwd=root, timeout=1800)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"plan with {root} failed: {proc.stderr.strip()[-400:]}")
    used = "flown" in json.loads((out / "summary.json").read_text())
    if used != (checkout is None):
        raise RuntimeError(f"plan with {root} did not run that checkout's code")
    return wall


def markdown(rows: list[dict[str, Any]], timing: dict[str, Any] | None, base: list[dict[str, Any]] | None = None,
             allowance: dict[str, Any] | None = None) -> str:
    def f(x: Any, d: int = 3) -> str:
        return "-" if x is None else f"{x:.{d}f}" if isinstance(x, float) else str(x)

    lines = ["# Flown benchmark (`python -m tools.bench flown`)", ""]
    by_base = {b["site"]: b for b in base or []}
    cov = [r.get("coverage") or {} for r in rows]
    got, of = sum(c.get("mission_files", 0) for c in cov), sum(c.get("setpoints", 0) for c in cov)
    b_got, b_of = sum(b.get("mission_files", 0) for b in base or []), sum(b.get("setpoints", 0) for b in base or [])
    lines += [f"Mission-file coverage (vehicles whose setpoint streams certify that also get a certified mission "
              f"file): **{got} of {of} ({100 * got / max(of, 1):.0f} %)**" + (
                  "" if not base else f"; the base checkout, same sites, same session: {b_got} of {b_of} "
                                      f"({100 * b_got / max(b_of, 1):.0f} %)"), ""]
    lines += ["| site | vehicles | plan s | mission files | base | flown cert. min clear. m | flown cert. min sep. m | "
              "sim violations | sim max track. m (sp / mis) | worst beyond allowance m | sim min clear. m (sp / mis) | "
              "sim min sep. m (sp / mis) |", "|" + "---|" * 12]
    for r in rows:
        fl, sim, c = r.get("flown") or {}, r.get("simulate") or {}, r.get("coverage") or {}
        sp, mi = sim.get("setpoints") or {}, sim.get("missions") or {}
        b = by_base.get(r["site"])
        b_cov = "-" if b is None else f"{b.get('mission_files', '-')} / {b.get('setpoints', '-')}"
        dev = "-" if not sim else f"{mi['worst_deviation'][4]:+.3f} ({mi['worst_deviation'][0]})"
        lines.append(f"| {r['site']} | {r['vehicles']} | {f(r['plan_s'], 1)} | "
                     f"{c.get('mission_files', '-')} / {c.get('setpoints', '-')} | "
                     f"{b_cov} | "
                     f"{f(fl.get('min_clearance_m'))} | {f(fl.get('min_separation_margin_m'))} | "
                     f"{len(sim['violations']) if sim else '-'} | {f(sp.get('max_tracking_error_m'))} / "
                     f"{f(mi.get('max_tracking_error_m'))} | {dev} | {f(sp.get('min_clearance_m'))} / "
                     f"{f(mi.get('min_clearance_m'))} | {f(sp.get('min_separation_margin_m'))} / "
                     f"{f(mi.get('min_separation_margin_m'))} |")
    lines += ["", "Flight time (mission start to arrival at the goal) of each exported mission file against its "
                  "setpoint stream's: the plan's t_f, the mission's nominal flight under the autopilot model, and "
                  "both as flown in the simulator (ratio: simulated mission / simulated stream).", "",
              "| site | vehicle | form | plan t_f s | nominal s | sim stream s | sim mission s | ratio |",
              "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        fl, sim = r.get("flown") or {}, r.get("simulate") or {}
        for k, form in (fl.get("forms") or {}).items():
            if form is None:
                continue
            sp = ((sim.get("setpoints") or {}).get("flight_time_s") or {}).get(k)
            mi = ((sim.get("missions") or {}).get("flight_time_s") or {}).get(k)
            ratio = (sim.get("flight_time_ratio") or {}).get(k)
            lines.append(f"| {r['site']} | {k} | {form} | {f(fl['plan_t_f_s'].get(k), 1)} | "
                         f"{f(fl['nominal_flight_time_s'].get(k), 1)} | {f(sp, 1)} | {f(mi, 1)} | {f(ratio, 2)} |")
    lines += ["", "Exports read by the operators' tools:", ""]
    for r in rows:
        tools = r.get("tools")
        if not tools:
            continue
        ok_gpx = all(t["gpx_points"] == t["setpoints"] for t in tools["tlogs"].values())
        ok_plan = all(p["imported"] == p["in_file"] for p in tools["plans"].values())
        starts = sorted({t["started"] for t in tools["tlogs"].values()})
        counts = ", ".join(f"{k} {v['imported']}/{v['in_file']}" for k, v in tools["plans"].items())
        lines.append(f"- {r['site']}: {len(tools['tlogs'])} tlogs, mavsummarize start {starts}, every GPX has every "
                     f"setpoint: {ok_gpx}; {len(tools['plans'])} .plan files, MAVSDK imports every item: {ok_plan} "
                     f"({counts})")
    lines += ["", "Mission-file decisions (one line per vehicle, as the console prints them):", ""]
    for r in rows:
        for m in (r.get("flown") or {}).get("messages", []):
            lines.append(f"- {r['site']}: {m}")
    if base:
        lines += ["", "Refusals of the base checkout:", ""]
        for b in base:
            for k, why in (b.get("refused") or {}).items():
                lines.append(f"- {b['site']}: {k}: {why}")
    if allowance:
        lines += ["", f"The model's allowance against the simulator (`--allowance`): {allowance['cases']} missions, "
                      f"the model holds for {allowance['model_holds']}, {allowance['within_allowance']} of them within "
                      f"their allowance at every sample (worst {allowance['worst_excess_m']:+.3f} m beyond it); "
                      f"{allowance['refused_and_diverged']} of the refused stray more than 1 m "
                      f"(tools/bench/out/flown/allowance.md)."]
    if timing:
        lines += ["", f"Plan time of missions/site.yaml, alternating runs in this session: ratios (this / base) "
                      f"{', '.join(f'{r:.3f}' for r in timing['ratios'])}; median base {timing['base_s']:.1f} s, "
                      f"this branch {timing['this_s']:.1f} s"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sites", nargs="*", default=list(SITES), choices=list(SITES))
    ap.add_argument("--out", default=str(ROOT / "tools" / "bench" / "out" / "flown"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--base", default=None, help="a checkout (e.g. of main) to plan every site with, for its "
                                                 "coverage, and to time the bundled site's plan against")
    ap.add_argument("--timing-runs", type=int, default=1, help="alternating base/this runs of the timing (default 1)")
    ap.add_argument("--timing-only", action="store_true", help="only the plan-time comparison")
    ap.add_argument("--no-sim", action="store_true", help="skip the simulator")
    ap.add_argument("--allowance", action="store_true", help="also fly the allowance grid (tools.bench.allowance)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    timing: dict[str, Any] | None = None
    if args.base and args.timing_runs > 0:
        ratios, bases, theirs = [], [], []
        for k in range(args.timing_runs):
            base_s = time_plan(Path(args.base), out / f"timing-base-{k}")
            this_s = time_plan(None, out / f"timing-this-{k}")
            bases.append(base_s)
            theirs.append(this_s)
            ratios.append(this_s / base_s)
            print(f"plan time missions/site.yaml: base {base_s:.1f} s, this {this_s:.1f} s, ratio {ratios[-1]:.3f}",
                  flush=True)
        timing = {"base_s": sorted(bases)[len(bases) // 2], "this_s": sorted(theirs)[len(theirs) // 2],
                  "ratio": sorted(ratios)[len(ratios) // 2], "ratios": ratios}
        if args.timing_only:
            (out / "timing.json").write_text(json.dumps(timing, indent=2))
            return 0
    base: list[dict[str, Any]] | None = None
    if args.base:
        base = []
        for name in args.sites:
            b = base_coverage(Path(args.base), name, SITES[name], out)
            base.append(b)
            print(f"== base {name}: {b.get('mission_files')} of {b.get('setpoints')} mission files "
                  f"(exit {b['exit']}, {b['plan_s']:.1f} s)", flush=True)
    rows = []
    for name in args.sites:
        print(f"== {name}", flush=True)
        row = bench_site(name, SITES[name], out, workers=args.workers, simulate_too=not args.no_sim)
        rows.append(row)
        print(json.dumps({k: row.get(k) for k in ("success", "plan_s", "coverage", "simulate")}, default=str)[:2000],
              flush=True)
    allowance = None
    if args.allowance:
        from .allowance import run as run_allowance

        allowance = run_allowance(out)
    (out / "flown.json").write_text(json.dumps({"rows": rows, "timing": timing, "base": base,
                                                "allowance": allowance}, indent=2, default=str))
    (out / "flown.md").write_text(markdown(rows, timing, base, allowance))
    print(markdown(rows, timing, base, allowance))
    return 0 if all(r["success"] and not (r.get("simulate") or {}).get("violations") for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
