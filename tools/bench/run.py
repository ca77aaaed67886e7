"""Benchmark uavplan against its peers and the physical limit, side by side in one run.

    python -m tools.bench [--quick] [--out DIR] [--seeds N] [--sites N] [--no-plots] [--no-ocp] [--moead]

Per problem, in this order so that machine noise hits every method alike: uavplan PSO+SVR and PSO+B-spline
(alternating per seed); the physical limit (the minimum-time OCP of tools/bench/ocp.py, warm-started from
uavplan's time-weighted plan, on fixed-altitude problems; not with --quick); OMPL RRT* and BIT* at uavplan's
median plan time on that problem and at 1 s, each followed by minimum snap and repair; pymoo NSGA-II,
NSGA-III, AGE-MOEA2 and SMS-EMOA (and MOEA/D with --moead) at uavplan's evaluation count. Every trajectory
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

from uavplan import PlannerSettings, Weighting, minimize
from uavplan.decomposition import WorstCaseDecomposition
from uavplan.errors import InfeasibleError
from uavplan.fleet.collision import FCLWorld
from uavplan.io.atomic import finite
from uavplan.problem import OBJECTIVES

from . import ocp, peers, suite
from .scoring import TrajectoryScorer, greedy_subset_hypervolume, hypervolume, shared_certificate

UAVPLAN = ("svr", "bspline")
OCP_INTERVALS = 100
PYMOO = ("nsga2", "nsga3", "agemoea2", "smsemoa")
"""The pymoo peers of every run (MOEA/D only with --moead: it is slow and was never close)."""
MULTI = ("svr", "bspline", *PYMOO, "moead")
LABELS = {"svr": "uavplan PSO+SVR", "bspline": "uavplan PSO+B-spline", "rrtstar_med": "RRT* + min-snap (median)",
          "bitstar_med": "BIT* + min-snap (median)", "rrtstar_1s": "RRT* + min-snap (1 s)",
          "bitstar_1s": "BIT* + min-snap (1 s)", "nsga2": "pymoo NSGA-II", "nsga3": "pymoo NSGA-III",
          "agemoea2": "pymoo AGE-MOEA2", "smsemoa": "pymoo SMS-EMOA", "moead": "pymoo MOEA/D (eq. 19)"}


def _finite(x: Any) -> Any:
    return finite(x, 6)  # 6 significant digits keep the file small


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


def _physical_limit(prob: Any, fw: FCLWorld, time_weighted: list[dict[str, Any]], with_ocp: bool, log: Any
                    ) -> dict[str, Any]:
    """The OCP's time-optimal limit, warm-started from the first certified time-weighted plan, and each
    time-weighted plan's ratio to it (into ``time_weighted``, which loses its trajectories here)."""
    limit: dict[str, Any] = {"supported": ocp.supported(prob) is None, "ran": False}
    warm = next((r["_traj"] for r in time_weighted if r["certified"]), None)
    if with_ocp and limit["supported"] and warm is not None:
        o = ocp.solve(prob, warm, n_intervals=OCP_INTERVALS,
                      certifier=lambda tr: (lambda c: (c["ok"], c["reasons"]))(shared_certificate(tr, prob, fw)))
        limit.update(ran=True, converged=o.converged, status=o.status, certified=o.certified,
                     t_f_optimum_s=o.t_f_optimum_s, t_f_s=o.t_f_s, stretch=o.stretch, wall_s=o.wall_s,
                     n_intervals=o.n_intervals, reasons=o.reasons, notes=o.notes,
                     warm_start_t_f_s=float(warm.t_f))
        log(f"  OCP: {o.status}, t_f* {o.t_f_optimum_s:.4f} s, certified {o.certified} "
            f"(x {o.stretch}) in {o.wall_s:.1f} s")
    elif not limit["supported"]:
        limit["reasons"] = [ocp.supported(prob)]
    for r in time_weighted:
        r.pop("_traj", None)
        ok = limit.get("certified") and r["certified"]
        r["ratio_to_limit"] = r["t_f_s"] / limit["t_f_s"] if ok else None
    return limit


def run_problem(bp: suite.BenchProblem, seeds: list[int], one_second: bool, log: Any, *, with_ocp: bool = True,
                pymoo_algos: tuple[str, ...] = PYMOO) -> dict[str, Any]:
    prob = bp.problem
    fw = FCLWorld(prob.world)
    scorer = TrajectoryScorer(prob)
    multi = ("svr", "bspline", *pymoo_algos)
    runs: dict[str, list[dict[str, Any]]] = {k: [] for k in LABELS if (one_second or not k.endswith("_1s")) and (
        k in multi or k not in MULTI)}
    sets: dict[str, list[np.ndarray]] = {k: [] for k in multi}
    set_trajs: dict[str, list[list[Any]]] = {k: [] for k in multi}
    time_weighted: list[dict[str, Any]] = []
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
                try:  # the time-weighted selection from the same run: what the physical limit is compared with
                    tw = res.select(Weighting.favouring("time")).trajectory
                    cert = shared_certificate(tw, prob, fw)
                    time_weighted.append({"seed": seed, "t_f_s": tw.t_f, "certified": cert["ok"],
                                          "reasons": cert["reasons"], "_traj": tw})
                except InfeasibleError as e:
                    time_weighted.append({"seed": seed, "t_f_s": None, "certified": False, "reasons": [str(e)]})
    budget = _med([r["wall_s"] for r in runs["svr"]])
    log(f"  uavplan done: median plan {budget:.3f} s")
    limit = _physical_limit(prob, fw, time_weighted, with_ocp, log)
    # B: OMPL + minimum snap
    budgets = [("med", budget)] + ([("1s", 1.0)] if one_second else [])
    for seed in seeds:
        for tag, b in budgets:
            for planner, key in (("RRTstar", "rrtstar"), ("BITstar", "bitstar")):
                om = peers.ompl_plan(prob, planner, b)
                traj = om.repair.trajectory if om.repair is not None else None
                rec = _record(traj, bp, fw, scorer, om.wall_s, seed=seed, budget_s=b, solve_s=om.solve_s,
                              geometric_length_m=om.path_length_m, notes=om.notes, validity_checks=om.checks,
                              insertions=None if om.repair is None else om.repair.insertions,
                              time_factor=None if om.repair is None else om.repair.time_factor,
                              reasons=om.notes or None, path_xy=om.path[:, :3].round(3).tolist())
                runs[f"{key}_{tag}"].append(rec)
    log("  OMPL done")
    # C: pymoo at uavplan's evaluation count
    for seed, n_ev in zip(seeds, n_evals, strict=True):
        for algo in pymoo_algos:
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
    allf = np.vstack([f for k in multi for f in sets[k] if f.size]) if any(
        f.size for k in multi for f in sets[k]) else np.empty((0, 5))
    ideal = allf.min(axis=0) if allf.size else np.zeros(5)
    nadir = allf.max(axis=0) if allf.size else np.ones(5)
    span = np.where(nadir - ideal > 1e-12 * np.maximum(np.abs(nadir), 1e-30), nadir - ideal, 1.0)
    dec = WorstCaseDecomposition(prob.weighting.alpha)
    pref = np.asarray(prob.weighting.preference)
    for k in multi:
        for i, f in enumerate(sets[k]):
            rec = runs[k][i]
            rec["hypervolume"] = hypervolume((f - ideal) / span) if f.size else 0.0
            if k in pymoo_algos:  # the same with at most as many members as uavplan's set
                rec["hypervolume_best_m"] = greedy_subset_hypervolume((f - ideal) / span, int(runs["svr"][i].get(
                    "pareto_size", 8))) if f.size else 0.0
            rec["certified_set"] = ((f - ideal) / span).round(4).tolist() if i == 0 else None
            if k in pymoo_algos:  # their single answer: the certified member best for the preference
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
            "time_weighted": time_weighted, "limit": limit,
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
                     "problems_time_at_most_peer": sum(r["time_ratio"] <= 1.0 for r in rows),
                     "problems_energy_at_most_peer": sum(r["energy_ratio"] <= 1.0 for r in rows),
                     "problems_both_at_most_peer": sum(r["time_ratio"] <= 1.0 and r["energy_ratio"] <= 1.0
                                                       for r in rows),
                     "problems_svr_at_least_as_often_certified": sum(r["svr_success"] >= r["peer_success"]
                                                                    for r in rows),
                     "median_wall_ratio": _med([r["wall_ratio"] for r in rows]),
                     **{f"median_{k}_ratio": _med([r[f"{k}_ratio"] for r in rows])
                        for k in ("length", "energy", "time")}}
    hv: dict[str, Any] = {}
    pym = [m for m in methods if m in MULTI and m not in UAVPLAN]
    for peer in pym:
        wins = [p["name"] for p in problems if pmed(p, "svr", "hypervolume") >= pmed(p, peer, "hypervolume")]
        wins_m = [p["name"] for p in problems
                  if pmed(p, "svr", "hypervolume") >= pmed(p, peer, "hypervolume_best_m")]
        hv[peer] = {"svr_wins": len(wins), "problems": len(problems),
                    "peer_wins_on": [p["name"] for p in problems if p["name"] not in wins],
                    "svr_wins_vs_peer_best_m": len(wins_m),
                    "median_hv_svr": _med([pmed(p, "svr", "hypervolume") for p in problems]),
                    "median_hv_peer": _med([pmed(p, peer, "hypervolume") for p in problems]),
                    "median_hv_peer_best_m": _med([pmed(p, peer, "hypervolume_best_m") for p in problems])}
    best4 = [m for m in pym if m in PYMOO]
    if best4:
        hv["best_of_pymoo"] = _best_of(problems, best4, pmed)
    limit_rows = []
    for p in problems:
        lim = p.get("limit", {})
        tw = [r for r in p.get("time_weighted", []) if r.get("t_f_s") is not None]
        row = {"problem": p["name"], "supported": lim.get("supported"), "ran": lim.get("ran", False),
               "converged": lim.get("converged"), "certified": lim.get("certified"), "t_f_limit_s": lim.get("t_f_s"),
               "t_f_optimum_s": lim.get("t_f_optimum_s"), "stretch": lim.get("stretch"), "wall_s": lim.get("wall_s"),
               "time_weighted_t_f_s": [r["t_f_s"] for r in tw],
               "ratios": [r["ratio_to_limit"] for r in tw if r.get("ratio_to_limit") is not None]}
        if row["ratios"]:
            row.update(median_ratio=statistics.median(row["ratios"]), max_ratio=max(row["ratios"]),
                       seeds_within_1_05=sum(x <= 1.05 for x in row["ratios"]))
        limit_rows.append(row)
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
    return {"aggregate": agg, "vs_ompl": h2h, "hypervolume": hv, "convergence": conv, "svr_phases_s": phases,
            "limit": limit_rows}


def _wilcoxon(x: list[float], y: list[float]) -> dict[str, Any]:
    """Wilcoxon signed-rank test of paired x - y (two-sided; and one-sided that x is larger)."""
    from scipy.stats import wilcoxon

    d = np.asarray(x, float) - np.asarray(y, float)
    d = d[np.isfinite(d)]
    out: dict[str, Any] = {"n": int(d.size), "median_difference": float(np.median(d)) if d.size else None}
    if d.size and np.any(d != 0):
        out["p_two_sided"] = float(wilcoxon(d).pvalue)
        out["p_greater"] = float(wilcoxon(d, alternative="greater").pvalue)
    return out


def _best_of(problems: list[dict[str, Any]], peers_: list[str], pmed: Any) -> dict[str, Any]:
    """uavplan's hypervolume against the best of several peers per problem (per-problem medians over seeds),
    with paired Wilcoxon tests: over the problems (per-problem medians) and, per problem, over the seeds
    against the best peer of each seed."""
    rows, svr_m, best_m = [], [], []
    for p in problems:
        meds = {k: pmed(p, k, "hypervolume") for k in peers_}
        best = max(meds, key=lambda k: meds[k])
        s = pmed(p, "svr", "hypervolume")
        per_seed_best = [max(p["runs"][k][i].get("hypervolume", 0.0) for k in peers_)
                         for i in range(len(p["runs"]["svr"]))]
        per_seed_svr = [r.get("hypervolume", 0.0) for r in p["runs"]["svr"]]
        rows.append({"problem": p["name"], "svr": s, "best_peer": best, "best_peer_hv": meds[best],
                     "svr_at_least_best": s >= meds[best], "seeds": _wilcoxon(per_seed_svr, per_seed_best)})
        svr_m.append(s)
        best_m.append(meds[best])
    return {"peers": peers_, "per_problem": rows, "svr_wins": sum(r["svr_at_least_best"] for r in rows),
            "problems": len(rows), "over_problems": _wilcoxon(svr_m, best_m),
            "per_peer_over_problems": {k: _wilcoxon(svr_m, [pmed(p, k, "hypervolume") for p in problems])
                                       for k in peers_}}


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
    out += ["", "OMPL problems where uavplan's t_f and energy are each at most the peer's (per-problem medians): " +
            "; ".join(f"{LABELS[peer]}: t_f {h['problems_time_at_most_peer']}/{n_p}, energy "
                      f"{h['problems_energy_at_most_peer']}/{n_p}, both {h['problems_both_at_most_peer']}/{n_p}"
                      for peer, h in summary["vs_ompl"].items()) + "."]
    lim = [r for r in summary.get("limit", []) if r.get("ran")]
    out += ["", "## The physical limit (minimum-time OCP, tools/bench/ocp.py)", "",
            "t_f* certified: the OCP's optimum stretched by the smallest factor that passes the shared "
            "certificate (an upper bound on the limit). uavplan: the time-weighted selection (0.96 on t_f) of "
            "each seed's PSO+SVR run, certified.", "",
            "| problem | OCP status | t_f* s (optimum, stretch) | uavplan time-weighted t_f s per seed | "
            "ratio median | ratio max | seeds <= 1.05 x |", "|---|---|---|---|---|---|---|"]
    for r in lim:
        tfs = ", ".join(_fmt(t, 2) for t in r["time_weighted_t_f_s"])
        status = "certified" if r["certified"] else "converged, not certified" if r["converged"] else "not converged"
        out.append(f"| {r['problem']} | {status} | "
                   f"{_fmt(r['t_f_limit_s'], 3)} ({_fmt(r['t_f_optimum_s'], 4)}, x {r['stretch']}) | {tfs} | "
                   f"{_fmt(r.get('median_ratio'), 3)} | {_fmt(r.get('max_ratio'), 3)} | "
                   f"{r.get('seeds_within_1_05', '–')}/{len(r['time_weighted_t_f_s'])} |")
    skipped = [f"{r['problem']}" for r in summary.get("limit", []) if not r.get("ran")]
    if skipped:
        out.append(f"\nNot posed (3-D, or no certified warm start): {', '.join(skipped)}.")
    hv = summary["hypervolume"]
    out += ["", "## Hypervolume at equal evaluations", ""]
    b4 = hv.get("best_of_pymoo")
    if b4:
        op = b4["over_problems"]
        out.append(f"- uavplan PSO+SVR >= the best of {', '.join(LABELS[k] for k in b4['peers'])} on "
                   f"{b4['svr_wins']}/{b4['problems']} problems (per-problem medians over seeds). Wilcoxon "
                   f"signed-rank over the problems (uavplan minus the best peer): median difference "
                   f"{_fmt(op['median_difference'], 4)}, n = {op['n']}, p two-sided {_fmt(op.get('p_two_sided'), 4)}, "
                   f"p (uavplan larger) {_fmt(op.get('p_greater'), 4)}. Per peer: " + "; ".join(
                       f"{LABELS[k]} median difference {_fmt(w['median_difference'], 4)}, p two-sided "
                       f"{_fmt(w.get('p_two_sided'), 4)}" for k, w in b4["per_peer_over_problems"].items()) + ".")
    for peer in [k for k in hv if k != "best_of_pymoo"]:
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
               "bitstar_1s": "C5", "nsga2": "C6", "moead": "C7", "nsga3": "C8", "agemoea2": "C9",
               "smsemoa": "k"}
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
        for m in ("svr", "bspline", "rrtstar_med", "bitstar_med", *PYMOO, "moead"):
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
    for m in [k for k in MULTI if k in p["runs"]]:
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


def merge(dirs: list[Path], out: Path) -> int:
    """One report from the results.json of several runs (problems in suite order; the plots of the first)."""
    import shutil

    # a run still going has written partial.json after every finished problem
    parts = [json.loads((d / "results.json").read_text()) if (d / "results.json").exists() else
             {**json.loads((d / "partial.json").read_text()), "meta": {"command": f"(partial: {d})", "seeds": None,
                                                                      "wall_s": math.nan, "machine": ""}}
             for d in dirs]
    seen: set[str] = set()
    problems = []
    for part in parts:  # a problem run by two shards counts once (the first)
        for p in part["problems"]:
            if p["name"] not in seen:
                seen.add(p["name"])
                problems.append(p)
    order = {bp: i for i, bp in enumerate(["paper", "corridor", *(f"site{i:02d}" for i in range(100))])}
    problems.sort(key=lambda p: order.get(p["name"], len(order)))
    for p in problems:  # JSON has None for nan; the summary reads floats
        for recs in p["runs"].values():
            for r in recs:
                for k in ("hypervolume", "hypervolume_best_m", "wall_s"):
                    if k in r and r[k] is None:
                        r[k] = math.nan
    summary = summarise(problems)
    metas = [part["meta"] for part in parts]
    meta = {"command": " + ".join(m["command"] for m in metas) + " (merged with --merge)",
            "seeds": next((m["seeds"] for m in metas if m["seeds"]), 0), "machine": metas[0]["machine"],
            "wall_s": max((m["wall_s"] for m in metas if m["wall_s"] is not None), default=math.nan),
            "shards": [str(d) for d in dirs]}
    out.mkdir(parents=True, exist_ok=True)
    for png in ("paths.png", "convergence.png", "pareto.png"):
        if (dirs[0] / png).exists() and dirs[0].resolve() != out.resolve():
            shutil.copy(dirs[0] / png, out / png)
    (out / "results.json").write_text(json.dumps(_finite({"meta": meta, "summary": summary, "problems": problems}),
                                                 separators=(",", ":")))
    (out / "results.md").write_text(markdown(problems, summary, meta))
    print(f"merged {len(problems)} problems from {len(dirs)} runs into {out / 'results.md'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 problems, 1 seed, no 1 s OMPL budget (CI smoke test)")
    ap.add_argument("--out", type=Path, default=Path("tools/bench/out"))
    ap.add_argument("--seeds", type=int, default=None, help="seeds per method and problem (default 5; quick 1)")
    ap.add_argument("--sites", type=int, default=20, help="generated sites besides the paper scenario")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--no-ocp", action="store_true", help="skip the physical-limit OCP (never run with --quick)")
    ap.add_argument("--moead", action="store_true", help="also run pymoo MOEA/D (slow)")
    ap.add_argument("--problems", default=None, help="comma-separated problem names to run (default: all)")
    ap.add_argument("--merge", nargs="+", type=Path, default=None, metavar="DIR",
                    help="combine the results.json of runs over disjoint problem sets (e.g. shards run in parallel) "
                         "into one report in --out, without planning anything")
    args = ap.parse_args(argv)
    if args.merge:
        return merge(args.merge, args.out)
    t_start = time.perf_counter()
    seeds = list(range(args.seeds if args.seeds is not None else (1 if args.quick else 5)))
    if not seeds:
        print("run.py: --seeds must be >= 1", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)

    def log(msg: str) -> None:
        print(f"[{time.perf_counter() - t_start:7.1f} s] {msg}", flush=True)

    peers.seed_ompl(12345)
    if args.quick:
        bps = suite.quick_suite()
    elif args.problems:  # build only what is asked (the generated sites build their meshes)
        want = args.problems.split(",")
        named = {"paper": suite.paper, "corridor": suite.corridor}
        bps = [named[n]() if n in named else suite.generated(int(n.removeprefix("site"))) for n in want]
    else:
        bps = suite.suite(args.sites)
    minimize(bps[0].problem, seed=0)  # warm imports and caches so that the first timing is not an outlier
    problems = []
    for bp in bps:
        log(f"{bp.name}: {', '.join(bp.tags.values())}, {len(bp.problem.world.obstacles)} obstacles")
        problems.append(run_problem(bp, seeds, one_second=not args.quick, log=log,
                                    with_ocp=not (args.quick or args.no_ocp),
                                    pymoo_algos=PYMOO + (("moead",) if args.moead else ())))
        partial = [{**p, "runs": {m: [{k: v for k, v in r.items() if k != "_traj"} for r in recs]
                                  for m, recs in p["runs"].items()}} for p in problems]
        (args.out / "partial.json").write_text(json.dumps(_finite({"problems": partial}), separators=(",", ":")))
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
    (args.out / "results.json").write_text(json.dumps(_finite({"meta": meta, "summary": summary,
                                                               "problems": problems}), separators=(",", ":")))
    (args.out / "results.md").write_text(markdown(problems, summary, meta))
    log(f"wrote {args.out / 'results.md'} and results.json")
    svr = summary["aggregate"]["svr"]
    print(f"uavplan PSO+SVR certified {svr['certified_runs']}/{svr['runs']}, median len/LB "
          f"{_fmt(svr['median_length_ratio'], 4)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
