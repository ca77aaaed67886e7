"""``python -m tools.bench timeopt``: time-weighted t_f against the physical limit, at default settings.

    python -m tools.bench timeopt [--seeds 3] [--problems paper,corridor,site00,...] [--ocp] [--mission]
                                  [--limits FILE] [--ompl RESULTS_JSON] [--json FILE]

Per problem and seed: ``minimize(problem, seed=s)`` with every default (retiming included), then the
time-weighted selection (0.96 on t_f, as in the peers benchmark) judged by the shared certificate (FCL
clearance on the original geometry) and divided by the problem's certified minimum-time OCP t_f*. The limits
are read from ``--limits`` (default tools/bench/results/ocp_limits.json, the OCP runs of the peers benchmark:
they do not depend on the planner's version, only on the problem); ``--ocp`` solves them again (CasADi + IPOPT,
up to 120 s each, warm-started from seed 0's time-weighted plan) and writes them back. ``--mission`` also plans
the paper scenario and the corridor from a mission file with a time-only preference and the default planner
settings (``uavplan-fleet plan``, one vehicle, seeds 0..n-1) and compares its t_f with the same limits.
``--ompl`` compares the default (and the time-weighted) selection's t_f and energy, scored by the peers
benchmark's scorer, with the OMPL RRT* and BIT* + minimum-snap runs stored in a peers ``results.json``
(per-problem medians over the certified runs; those runs do not depend on this planner but for the budget of
the "median" variants, uavplan's median plan time, which the retiming changes by a few per cent).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from uavplan import Weighting, minimize
from uavplan.fleet.collision import FCLWorld
from uavplan.obstacles import Sphere, VerticalCylinder
from uavplan.problem import MissionProblem

from . import ocp, suite
from .scoring import TrajectoryScorer, shared_certificate

LIMITS = Path(__file__).parent / "results" / "ocp_limits.json"
OCP_PROBLEMS = ("paper", "corridor", "site00", "site04", "site12", "site13")
"""The problems on which the peers benchmark's OCP certified (site05 and site06 converged, did not certify)."""


def bench_problem(name: str) -> suite.BenchProblem:
    named = {"paper": suite.paper, "corridor": suite.corridor}
    return named[name]() if name in named else suite.generated(int(name.removeprefix("site")))


def mission_document(problem: MissionProblem, seed: int) -> dict[str, Any]:
    """A one-vehicle mission file of ``problem`` (cylinders and spheres) with a time-only preference and the
    default planner settings."""
    obstacles: list[dict[str, Any]] = []
    for o in problem.world.obstacles:
        if isinstance(o, VerticalCylinder):
            obstacles.append({"name": o.name, "cylinder": {"center_xy_m": list(o.center_xy_m),
                                                           "radius_m": o.radius_m}})
        elif isinstance(o, Sphere):
            obstacles.append({"name": o.name, "sphere": {"center_m": list(o.center_m), "radius_m": o.radius_m}})
        else:
            raise ValueError(f"{problem.name}: obstacle {o.name!r} is not a cylinder or a sphere")
    return {"version": 1,
            "site": {"name": problem.name, "origin": {"latitude_deg": 46.6, "longitude_deg": 14.2,
                                                      "altitude_amsl_m": 446.0},
                     "bounds": {"min_enu_m": list(problem.world.bounds_min_m),
                                "max_enu_m": list(problem.world.bounds_max_m)}},
            "obstacles": obstacles,
            "vehicles": [{"id": "uav1", "start": {"position_m": list(problem.start[:3]), "yaw_deg": 0.0},
                          "goal": {"position_m": list(problem.goal[:3]), "yaw_deg": 0.0},
                          "safety_radius_m": problem.safety_radius_m, "fixed_altitude": problem.fixed_altitude,
                          "weighting": {"preference": {"length": 0, "harshness": 0, "time": 1, "energy": 0,
                                                       "aging": 0}}}],
            "planner": {"seed": seed}}


def plan_mission(doc: dict[str, Any]) -> dict[str, Any]:
    """``uavplan-fleet plan`` on ``doc`` in a scratch folder: (certified, t_f s, CPU s of the child)."""
    with tempfile.TemporaryDirectory(prefix="uavplan-timeopt-") as tmp:
        path = Path(tmp) / "mission.json"
        path.write_text(json.dumps(doc))
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "plan", str(path), "-o",
                               str(Path(tmp) / "out"), "--no-publish"], capture_output=True, text=True)
        wall = time.perf_counter() - t0
        summ = Path(tmp) / "out" / "summary.json"
        if proc.returncode != 0 or not summ.exists():
            return {"certified": False, "t_f_s": None, "wall_s": wall, "error": proc.stderr.strip()[-300:]}
        v = json.loads(summ.read_text())["vehicles"][0]
        return {"certified": bool(v["certified"]), "t_f_s": v["t_f_s"], "wall_s": wall}


PEERS = {"rrtstar_med": "RRT* (median budget)", "bitstar_med": "BIT* (median budget)", "rrtstar_1s": "RRT* (1 s)",
         "bitstar_1s": "BIT* (1 s)"}


def compare_ompl(rows: dict[str, Any], peers: dict[str, Any]) -> None:
    """Print, per OMPL peer, on how many problems uavplan's median t_f and energy are each at most the peer's."""
    stored = {p["name"]: p for p in peers["problems"]}
    for sel in ("default", "time-weighted"):
        ours: dict[str, tuple[float, float]] = {}
        for name, row in rows.items():
            if name.startswith("mission:") or name not in stored:
                continue
            if sel == "default":
                pts = [(r["default"]["t_f_s"], r["default"]["energy"]) for r in row["runs"]
                       if r["default"]["certified"]]
            else:
                pts = [(r["t_f_s"], r["time_weighted_energy"]) for r in row["runs"] if r["certified"]]
            if pts:
                ours[name] = (statistics.median(p[0] for p in pts), statistics.median(p[1] for p in pts))
        for key, label in PEERS.items():
            wins_t = wins_e = both = n = 0
            for name, (t, e) in ours.items():
                cert = [r for r in stored[name]["runs"].get(key, []) if r.get("certified")]
                if not cert:
                    continue
                pt = statistics.median(r["objectives"]["time"] for r in cert)
                pe = statistics.median(r["objectives"]["energy"] for r in cert)
                n += 1
                wins_t += t <= pt
                wins_e += e <= pe
                both += t <= pt and e <= pe
            print(f"{sel} selection vs {label} + minimum snap: t_f <= peer on {wins_t}/{n}, energy <= peer on "
                  f"{wins_e}/{n}, both on {both}/{n}", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.bench timeopt", description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--problems", default=",".join(OCP_PROBLEMS))
    ap.add_argument("--ocp", action="store_true", help="solve the OCP again and store its certified t_f")
    ap.add_argument("--mission", action="store_true", help="also plan paper and corridor from a mission file "
                                                           "with a time-only preference")
    ap.add_argument("--limits", type=Path, default=LIMITS)
    ap.add_argument("--ompl", type=Path, default=None, metavar="RESULTS_JSON",
                    help="compare t_f and energy with the OMPL + minimum-snap runs of a peers results.json")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    limits: dict[str, float] = json.loads(args.limits.read_text()) if args.limits.exists() else {}
    names = args.problems.split(",")
    seeds = list(range(args.seeds))
    minimize(suite.paper().problem, seed=0)  # warm imports and caches
    rows: dict[str, Any] = {}
    for name in names:
        bp = bench_problem(name)
        prob = bp.problem
        fw = FCLWorld(prob.world)
        runs = []
        for seed in seeds:
            c0 = time.process_time()
            res = minimize(prob, seed=seed)
            cpu = time.process_time() - c0
            tw = res.select(Weighting.favouring("time"))
            cert = shared_certificate(tw.trajectory, prob, fw)
            sel = res.select()  # the default selection (already made by minimize)
            ev = TrajectoryScorer(prob).score([sel.trajectory, tw.trajectory])
            runs.append({"seed": seed, "t_f_s": tw.trajectory.t_f, "certified": cert["ok"],
                         "default": {"certified": shared_certificate(sel.trajectory, prob, fw)["ok"],
                                     "t_f_s": float(ev.objectives[0, 2]), "energy": float(ev.objectives[0, 3]),
                                     "retimed": sel.retiming is not None},
                         "time_weighted_energy": float(ev.objectives[1, 3]),
                         "retimed": tw.retiming is not None, "swarm_t_f_s": None if tw.retiming is None
                         else tw.retiming.t_f_before_s, "plan_cpu_s": cpu, "_traj": tw.trajectory})
        if args.ocp and ocp.supported(prob) is None:
            warm = next(r["_traj"] for r in runs if r["certified"])

            def judge(tr: Any, prob: MissionProblem = prob, fw: FCLWorld = fw) -> tuple[bool, list[str]]:
                c = shared_certificate(tr, prob, fw)
                return c["ok"], c["reasons"]

            o = ocp.solve(prob, warm, certifier=judge)
            print(f"{name}: OCP {o.status}, t_f* {o.t_f_optimum_s:.4f} s, certified {o.certified} "
                  f"(x {o.stretch}) in {o.wall_s:.1f} s", flush=True)
            if o.certified:
                limits[name] = o.t_f_s
                args.limits.write_text(json.dumps(limits, indent=1, sort_keys=True))
        lim = limits.get(name)
        for r in runs:
            r.pop("_traj")
            r["ratio"] = r["t_f_s"] / lim if lim and r["certified"] else None
        ratios = [r["ratio"] for r in runs if r["ratio"] is not None]
        rows[name] = {"limit_s": lim, "runs": runs, "median_ratio": statistics.median(ratios) if ratios else None,
                      "max_ratio": max(ratios) if ratios else None}
        tfs = ", ".join(f"{r['t_f_s']:.3f}{'' if r['certified'] else ' (not certified)'}" for r in runs)
        swarm = ", ".join(f"{r['swarm_t_f_s']:.3f}" if r["swarm_t_f_s"] else "-" for r in runs)
        med = rows[name]["median_ratio"]
        print(f"{name:9s} limit {lim if lim else float('nan'):.3f} s | time-weighted t_f {tfs} (swarm's own law: "
              f"{swarm}) | ratio median {med if med else float('nan'):.4f}, max "
              f"{rows[name]['max_ratio'] if ratios else float('nan'):.4f}", flush=True)
    if args.mission:
        for name in ("paper", "corridor"):
            prob = bench_problem(name).problem
            lim = limits.get(name)
            mrows = []
            for seed in seeds:
                out = plan_mission(mission_document(prob, seed))
                out["ratio"] = out["t_f_s"] / lim if lim and out["certified"] and out["t_f_s"] else None
                mrows.append(out)
            rows[f"mission:{name}"] = {"limit_s": lim, "runs": mrows}
            print(f"mission file, time-only preference, {name}: t_f "
                  + ", ".join(f"{r['t_f_s']:.3f}" if r["t_f_s"] else f"failed ({r.get('error')})" for r in mrows)
                  + " | ratios " + ", ".join(f"{r['ratio']:.4f}" if r["ratio"] else "-" for r in mrows), flush=True)
    if args.ompl:
        compare_ompl(rows, json.loads(args.ompl.read_text()))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
