"""A hash over the plans of the bundled missions and of the benchmark suite's quick problems: trajectories
(knot values, t_f) and the five objectives, bit for bit. Two trees that print the same hashes plan the same.

    python -m tools.bench hash [--json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from uavplan import PlannerSettings, minimize
from uavplan.digest import plans_digest
from uavplan.fleet.mission import load_mission
from uavplan.fleet.pipeline import run_mission

from . import suite

ROOT = Path(__file__).resolve().parents[2]
MISSIONS = ("missions/site.yaml", "missions/paper.yaml")


def plan_hashes() -> dict[str, str]:
    """sha256 of each bundled mission's fleet plans, and of the quick suite's selected plans (both methods)."""
    out = {}
    for rel in MISSIONS:
        plans = run_mission(load_mission(ROOT / rel)).result.plans
        out[rel] = plans_digest((vid, plans[vid].trajectory, plans[vid].objectives) for vid in sorted(plans))
    quick = []
    for bp in suite.quick_suite():
        for method in ("svr", "bspline"):
            s = minimize(bp.problem, seed=0, planner=PlannerSettings(method=method)).selected
            quick.append((f"{bp.name}/{method}", None if s is None else s.trajectory,
                          None if s is None else s.objectives))
    out["bench-quick"] = plans_digest(quick)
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
