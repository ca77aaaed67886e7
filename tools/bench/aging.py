"""Aging figures of the bundled missions: life used per component and mission, missions to end of life, the
swarm's f5 surrogate against the exact figure, and the cost of f5 in the swarm.

    python -m tools.bench aging [--seeds 5] [--missions missions/site.yaml missions/paper.yaml]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavplan import DecompositionPSO, MaxIterations, minimize
from uavplan.aging import GROUPS, PhysicalAging
from uavplan.airframe import Airframe
from uavplan.fleet.mission import load_mission
from uavplan.fleet.pipeline import run_mission
from uavplan.objectives import Evaluator
from uavplan.scenarios import paper_problem
from uavplan.trajectory import CruiseTimeLaw, SVRPath

ROOT = Path(__file__).resolve().parents[2]
Array = NDArray[np.float64]


def _group_max(damage: dict[str, float], g: str) -> float:
    return max(v for k, v in damage.items() if k.startswith(g))


def mission_table(path: Path, seed: int | None) -> list[dict[str, Any]]:
    mission = load_mission(path)
    run = run_mission(mission, seed=seed, workers=2)
    rows = []
    for spec in run.tasks:
        plan = run.result.plans[spec.id]
        a = plan.certificate.aging if plan.certificate is not None else None
        if a is None:
            continue
        d = a.damage.to_dict()
        rows.append({"mission": path.name, "vehicle": spec.id, "t_f": a.flight_time_s, "f5": a.f5,
                     "f5_surrogate": plan.objectives["aging"], "dod": a.depth_of_discharge,
                     "cycles": max(a.arm_cycles), **{g: _group_max(d, g) for g in GROUPS}})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5, help="seeds of the paper mission for surrogate vs exact")
    ap.add_argument("--missions", nargs="*", default=[str(ROOT / "missions" / "site.yaml"),
                                                      str(ROOT / "missions" / "paper.yaml")])
    args = ap.parse_args(argv)
    os.environ.setdefault("UAVPLAN_STATE_DIR", tempfile.mkdtemp())  # a fresh airframe, whatever the ledger says
    rows = [r for m in args.missions for r in mission_table(Path(m), None)]
    print("life used per mission (life fraction; arm and bearing: the worst of four) and missions to the end of "
          "life of the limiting component")
    print(f"{'mission':12s} {'vehicle':8s} {'t_f s':>7s} {'f5':>7s} {'DoD':>7s} {'cycles':>6s} "
          + " ".join(f"{g:>10s}" for g in GROUPS) + f" {'missions':>9s} limited by")
    for r in rows:
        lim = max(GROUPS, key=lambda g: r[g])  # noqa: B023
        print(f"{r['mission']:12s} {r['vehicle']:8s} {r['t_f']:7.2f} {r['f5']:7.4f} {r['dod']:7.4f} "
              f"{r['cycles']:6.0f} " + " ".join(f"{r[g]:10.3e}" for g in GROUPS) + f" {1 / r[lim]:9.3g} {lim}")
    rel = [abs(r["f5_surrogate"] / r["f5"] - 1) for r in rows]
    # the paper mission over several seeds, default swarm
    for seed in range(args.seeds):
        res = minimize(paper_problem(), DecompositionPSO(), MaxIterations(100), seed=seed)
        s = res.selected
        if s is not None and s.certificate is not None and s.certificate.aging is not None:
            rel.append(abs(s.objectives["aging"] / s.certificate.aging.f5 - 1))
    if rel:
        print(f"surrogate f5 vs exact (rainflow on the dense grid) on {len(rel)} selected plans: median "
              f"{statistics.median(rel):.2e}, max {max(rel):.2e} relative")
    # the cost of f5 in one swarm evaluation: the same random swarm evaluated with the model and with f5 = 0,
    # interleaved so that the machine's load hits both alike
    evs = []
    for aging in (None, _NoAging()):
        problem = paper_problem() if aging is None else replace(paper_problem(), aging=aging)
        evs.append(Evaluator(problem, SVRPath(3), CruiseTimeLaw(0.3), n_waypoints=3, n_samples=96))
    x = evs[0].space.lower + np.random.default_rng(0).random((48, evs[0].space.n_dims)) * (
        evs[0].space.upper - evs[0].space.lower)
    times: list[list[float]] = [[], []]
    for _ in range(15):
        for k, ev in enumerate(evs):
            t0 = time.perf_counter()
            for _ in range(20):
                ev.evaluate(x)
            times[k].append((time.perf_counter() - t0) / 20)
    share = statistics.median(1 - b / a for a, b in zip(*times, strict=True))
    print(f"one swarm evaluation (48 particles x 96 samples, paper mission): {1e3 * statistics.median(times[0]):.2f}"
          f" ms median with f5, {1e3 * statistics.median(times[1]):.2f} ms with f5 = 0: f5 costs {share:.0%} of it "
          f"(median of 15 paired runs)")
    return 0


class _NoAging(PhysicalAging):
    def objective(self, rotor_thrusts_n: Array, dt_weights_s: Array, airframe: Airframe) -> Array:
        return np.zeros(dt_weights_s.shape[0])


if __name__ == "__main__":
    raise SystemExit(main())
