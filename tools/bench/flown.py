"""What is flown is what was certified: plan each site, certify its exports as flown, fly them in the simulator,
and read every export with the tools operators use.

    python -m tools.bench flown [--sites site canyon grove intersection longshort] [--out DIR] [--workers 2]
                                [--base CHECKOUT] [--no-sim]

For each site (the bundled ``missions/site.yaml`` and the hard sites in ``tools/bench/sites/``): plan and deliver
(``uavplan-fleet plan``'s pipeline), then

- the as-flown certificate: mission files exported, moved to an altitude layer or refused; the smallest
  clearance of a flown mission beyond the safety radius plus its allowance; the fleet's separation as flown;
- ``uavplan-fleet simulate``'s flights (rotorpy): every setpoint stream, then every mission file (setpoint
  streams where refused), all vehicles on one clock: violations, max tracking error, max deviation from the
  certified motion against its allowance, smallest flown clearance (full safety radius) and separation;
- pymavlink's ``mavlogdump.py`` (message counts), ``mavsummarize.py`` (start time), ``mavtogpx.py`` (points) on
  every ``.tlog``, and MAVSDK's ``mission_raw.import_qgroundcontrol_mission`` on every ``.plan`` (item count).

``--base CHECKOUT`` also times ``uavplan-fleet plan missions/site.yaml`` once with that checkout's code (e.g.
unchanged main) and once with this one, in this session, and prints the ratio. Writes ``flown.json`` and
``flown.md`` to ``--out`` (default tools/bench/out/flown).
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
    row["flown"] = {
        "mission_files": len(files), "layered": sum(1 for f in files if f.layer_m),
        "refused": {k: v.mission_file.refused for k, v in fv.items() if not v.mission_file.certified},
        "min_clearance_m": min((f.min_clearance_m for f in files if f.min_clearance_m is not None), default=None),
        "min_separation_margin_m": s.flown.min_separation_margin_m, "messages": list(s.flown.messages),
        "tolerance_m": {k: v.mission_file.tolerance_m for k, v in fv.items()},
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
                "deviation_within_allowance": all(v.max_model_deviation_m <= v.allowance_m for v in vs),
                "worst_deviation": max(((v.vehicle, v.flew, v.max_model_deviation_m, v.allowance_m) for v in vs),
                                       key=lambda x: x[2] - x[3]),
                "min_clearance_m": min(v.min_clearance_m for v in vs),
                "min_separation_margin_m": min((p.min_separation_margin_m for p in ps), default=None),
                "flew": {v.vehicle: v.flew for v in vs}}
        row["simulate"] = sim
    return row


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


def markdown(rows: list[dict[str, Any]], timing: dict[str, Any] | None) -> str:
    def f(x: Any, d: int = 3) -> str:
        return "-" if x is None else f"{x:.{d}f}" if isinstance(x, float) else str(x)

    lines = ["# Flown benchmark (`python -m tools.bench flown`)", "",
             "| site | vehicles | plan s | mission files | layered | refused | flown cert. min clear. m | "
             "flown cert. min sep. m | sim violations | sim max track. m (sp / mis) | max dev. / allowance | "
             "sim min clear. m (sp / mis) | sim min sep. m (sp / mis) |", "|" + "---|" * 13]
    for r in rows:
        fl, sim = r.get("flown") or {}, r.get("simulate") or {}
        sp, mi = sim.get("setpoints") or {}, sim.get("missions") or {}
        dev = "-" if not sim else (f"{f(mi['worst_deviation'][2])} / {f(mi['worst_deviation'][3])} "
                                   f"({mi['worst_deviation'][0]})")
        lines.append(f"| {r['site']} | {r['vehicles']} | {f(r['plan_s'], 1)} | {fl.get('mission_files', '-')} | "
                     f"{fl.get('layered', '-')} | {len(fl.get('refused', {})) if fl else '-'} | "
                     f"{f(fl.get('min_clearance_m'))} | {f(fl.get('min_separation_margin_m'))} | "
                     f"{len(sim['violations']) if sim else '-'} | {f(sp.get('max_tracking_error_m'))} / "
                     f"{f(mi.get('max_tracking_error_m'))} | {dev} | {f(sp.get('min_clearance_m'))} / "
                     f"{f(mi.get('min_clearance_m'))} | {f(sp.get('min_separation_margin_m'))} / "
                     f"{f(mi.get('min_separation_margin_m'))} |")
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
    for r in rows:
        fl = r.get("flown") or {}
        for k, why in fl.get("refused", {}).items():
            lines.append(f"- {r['site']}: {k}: {why}")
        for m in fl.get("messages", []):
            if "the plan's altitude" in m:
                lines.append(f"- {r['site']}: {m}")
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
    ap.add_argument("--base", default=None, help="a checkout (e.g. of main) to time the bundled site's plan against")
    ap.add_argument("--timing-runs", type=int, default=1, help="alternating base/this runs of the timing (default 1)")
    ap.add_argument("--timing-only", action="store_true", help="only the plan-time comparison")
    ap.add_argument("--no-sim", action="store_true", help="skip the simulator")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    timing: dict[str, Any] | None = None
    if args.base:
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
    rows = []
    for name in args.sites:
        print(f"== {name}", flush=True)
        row = bench_site(name, SITES[name], out, workers=args.workers, simulate_too=not args.no_sim)
        rows.append(row)
        print(json.dumps({k: row.get(k) for k in ("success", "plan_s", "flown", "simulate")}, default=str)[:2000],
              flush=True)
    (out / "flown.json").write_text(json.dumps({"rows": rows, "timing": timing}, indent=2, default=str))
    (out / "flown.md").write_text(markdown(rows, timing))
    print(markdown(rows, timing))
    return 0 if all(r["success"] and not (r.get("simulate") or {}).get("violations") for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
