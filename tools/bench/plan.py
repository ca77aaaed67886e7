"""Planning-time benchmark on the paper scenario: in-process medians, evaluations per second, cold process.

    python -m tools.bench plan [--runs 5] [--cold 3]

Each method (PSO+SVR, PSO+B-spline) runs at the same default settings and evaluation budget; seeds 0..runs-1.
Times are wall-clock medians (the machine is shared; read ratios, not absolutes).
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time

from uavplan import DecompositionPSO, MaxIterations, PlannerSettings, minimize
from uavplan.scenarios import paper_problem


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--cold", type=int, default=3)
    args = ap.parse_args(argv)
    problem = paper_problem()
    algo, term = DecompositionPSO(), MaxIterations(100)
    minimize(problem, algo, MaxIterations(3), seed=0)  # warm-up: imports, caches
    medians = {}
    for method in ("svr", "bspline"):
        walls, evals, phases = [], [], []
        for seed in range(args.runs):
            r = minimize(problem, algo, term, seed=seed, planner=PlannerSettings(method=method))
            walls.append(r.wall_time_s)
            evals.append(r.n_evaluations)
            phases.append(r.timings_s)
        med = statistics.median(walls)
        medians[method] = med
        ph = {k: statistics.median(p[k] for p in phases) for k in phases[0]}
        print(f"{method:8s} median plan time {med:.3f} s over {args.runs} runs (min {min(walls):.3f}, "
              f"max {max(walls):.3f}); {evals[0]} evaluations; {evals[0] / med:,.0f} evaluations/s")
        print("         phases (median s): " + ", ".join(f"{k} {v:.3f}" for k, v in ph.items()))
    print(f"B-spline / SVR plan-time ratio: {medians['bspline'] / medians['svr']:.2f}")
    exe = shutil.which("uavplan-fleet")
    cmd = [exe] if exe else [sys.executable, "-m", "uavplan.fleet.cli"]
    colds = []
    for _ in range(args.cold):
        t0 = time.perf_counter()
        proc = subprocess.run([*cmd, "paper", "--seed", "0"], capture_output=True, text=True)
        colds.append(time.perf_counter() - t0)
        if proc.returncode != 0:
            print(proc.stdout, proc.stderr, file=sys.stderr)
            return 1
    print(f"cold `uavplan-fleet paper` process, end to end: median {statistics.median(colds):.3f} s over "
          f"{args.cold} runs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
