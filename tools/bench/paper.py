"""Reproduce the seed paper's Table 2 scenario with PSO+SVR and PSO+B-spline, side by side with its numbers.

    python -m tools.bench paper [--seeds 10] [--out tools/out] [--no-plots]

Prints the must-show checks per seed (dense certification of the balanced, length- and time-weighted
selections), Table 2 next to the paper's figures, the 2-D shortest-path lower bound, plan times and
evaluations; writes Fig. 2/3/4-style PNGs and a JSON of every figure.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from uavplan import DecompositionPSO, MaxIterations, PlannerSettings, Weighting, minimize, vehicle_state
from uavplan.decomposition import WorstCaseDecomposition
from uavplan.problem import OBJECTIVES
from uavplan.pso import DEFAULT_ITERATIONS
from uavplan.scenarios import paper_problem
from uavplan.seeding import shortest_path_bounds

PAPER: dict[str, dict[str, float | None]] = {  # Table 2 of the seed paper
    "bspline": {"length": 11.48325, "violation": 0.00145, "harshness": 0.3318, "energy": 0.0184, "time": None},
    "svr": {"length": 9.4748, "violation": 0.0, "harshness": 0.8003, "energy": 0.0147, "time": 6.5038},
}
VARIANTS = {  # label -> planner settings
    "svr_rest": PlannerSettings(method="svr", time_law="adaptive"),  # the default: hover to hover, adaptive law
    "bspline_rest": PlannerSettings(method="bspline", time_law="adaptive"),
    "svr_cruise": PlannerSettings(method="svr", time_law="cruise"),  # hover to hover, fixed 30 % ramps
    "svr_paper": PlannerSettings(method="svr", time_law="linear"),
    "bspline_paper": PlannerSettings(method="bspline", time_law="linear"),
}


def run(seeds: int, iterations: int, particles: int) -> dict:
    problem = paper_problem()
    lb, ub = shortest_path_bounds(problem.world, problem.start[:2], problem.goal[:2], 2.0, problem.safety_radius_m)
    algo, term = DecompositionPSO(n_particles=particles), MaxIterations(iterations)
    minimize(problem, algo, MaxIterations(2), seed=0)  # warm caches so the first timing is not an outlier
    runs: dict[str, list[dict]] = {k: [] for k in VARIANTS}
    results = {}
    for label, planner in VARIANTS.items():
        for seed in range(seeds):
            t0 = time.perf_counter()
            res = minimize(problem, algo, term, seed=seed, planner=planner)
            wall = time.perf_counter() - t0
            rec: dict = {"seed": seed, "plan_time_s": wall, "evaluations": res.n_evaluations,
                         "status": res.status.name}
            for name, w in (("balanced", None), ("length", Weighting.favouring("length")),
                            ("time", Weighting.favouring("time"))):
                try:
                    sol = res.select(w, certified=planner.time_law != "linear")
                except Exception as exc:  # noqa: BLE001 - reported, not hidden
                    rec[name] = {"error": str(exc)}
                    continue
                cert = sol.certificate
                if cert is None:  # paper-faithful plans are not rest to rest: certify without that claim
                    from uavplan.certificate import certify

                    cert = certify(sol.trajectory, problem)
                rec[name] = {**sol.objectives, "violation": sol.violation,
                             "body_torque_integral": sol.body_torque_integral, "certificate": cert.to_dict()}
            rec["history"] = {"evaluations": res.history.evaluations.tolist(),
                              "objectives": res.history.best_objectives.tolist(),
                              "violation": res.history.best_violation.tolist()}
            runs[label].append(rec)
            if seed == 0:
                results[label] = res
    return {"lower_bound_m": lb, "upper_bound_m": ub, "runs": runs, "_results": results,
            "settings": {"seeds": seeds, "iterations": iterations, "particles": particles}}


def _med(values: list[float]) -> float:
    vals = [v for v in values if v is not None and np.isfinite(v)]
    return statistics.median(vals) if vals else float("nan")


def report(data: dict) -> list[str]:
    lb = data["lower_bound_m"]
    lines = [f"2-D shortest path around the inflated obstacles: lower bound {lb:.4f} m "
             f"(upper {data['upper_bound_m']:.4f} m); paper reports 9.4748 m", ""]
    lines.append("Must-show checks, PSO+SVR rest to rest (dense certification, 1 ms grid):")
    lines.append("seed | sel.   | viol | clear m | max|v| x,y m/s | tau range N m     | pos err m | vel err m/s"
                 " | L/LB   | t_f s | ok")
    fails = 0
    for rec in data["runs"]["svr_rest"]:
        for name in ("balanced", "length", "time"):
            s = rec[name]
            if "error" in s:
                lines.append(f"{rec['seed']:4d} | {name:6s} | {s['error']}")
                fails += 1
                continue
            c = s["certificate"]
            ok = (c["ok"] and s["violation"] == 0.0 and c["max_sample_spacing_m"] <= 0.05
                  and (name != "length" or s["length"] <= 1.03 * lb))
            fails += not ok
            lines.append(
                f"{rec['seed']:4d} | {name:6s} | {s['violation']:.0f}    | {c['min_clearance_m']:.4f}  | "
                f"{c['max_speed_mps'][0]:.3f}, {c['max_speed_mps'][1]:.3f}   | "
                f"[{c['min_rotor_torque_nm']:.4f}, {c['max_rotor_torque_nm']:.4f}] | "
                f"{c['boundary_position_error_m']:.1e}   | {c['boundary_velocity_error_mps']:.1e}     | "
                f"{s['length'] / lb:.4f} | {s['time']:.3f} | {'yes' if ok else 'NO'}")
    lines.append(f"checks failed: {fails}")
    lines.append("")
    cols = ["paper B-spline [2]", "paper PSO+SVR", *data["runs"].keys()]
    rows = [("length", "Length (m)"), ("violation", "Violation"), ("harshness", "Harshness"),
            ("energy", "Energy, rotor tau^T tau"), ("body_torque_integral", "Energy, body torques"),
            ("time", "t_f (s)")]
    lines.append("Table 2 (ours: median over seeds of the balanced selection; *_rest hover to hover with the "
                 "adaptive law, svr_cruise with the fixed 30 % ramps, *_paper paper-faithful SVR/B-spline in time):")
    lines.append(f"{'':24s}" + "".join(f"{c:>20s}" for c in cols))
    for key, label in rows:
        vals = [PAPER["bspline"].get(key), PAPER["svr"].get(key)]
        for runs in data["runs"].values():
            vals.append(_med([r["balanced"].get(key) for r in runs if "error" not in r["balanced"]]))
        lines.append(f"{label:24s}" + "".join(f"{'-':>20s}" if v is None else f"{v:20.5g}" for v in vals))
    for key, label in (("plan_time_s", "plan time (s, median)"), ("evaluations", "evaluations")):
        vals = [None, None] + [_med([r[key] for r in runs]) for runs in data["runs"].values()]
        lines.append(f"{label:24s}" + "".join(f"{'-':>20s}" if v is None else f"{v:20.4f}" for v in vals))
    lines.append(f"{'length-weighted L/LB':24s}{'':40s}" + "".join(
        f"{_med([r['length']['length'] / lb for r in runs if 'error' not in r['length']]):20.4f}"
        for runs in data["runs"].values()))
    lines.append(f"{'time-weighted t_f (s)':24s}{'':40s}" + "".join(
        f"{_med([r['time']['time'] for r in runs if 'error' not in r['time']]):20.4f}"
        for runs in data["runs"].values()))
    lines.append("")
    lines.extend(convergence_lines(data))
    return lines


def convergence_costs(data: dict, labels: tuple[str, ...] = ("svr_rest", "bspline_rest")) -> dict:
    """Best balanced cost g (eq. 19, alpha 0.5, equal lambda) found so far versus evaluations: the minimum
    over every subproblem's best (feasible ones only), with one normalisation shared by every run of both
    methods (ideal and nadir over all final subproblem bests); nan until a feasible candidate exists."""
    final_rows: list[np.ndarray] = []
    for lab in labels:
        for r in data["runs"][lab]:
            final_rows.extend(np.asarray(r["history"]["objectives"])[-1])
    finals = np.asarray(final_rows)
    ideal, nadir = finals.min(axis=0), finals.max(axis=0)
    span = np.where(nadir - ideal > 1e-12, nadir - ideal, 1.0)
    dec = WorstCaseDecomposition(0.5)
    lam = np.full(len(OBJECTIVES), 1.0 / len(OBJECTIVES))
    out = {}
    for lab in labels:
        curves = []
        for r in data["runs"][lab]:
            f = (np.asarray(r["history"]["objectives"]) - ideal) / span  # (I, m, k)
            g = dec(f, lam)
            g[np.asarray(r["history"]["violation"]) > 0] = np.inf
            g = np.minimum.accumulate(g.min(axis=1))
            g[~np.isfinite(g)] = np.nan
            curves.append((np.asarray(r["history"]["evaluations"]), g))
        out[lab] = curves
    return out


def convergence_lines(data: dict) -> list[str]:
    costs = convergence_costs(data)
    lines = ["Convergence (balanced cost, common normalisation; lower is better), median over seeds:"]
    lines.append(f"{'evaluations':>12s}" + "".join(f"{lab:>16s}" for lab in costs))
    ev = costs["svr_rest"][0][0]
    for frac in (0.05, 0.1, 0.25, 0.5, 1.0):
        i = min(int(round(frac * (ev.size - 1))), ev.size - 1)
        row = f"{int(ev[i]):12d}"
        for curves in costs.values():
            row += f"{np.nanmedian([g[i] for _, g in curves]):16.4f}"
        lines.append(row)
    final_best = min(np.nanmin([g[-1] for _, g in c]) for c in costs.values())
    for lab, curves in costs.items():
        need = []
        for e, g in curves:
            target = 1.05 * np.nanmin(g) if np.isfinite(np.nanmin(g)) else np.nan
            hit = np.flatnonzero(g <= target)
            need.append(e[hit[0]] if hit.size else np.nan)
        lines.append(f"{lab}: evaluations to come within 5 % of its own final cost, median "
                     f"{np.nanmedian(need):.0f}; final cost median {np.nanmedian([g[-1] for _, g in curves]):.4f}"
                     f" (best of all runs {final_best:.4f})")
    return lines


def plots(data: dict, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    problem = paper_problem()
    results = data["_results"]
    paths = []
    fig, ax = plt.subplots(figsize=(6.4, 6.4))
    for o in problem.world.obstacles:
        c = getattr(o, "center_xy_m", None) or o.center_m[:2]  # type: ignore[attr-defined]
        ax.add_patch(Circle(c, o.radius_m, color="tab:blue", alpha=0.5))  # type: ignore[attr-defined]
        ax.add_patch(Circle(c, o.radius_m + problem.safety_radius_m, fill=False, ls="--",  # type: ignore
                            color="tab:blue"))
        ax.annotate(o.name, c, ha="center", fontsize=7)
    for label, color in (("svr_rest", "tab:red"), ("bspline_rest", "tab:orange"), ("svr_paper", "tab:purple")):
        sol = results[label].selected or results[label].select(certified=False)
        t = np.linspace(0, sol.trajectory.t_f, 600)
        p = sol.trajectory.flat_outputs(t).pos
        ax.plot(p[:, 0], p[:, 1], color=color, label=f"{label}: L = {sol.objectives['length']:.3f} m")
        kv = sol.trajectory.values
        ax.plot(kv[1:-1, 0], kv[1:-1, 1], "o", color="tab:green", ms=6)
        ax.plot(kv[[0, -1], 0], kv[[0, -1], 1], "s", color="k")
    ax.set_aspect("equal")
    ax.set_xlim(-1, 7)
    ax.set_ylim(-1, 7)
    ax.set_xlabel("x (m, east)")
    ax.set_ylabel("y (m, north)")
    ax.set_title(f"Paper scenario, z = 2 m (lower bound {data['lower_bound_m']:.3f} m); green: waypoints")
    ax.legend(fontsize=7, loc="lower right")
    paths.append(out / "fig2_path.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)

    sol = results["svr_rest"].select(Weighting.favouring("time"))
    t = np.linspace(0, sol.trajectory.t_f, 2000)
    flat = sol.trajectory.flat_outputs(t)
    st = vehicle_state(flat, problem.airframe)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for i, ax_name in enumerate("xyz"):
        a1.plot(t, flat.vel[:, i], label=f"v_{ax_name}")
    for b in (-2.0, 2.0):
        a1.axhline(b, color="k")
    a1.set_ylabel("velocity (m/s)")
    a1.legend(fontsize=7)
    for i in range(4):
        a2.plot(t, st.rotor_torques_nm[:, i], label=f"rotor {i + 1}")
    for b in (0.0, problem.airframe.tau_max_nm):
        a2.axhline(b, color="k")
    a2.axhline(problem.airframe.hover_torque_nm, color="gray", ls=":", label="hover")
    a2.set_ylabel("rotor drag torque (N m)")
    a2.set_xlabel("t (s)")
    a2.legend(fontsize=7)
    fig.suptitle(f"PSO+SVR, hover to hover, time-weighted selection (t_f = {sol.trajectory.t_f:.2f} s):\n"
                 "velocities and rotor torques against their bounds")
    paths.append(out / "fig3_profiles.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)

    costs = convergence_costs(data)
    fig, ax = plt.subplots(figsize=(7, 4))
    for (lab, curves), color in zip(costs.items(), ("tab:red", "tab:orange"), strict=True):
        e = curves[0][0]
        g = np.array([c[1] for c in curves])
        ax.plot(e, np.nanmedian(g, axis=0), color=color, label=f"{lab} (median of {len(curves)} seeds)")
        ax.fill_between(e, np.nanmin(g, axis=0), np.nanmax(g, axis=0), color=color, alpha=0.2)
    ax.set_yscale("log")
    ax.set_xlabel("objective evaluations")
    ax.set_ylabel("best balanced cost g (eq. 19)")
    ax.legend()
    ax.set_title("Convergence: PSO+SVR vs PSO+B-spline, same problem and budget")
    paths.append(out / "fig4_convergence.png")
    fig.savefig(paths[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--iterations", type=int, default=DEFAULT_ITERATIONS)
    ap.add_argument("--particles", type=int, default=48)
    ap.add_argument("--out", type=Path, default=Path("tools/out"))
    ap.add_argument("--no-plots", action="store_true")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    data = run(args.seeds, args.iterations, args.particles)
    lines = report(data)
    print("\n".join(lines))
    if not args.no_plots:
        for p in plots(data, args.out):
            print(f"wrote {p}")
    data.pop("_results")
    (args.out / "paper_reproduction.json").write_text(json.dumps(data, indent=1))
    (args.out / "paper_reproduction.txt").write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out / 'paper_reproduction.json'}")
    svr_ok = all(r[k].get("certificate", {}).get("ok") for r in data["runs"]["svr_rest"]
                 for k in ("balanced", "length", "time"))
    return 0 if svr_ok else 1


if __name__ == "__main__":
    sys.exit(main())
