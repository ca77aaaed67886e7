"""A hash over the plans of the bundled missions and of the benchmark suite's quick problems: trajectories
(knot values, t_f) and the five objectives, bit for bit. Two trees that print the same hashes plan the same.

    python -m tools.bench hash [--json]
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np

from uavplan import PlannerSettings, Trajectory, minimize
from uavplan.fleet.mission import load_mission
from uavplan.fleet.pipeline import run_mission
from uavplan.problem import OBJECTIVES

from . import suite

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = ("missions/site.yaml", "missions/paper.yaml")


def _update(h: hashlib._Hash, label: str, traj: Trajectory | None, objectives: dict[str, float] | None) -> None:
    h.update(label.encode() + b"\0")
    if traj is None or objectives is None:
        h.update(b"none")
        return
    h.update(np.float64(traj.t_f).tobytes())
    h.update(np.ascontiguousarray(traj.values, np.float64).tobytes())
    h.update(np.array([objectives[k] for k in OBJECTIVES], np.float64).tobytes())


def plan_hashes() -> dict[str, str]:
    """sha256 of each bundled mission's fleet plans, and of the quick suite's selected plans (both methods)."""
    out = {}
    for rel in MISSIONS:
        run = run_mission(load_mission(ROOT / rel))
        h = hashlib.sha256()
        for vid in sorted(run.result.plans):
            p = run.result.plans[vid]
            _update(h, vid, p.trajectory, p.objectives)
        out[rel] = h.hexdigest()
    h = hashlib.sha256()
    for bp in suite.quick_suite():
        for method in ("svr", "bspline"):
            s = minimize(bp.problem, seed=0, planner=PlannerSettings(method=method)).selected
            _update(h, f"{bp.name}/{method}", None if s is None else s.trajectory, None if s is None else s.objectives)
    out["bench-quick"] = h.hexdigest()
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the hashes as JSON")
    args = ap.parse_args(argv)
    hashes = plan_hashes()
    if args.json:
        print(json.dumps(hashes, indent=1))
    else:
        for k, v in hashes.items():
            print(f"{v}  {k}")
    return 0
