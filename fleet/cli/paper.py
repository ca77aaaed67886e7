"""``uavplan-fleet paper``: plan the seed paper's Table 2 scenario and print the selected plan."""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

from .common import EXIT_INFEASIBLE, EXIT_OK, Parser


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    p = sub.add_parser("paper", help="plan the seed paper's Table 2 scenario and print the selected plan",
                       description="Plan the seed paper's Table 2 scenario (one vehicle) and print the selected "
                                   "plan's objectives and certificate.")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--method", choices=("svr", "bspline"), default="svr", help="trajectory model")
    p.add_argument("--time-law", choices=("cruise", "linear"), default="cruise",
                   help="cruise: hover to hover (default); linear: paper-faithful SVR in time")
    p.add_argument("--favour", choices=("balanced", "length", "harshness", "time", "energy", "aging"),
                   default="balanced", help="objective the selection favours (default: equal weights)")
    p.add_argument("--particles", type=int, default=None, help="swarm size (default 48)")
    p.add_argument("--iterations", type=int, default=None, help="PSO iterations (default 100)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from uavplan import DecompositionPSO, MaxIterations, PlannerSettings, Weighting, minimize
    from uavplan.scenarios import paper_problem

    weighting = Weighting() if args.favour == "balanced" else Weighting.favouring(args.favour)
    algo = DecompositionPSO(**({"n_particles": args.particles} if args.particles else {}))
    term = MaxIterations(args.iterations) if args.iterations is not None else MaxIterations(100)
    t0 = time.perf_counter()
    result = minimize(paper_problem(weighting), algo, term, seed=args.seed,
                      planner=PlannerSettings(method=args.method, time_law=args.time_law))
    elapsed = time.perf_counter() - t0
    out: dict[str, Any] = {"status": result.status.name, "message": result.message, "seed": args.seed,
                           "method": args.method, "time_law": args.time_law, "plan_time_s": round(elapsed, 4),
                           "evaluations": result.n_evaluations}
    if result.selected is not None:
        out.update(result.selected.summary())
        cert = result.selected.certificate
        if cert is not None:
            out.update(min_clearance_m=cert.min_clearance_m, max_speed_mps=list(cert.max_speed_mps),
                       rotor_torque_range_nm=[cert.min_rotor_torque_nm, cert.max_rotor_torque_nm])
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for k, v in out.items():
            print(f"{k:>22}: {v:.6g}" if isinstance(v, float) else f"{k:>22}: {v}")
    return EXIT_OK if result.success else EXIT_INFEASIBLE
