"""Benchmark uavplan against its peers and the physical limit, side by side in one run.

    python -m tools.bench [--quick] [--out DIR] [--seeds N] [--sites N] [--no-plots]

Per problem, in this order so that machine noise hits every method alike: uavplan PSO+SVR and PSO+B-spline
(alternating per seed); OMPL RRT* and BIT* at uavplan's median plan time on that problem and at 1 s, each
followed by minimum snap and repair; pymoo NSGA-II and MOEA/D at uavplan's evaluation count. Every trajectory
is judged by one certificate and scored by one objective function (tools/bench/scoring.py). Writes
``results.md`` (tables), ``results.json`` (raw figures) and PNGs to DIR.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from uavplan import PlannerSettings, minimize
from uavplan.decomposition import WorstCaseDecomposition
from uavplan.fleet.collision import FCLWorld
from uavplan.problem import OBJECTIVES

from . import peers, suite
from .scoring import TrajectoryScorer, greedy_subset_hypervolume, hypervolume, shared_certificate

UAVPLAN = ("svr", "bspline")
MULTI = ("svr", "bspline", "nsga2", "moead")
LABELS = {"svr": "uavplan PSO+SVR", "bspline": "uavplan PSO+B-spline", "rrtstar_med": "RRT* + min-snap (median)",
          "bitstar_med": "BIT* + min-snap (median)", "rrtstar_1s": "RRT* + min-snap (1 s)",
          "bitstar_1s": "BIT* + min-snap (1 s)", "nsga2": "pymoo NSGA-II", "moead": "pymoo MOEA/D (eq. 19)"}


def _finite(x: Any) -> Any:
    if isinstance(x, float | np.floating):  # 6 significant digits keep the file small
        return float(f"{x:.6g}") if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    if isinstance(x, np.ndarray):
        return _finite(x.tolist())
    if isinstance(x, np.integer | np.bool_):
        return x.item()
    return x


def _med(vals: list[Any]) -> float:
    v = [float(x) for x in vals if x is not None and math.isfinite(float(x))]
    return statistics.median(v) if v else math.nan


def _record(traj: Any, bp: suite.BenchProblem, fw: FCLWorld, scorer: TrajectoryScorer, wall_s: float,
            **extra: Any) -> dict[str, Any]:
    """Certificate and objectives of one method's single answer on one problem."""
    rec: dict[str, Any] = {"wall_s": wall_s, **extra, "_traj": traj}
    if traj is None:
        rec.update(certified=False, reasons=extra.get("reasons", ["no trajectory"]), objectives=None)
        return rec
    cert = shared_certificate(traj, bp.problem, fw)
    ev = scorer.score([traj])
    obj = {k: float(ev.objectives[0, j]) for j, k in enumerate(OBJECTIVES)}
    rec.update(certified=cert["ok"], reasons=cert["reasons"], certificate=cert, objectives=obj,
               length_ratio=obj["length"] / bp.lower_bound_m if bp.lower_bound_m else None)
    return rec


def _certified_set(trajs: list[Any], bp: suite.BenchProblem, fw: FCLWorld, scorer: TrajectoryScorer
                   ) -> tuple[np.ndarray, list[int]]:
    """Objectives (n, 5) of the members that pass the shared certificate, and their indices."""
    ok = [i for i, t in enumerate(trajs) if shared_certificate(t, bp.problem, fw)["ok"]]
    if not ok:
        return np.empty((0, 5)), []
    return scorer.score([trajs[i] for i in ok]).objectives, ok


def _evals_to(hist_e: np.ndarray, g: np.ndarray, target: float) -> float:
    hit = np.nonzero(g <= target + 1e-12)[0]
    return float(hist_e[hit[0]]) if hit.size else math.nan


def run_problem(bp: suite.BenchProblem, seeds: list[int], one_second: bool, log: Any) -> dict[str, Any]:
    prob = bp.problem
    fw = FCLWorld(prob.world)
    scorer = TrajectoryScorer(prob)
    runs: dict[str, list[dict[str, Any]]] = {k: [] for k in LABELS if one_second or not k.endswith("_1s")}
    sets: dict[str, list[np.ndarray]] = {k: [] for k in MULTI}
    set_trajs: dict[str, list[list[Any]]] = {k: [] for k in MULTI}
    hist: dict[str, list[dict[str, Any]]] = {k: [] for k in UAVPLAN}
    n_evals: list[int] = []
    # A: uavplan, both path models, alternating
    for seed in seeds:
        for method in UAVPLAN:
            t0 = time.perf_counter()
            res = minimize(prob, seed=seed, planner=PlannerSettings(method=method))
            wall = time.perf_counter() - t0
            sel = res.selected.trajectory if res.selected is not None else None
            rec = _record(sel, bp, fw, scorer, wall, seed=seed, evaluations=res.n_evaluations,
                          pareto_size=len(res.archive), subproblem_bests=len(res.pareto_set),
                          n_samples=res.settings["sampling"]["n_samples"],
                          status=res.status.name, timings_s=res.timings_s,
                          reasons=[res.message] if sel is None else None)
            runs[method].append(rec)
            trajs = [s.trajectory for s in res.archive]  # the front: the external archive, like pymoo's population
            f, idx = _certified_set(trajs, bp, fw, scorer)
            sets[method].append(f)
            set_trajs[method].append([trajs[i] for i in idx])
            h = res.history
            hist[method].append({"evaluations": h.evaluations, "objectives": h.best_objectives[:, 0, :],
                                 "violation": h.best_violation[:, 0],
                                 "final": np.array([s.objectives[k] for s in res.pareto_set
                                                    if s.feasible for k in OBJECTIVES]).reshape(-1, 5)})
            if method == "svr":
                n_evals.append(res.n_evaluations)
    budget = _med([r["wall_s"] for r in runs["svr"]])
    log(f"  uavplan done: median plan {budget:.3f} s")
    # B: OMPL + minimum snap
    budgets = [("med", budget)] + ([("1s", 1.0)] if one_second else [])
    for seed in seeds:
        for tag, b in budgets:
            for planner, key in (("RRTstar", "rrtstar"), ("BITstar", "bitstar")):
                r = peers.ompl_plan(prob, planner, b)
                traj = r.repair.trajectory if r.repair is not None else None
                rec = _record(traj, bp, fw, scorer, r.wall_s, seed=seed, budget_s=b, solve_s=r.solve_s,
                              geometric_length_m=r.path_length_m, notes=r.notes, validity_checks=r.checks,
                              insertions=None if r.repair is None else r.repair.insertions,
                              time_factor=None if r.repair is None else r.repair.time_factor,
                              reasons=r.notes or None, path_xy=r.path[:, :3].round(3).tolist())
                runs[f"{key}_{tag}"].append(rec)
    log("  OMPL done")
    # C: pymoo at uavplan's evaluation count
    for seed, n_ev in zip(seeds, n_evals, strict=True):
        for algo in ("nsga2", "moead"):
            pr = peers.pymoo_run(prob, algo, n_ev, seed)
            ev = peers.make_evaluator(prob)
            trajs = [ev.trajectory(x) for x in pr.x]
            f, idx = _certified_set(trajs, bp, fw, scorer)
            sets[algo].append(f)
            set_trajs[algo].append([trajs[i] for i in idx])
            runs[algo].append({"seed": seed, "wall_s": pr.wall_s, "evaluations": pr.evaluations,
                               "set_size": len(trajs), "certified_in_set": len(idx)})
    log("  pymoo done")
    # common normalisation of every certified final set of this problem (all methods, all seeds)
    allf = np.vstack([f for k in MULTI for f in sets[k] if f.size]) if any(
        f.size for k in MULTI for f in sets[k]) else np.empty((0, 5))
    ideal = allf.min(axis=0) if allf.size else np.zeros(5)
    nadir = allf.max(axis=0) if allf.size else np.ones(5)
    span = np.where(nadir - ideal > 1e-12 * np.maximum(np.abs(nadir), 1e-30), nadir - ideal, 1.0)
    dec = WorstCaseDecomposition(prob.weighting.alpha)
    pref = np.asarray(prob.weighting.preference)
    for k in MULTI:
        for i, f in enumerate(sets[k]):
            rec = runs[k][i]
            rec["hypervolume"] = hypervolume((f - ideal) / span) if f.size else 0.0
            if k in ("nsga2", "moead"):  # the same with at most as many members as uavplan's set
                rec["hypervolume_best_m"] = greedy_subset_hypervolume((f - ideal) / span, int(runs["svr"][i].get(
                    "pareto_size", 8))) if f.size else 0.0
            rec["certified_set"] = ((f - ideal) / span).round(4).tolist() if i == 0 else None
            if k in ("nsga2", "moead"):  # their single answer: the certified member best for the preference
                if f.size:
                    j = int(np.argmin(dec((f - ideal) / span, pref)))
                    rec.update(_record(set_trajs[k][i][j], bp, fw, scorer, rec["wall_s"], **{
                        kk: rec[kk] for kk in ("seed", "evaluations", "set_size", "certified_in_set",
                                               "hypervolume", "hypervolume_best_m", "certified_set")}))
                else:
                    rec.update(certified=False, reasons=["no certified member in the final set"], objectives=None)
    # convergence of the preference subproblem under one normalisation: SVR versus B-spline
    fin = np.vstack([h["final"] for k in UAVPLAN for h in hist[k] if h["final"].size] or [np.zeros((1, 5))])
    c_ideal, c_nadir = fin.min(axis=0), fin.max(axis=0)
    c_span = np.where(c_nadir - c_ideal > 0, c_nadir - c_ideal, 1.0)
    conv: dict[str, Any] = {"svr_evals_to_target": [], "bspline_evals_to_target": [], "svr_final_g": [],
                            "bspline_final_g": [], "curves": {}}
    for i in range(len(seeds)):
        g = {}
        for k in UAVPLAN:
            hk = hist[k][i]
            gi = dec((hk["objectives"] - c_ideal) / c_span, pref)
            g[k] = np.where(hk["violation"] == 0, gi, np.inf)
        target = max(float(g["svr"][-1]), float(g["bspline"][-1]))
        for k in UAVPLAN:
            conv[f"{k}_evals_to_target"].append(_evals_to(hist[k][i]["evaluations"], g[k], target))
            conv[f"{k}_final_g"].append(float(g[k][-1]))
            if i == 0:
                conv["curves"][k] = {"evaluations": hist[k][i]["evaluations"].tolist(), "g": g[k].tolist()}
    return {"name": bp.name, "tags": bp.tags, "lower_bound_m": bp.lower_bound_m, "upper_bound_m": bp.upper_bound_m,
            "straight_m": bp.straight_m, "n_obstacles": len(prob.world.obstacles), "budget_med_s": budget,
            "ompl_budgets_s": [b for _, b in budgets], "runs": runs, "convergence": conv,
            "normalisation": {"ideal": ideal.tolist(), "nadir": nadir.tolist()}}


# ---- report ----------------------------------------------------------------------------------------------------
def _fmt(x: Any, nd: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    if isinstance(x, float):
        ax = abs(x)
        if ax != 0 and (ax < 1e-2 or ax >= 1e4):
            return f"{x:.2e}"
        return f"{x:.{nd}f}"
    return str(x)


def summarise(problems: list[dict[str, Any]]) -> dict[str, Any]:
    methods = list(problems[0]["runs"])
    agg: dict[str, Any] = {}
    for m in methods:
        recs = [r for p in problems for r in p["runs"][m]]
        cert = [r for r in recs if r.get("certified")]
        per_problem_success = [all(r.get("certified") for r in p["runs"][m]) for p in problems]
        agg[m] = {
            "runs": len(recs), "certified_runs": len(cert), "success_rate": len(cert) / max(len(recs), 1),
            "problems_all_seeds_certified": sum(per_problem_success),
            "median_wall_s": _med([r["wall_s"] for r in recs]),
            "median_length_ratio": _med([r.get("length_ratio") for r in cert]),
            **{f"median_{k}": _med([r["objectives"][k] for r in cert]) for k in OBJECTIVES},
            "median_hypervolume": _med([r.get("hypervolume") for r in recs]) if m in MULTI else None,
        }
    # head to head per problem (medians over seeds)
    def pmed(p: dict[str, Any], m: str, key: str) -> float:
        return _med([r["objectives"][key] if key in OBJECTIVES else r.get(key)
                     for r in p["runs"][m] if r.get("certified") or key in ("wall_s", "hypervolume",
                                                                          "hypervolume_best_m")])

    h2h: dict[str, Any] = {}
    for peer in [m for m in methods if m.startswith(("rrtstar", "bitstar"))]:
        rows = []
        for p in problems:
            rows.append({"problem": p["name"],
                         "svr_success": sum(bool(r.get("certified")) for r in p["runs"]["svr"]),
                         "peer_success": sum(bool(r.get("certified")) for r in p["runs"][peer]),
                         "wall_ratio": pmed(p, "svr", "wall_s") / pmed(p, peer, "wall_s"),
                         **{f"{k}_ratio": pmed(p, "svr", k) / pmed(p, peer, k) for k in ("length", "energy", "time")}})
        h2h[peer] = {"per_problem": rows,
                     "problems_svr_at_least_as_often_certified": sum(r["svr_success"] >= r["peer_success"]
                                                                    for r in rows),
                     "median_wall_ratio": _med([r["wall_ratio"] for r in rows]),
                     **{f"median_{k}_ratio": _med([r[f"{k}_ratio"] for r in rows])
                        for k in ("length", "energy", "time")}}
    hv: dict[str, Any] = {}
    for peer in ("nsga2", "moead"):
        wins = [p["name"] for p in problems if pmed(p, "svr", "hypervolume") >= pmed(p, peer, "hypervolume")]
        wins_m = [p["name"] for p in problems
                  if pmed(p, "svr", "hypervolume") >= pmed(p, peer, "hypervolume_best_m")]
        hv[peer] = {"svr_wins": len(wins), "problems": len(problems),
                    "peer_wins_on": [p["name"] for p in problems if p["name"] not in wins],
                    "svr_wins_vs_peer_best_m": len(wins_m),
                    "median_hv_svr": _med([pmed(p, "svr", "hypervolume") for p in problems]),
                    "median_hv_peer": _med([pmed(p, peer, "hypervolume") for p in problems]),
                    "median_hv_peer_best_m": _med([pmed(p, peer, "hypervolume_best_m") for p in problems])}
    faster = [p["name"] for p in problems
              if _med(p["convergence"]["svr_evals_to_target"]) < _med(p["convergence"]["bspline_evals_to_target"])]
    ties = [p["name"] for p in problems
            if _med(p["convergence"]["svr_evals_to_target"]) == _med(p["convergence"]["bspline_evals_to_target"])]
    better_final = [p["name"] for p in problems
                    if _med(p["convergence"]["svr_final_g"]) < _med(p["convergence"]["bspline_final_g"])]
    conv = {"svr_faster_on": faster, "ties": ties, "problems": len(problems), "svr_better_final_on": better_final,
            "median_evals_ratio_svr_over_bspline": _med([
                _med(p["convergence"]["svr_evals_to_target"]) / _med(p["convergence"]["bspline_evals_to_target"])
                for p in problems])}
    phases: dict[str, Any] = {}
    recs = [r for p in problems for r in p["runs"]["svr"]]
    for k in recs[0]["timings_s"]:
        phases[k] = _med([r["timings_s"][k] for r in recs])
    phases["total_wall"] = _med([r["wall_s"] for r in recs])
    return {"aggregate": agg, "vs_ompl": h2h, "hypervolume": hv, "convergence": conv, "svr_phases_s": phases}


def markdown(problems: list[dict[str, Any]], summary: dict[str, Any], meta: dict[str, Any]) -> str:
    out = ["# uavplan benchmark: peers and the physical limit", "",
           f"Command: `{meta['command']}`; {meta['seeds']} seeds per method and problem; {meta['machine']}; "
           f"{meta['wall_s']:.0f} s wall.", "",
           "Certified = passes the shared certificate (FCL clearance, per-axis speed, rotor torques in "
           "[0, tau_max], flight volume, rest at both ends). Objectives and ratios are medians over the "
           "certified runs; wall time and hypervolume over all runs. len/LB: length over the 2-D shortest "
           "path around the inflated obstacles (fixed-altitude problems only). HV: hypervolume of the certified "
           "final set, normalised per problem over all methods' certified sets (reference 1.1, share of the "
           "box).", "", "## Aggregate", "",
           "| method | certified | problems all seeds certified | median wall s | len/LB | t_f s | energy | "
           "harshness | aging | HV |", "|---|---|---|---|---|---|---|---|---|---|"]
    n_p = len(problems)
    for m, a in summary["aggregate"].items():
        out.append(f"| {LABELS[m]} | {a['certified_runs']}/{a['runs']} ({100 * a['success_rate']:.0f} %) | "
                   f"{a['problems_all_seeds_certified']}/{n_p} | {_fmt(a['median_wall_s'])} | "
                   f"{_fmt(a['median_length_ratio'], 4)} | {_fmt(a['median_time'], 2)} | "
                   f"{_fmt(a['median_energy'], 4)} | "
                   f"{_fmt(a['median_harshness'], 2)} | {_fmt(a['median_aging'])} | {_fmt(a['median_hypervolume'])} |")
    out += ["", "## uavplan PSO+SVR against OMPL + minimum snap (ratios svr / peer of per-problem medians)", "",
            "| peer | problems svr certified at least as often | median wall ratio | median length ratio | "
            "median energy ratio | median t_f ratio |", "|---|---|---|---|---|---|"]
    for peer, h in summary["vs_ompl"].items():
        out.append(f"| {LABELS[peer]} | {h['problems_svr_at_least_as_often_certified']}/{n_p} | "
                   f"{_fmt(h['median_wall_ratio'])} | {_fmt(h['median_length_ratio'], 4)} | "
                   f"{_fmt(h['median_energy_ratio'])} | {_fmt(h['median_time_ratio'])} |")
    hv = summary["hypervolume"]
    out += ["", "## Hypervolume at equal evaluations", ""]
    for peer in ("nsga2", "moead"):
        h = hv[peer]
        out.append(f"- uavplan PSO+SVR >= {LABELS[peer]} on {h['svr_wins']}/{h['problems']} problems (median HV "
                   f"{_fmt(h['median_hv_svr'])} vs {_fmt(h['median_hv_peer'])}); {peer} ahead on: "
                   f"{', '.join(h['peer_wins_on']) or 'none'}. Against the peer's best subset of as many members as "
                   f"uavplan's set (greedy): uavplan >= on {h['svr_wins_vs_peer_best_m']}/{h['problems']} (median "
                   f"{_fmt(h['median_hv_peer_best_m'])}).")
    c = summary["convergence"]
    out += ["", "## SVR versus B-spline convergence (the paper's Fig. 4)", "",
            f"Evaluations until the preference subproblem's best reaches the level both methods end at (median "
            f"over seeds, per problem): SVR needs fewer on {len(c['svr_faster_on'])}/{c['problems']} problems "
            f"(ties {len(c['ties'])}); median ratio SVR / B-spline {_fmt(c['median_evals_ratio_svr_over_bspline'])}. "
            f"SVR ends with the better g on {len(c['svr_better_final_on'])}/{c['problems']}.", "",
            "## uavplan PSO+SVR plan time by phase (median s per plan)", "",
            "| " + " | ".join(summary["svr_phases_s"]) + " |", "|" + "---|" * len(summary["svr_phases_s"]),
            "| " + " | ".join(_fmt(v, 4) for v in summary["svr_phases_s"].values()) + " |", "",
            "## Per problem", "",
            "| problem | tags | LB m | method | certified | wall s | len/LB | t_f s | energy | harshness | aging "
            "| HV |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for p in problems:
        tags = ", ".join(p["tags"].values())
        for m, recs in p["runs"].items():
            cert = [r for r in recs if r.get("certified")]
            def med(k: str, cert: list[dict[str, Any]] = cert) -> float:
                return _med([r["objectives"][k] for r in cert])
            hv = _fmt(_med([r.get("hypervolume") for r in recs])) if m in MULTI else "–"
            out.append(f"| {p['name']} | {tags} | {_fmt(p['lower_bound_m'])} | {LABELS[m]} | {len(cert)}/{len(recs)} | "
                       f"{_fmt(_med([r['wall_s'] for r in recs]))} | "
                       f"{_fmt(_med([r.get('length_ratio') for r in cert]), 4)} | "
                       f"{_fmt(med('time'), 2)} | {_fmt(med('energy'), 4)} | {_fmt(med('harshness'), 2)} | "
                       f"{_fmt(med('aging'))} | {hv} |")
    failures = [(p["name"], m, r.get("seed"), r.get("reasons")) for p in problems for m, recs in p["runs"].items()
                for r in recs if not r.get("certified")]
    out += ["", "## Uncertified runs", ""]
    out += [f"- {n} / {LABELS[m]} / seed {s}: {'; '.join(x for x in (rs or []) if x)[:200]}"
            for n, m, s, rs in failures]
    if not failures:
        out.append("- none")
    return "\n".join(out) + "\n"


def plots(problems: list[dict[str, Any]], bps: dict[str, suite.BenchProblem], out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    colours = {"svr": "C0", "bspline": "C1", "rrtstar_med": "C2", "bitstar_med": "C3", "rrtstar_1s": "C4",
               "bitstar_1s": "C5", "nsga2": "C6", "moead": "C7"}
    show = [p for p in problems if p["name"] in ("paper", "site10", "site15", "site03")][:3] or problems[:1]
    fig, axes = plt.subplots(1, len(show), figsize=(5 * len(show), 4.6), squeeze=False)
    for ax, p in zip(axes[0], show, strict=True):
        bp = bps[p["name"]]
        z = bp.problem.start[2]
        for o in bp.problem.world.obstacles:
            sec = o.cross_section(z)
            for g in getattr(sec, "geoms", [sec]) if sec is not None else []:
                xs, ys = g.exterior.xy
                ax.fill(xs, ys, color="0.7")
        for m in ("svr", "bspline", "rrtstar_med", "bitstar_med", "nsga2", "moead"):
            r = p["runs"].get(m, [{}])[0]
            tr = r.get("_traj")
            if tr is None:
                continue
            pos = tr.positions(np.linspace(0, tr.t_f, 300))
            ax.plot(pos[:, 0], pos[:, 1], color=colours[m], lw=1.2,
                    label=f"{LABELS[m]}{'' if r.get('certified') else ' (not certified)'}")
        ax.plot(*bp.problem.start[:2], "ko")
        ax.plot(*bp.problem.goal[:2], "k*")
        ax.set_aspect("equal")
        ax.set_title(f"{p['name']} ({', '.join(p['tags'].values())})", fontsize=9)
    axes[0][0].legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "paths.png", dpi=70)
    plt.close(fig)
    written.append("paths.png")
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, p in zip(axes, problems[:3], strict=False):
        for k in UAVPLAN:
            c = p["convergence"]["curves"].get(k)
            if c:
                g = np.asarray(c["g"], float)
                ax.plot(c["evaluations"], np.where(np.isfinite(g), g, np.nan), label=LABELS[k])
        ax.set_xlabel("evaluations")
        ax.set_ylabel("best g (preference, common normalisation)")
        ax.set_yscale("log")
        ax.set_title(p["name"], fontsize=9)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "convergence.png", dpi=70)
    plt.close(fig)
    written.append("convergence.png")
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    p = problems[0]
    for m in MULTI:
        f = np.asarray(p["runs"][m][0].get("certified_set") or np.empty((0, 5)), float).reshape(-1, 5)
        if f.size:
            axes[0].scatter(f[:, 0], f[:, 3], s=12, color=colours[m], label=LABELS[m])
            axes[1].scatter(f[:, 2], f[:, 1], s=12, color=colours[m])
    axes[0].set_xlabel("length (normalised)")
    axes[0].set_ylabel("energy (normalised)")
    axes[1].set_xlabel("t_f (normalised)")
    axes[1].set_ylabel("harshness (normalised)")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"certified final sets, {p['name']}, seed {p['runs']['svr'][0]['seed']}", fontsize=9)
    fig.tight_layout()
    fig.savefig(out / "pareto.png", dpi=70)
    plt.close(fig)
    written.append("pareto.png")
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 problems, 1 seed, no 1 s OMPL budget (CI smoke test)")
    ap.add_argument("--out", type=Path, default=Path("tools/bench/out"))
    ap.add_argument("--seeds", type=int, default=None, help="seeds per method and problem (default 5; quick 1)")
    ap.add_argument("--sites", type=int, default=20, help="generated sites besides the paper scenario")
    ap.add_argument("--no-plots", action="store_true")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    seeds = list(range(args.seeds if args.seeds is not None else (1 if args.quick else 5)))
    if not seeds:
        print("run.py: --seeds must be >= 1", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)

    def log(msg: str) -> None:
        print(f"[{time.perf_counter() - t_start:7.1f} s] {msg}", flush=True)

    peers.seed_ompl(12345)
    bps = suite.quick_suite() if args.quick else suite.suite(args.sites)
    minimize(bps[0].problem, seed=0)  # warm imports and caches so that the first timing is not an outlier
    problems = []
    for bp in bps:
        log(f"{bp.name}: {', '.join(bp.tags.values())}, {len(bp.problem.world.obstacles)} obstacles")
        problems.append(run_problem(bp, seeds, one_second=not args.quick, log=log))
    summary = summarise(problems)
    cmd = "python -m tools.bench " + " ".join(argv if argv is not None else sys.argv[1:])
    meta = {"command": cmd.strip(), "seeds": len(seeds), "wall_s": time.perf_counter() - t_start,
            "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"}
    bpd = {bp.name: bp for bp in bps}
    if not args.no_plots:
        meta["plots"] = plots(problems, bpd, args.out)
    for p in problems:
        for recs in p["runs"].values():
            for r in recs:
                r.pop("_traj", None)
    (args.out / "results.md").write_text(markdown(problems, summary, meta))
    (args.out / "results.json").write_text(json.dumps(_finite({"meta": meta, "summary": summary,
                                                               "problems": problems}), separators=(",", ":")))
    log(f"wrote {args.out / 'results.md'} and results.json")
    svr = summary["aggregate"]["svr"]
    print(f"uavplan PSO+SVR certified {svr['certified_runs']}/{svr['runs']}, median len/LB "
          f"{_fmt(svr['median_length_ratio'], 4)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
