"""The ``uavplan-fleet`` command line. Exit codes: 0 every plan certified, 1 infeasible, 2 bad input or usage."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from typing import NoReturn

from uavplan import __version__
from uavplan.errors import UavplanError

EXIT_OK, EXIT_INFEASIBLE, EXIT_USAGE = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # argparse exits 2 too; keep its one-line form
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def _build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="uavplan-fleet", description="Multi-vehicle mission planning for electric quadrotors.")
    parser.add_argument("--version", action="version", version=f"uavplan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    paper = sub.add_parser("paper", help="plan the seed paper's Table 2 scenario and print the selected plan",
                           description="Plan the seed paper's Table 2 scenario (one vehicle) and print the "
                                       "selected plan's objectives and certificate.")
    paper.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    paper.add_argument("--method", choices=("svr", "bspline"), default="svr", help="trajectory model")
    paper.add_argument("--time-law", choices=("cruise", "linear"), default="cruise",
                       help="cruise: hover to hover (default); linear: paper-faithful SVR in time")
    paper.add_argument("--favour", choices=("balanced", "length", "harshness", "time", "energy", "aging"),
                       default="balanced", help="objective the selection favours (default: equal weights)")
    paper.add_argument("--particles", type=int, default=None, help="swarm size (default 48)")
    paper.add_argument("--iterations", type=int, default=None, help="PSO iterations (default 100)")
    paper.add_argument("--json", action="store_true", help="print the result as JSON")
    return parser


def _cmd_paper(args: argparse.Namespace) -> int:
    from uavplan import DecompositionPSO, MaxIterations, PlannerSettings, Weighting, minimize
    from uavplan.scenarios import paper_problem

    weighting = Weighting() if args.favour == "balanced" else Weighting.favouring(args.favour)
    algo = DecompositionPSO(**({"n_particles": args.particles} if args.particles else {}))
    term = MaxIterations(args.iterations) if args.iterations is not None else MaxIterations(100)
    t0 = time.perf_counter()
    result = minimize(paper_problem(weighting), algo, term, seed=args.seed,
                      planner=PlannerSettings(method=args.method, time_law=args.time_law))
    elapsed = time.perf_counter() - t0
    out = {"status": result.status.name, "message": result.message, "seed": args.seed, "method": args.method,
           "time_law": args.time_law, "plan_time_s": round(elapsed, 4), "evaluations": result.n_evaluations}
    if result.selected is not None:
        out.update({k: v for k, v in result.selected.summary().items()})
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


def main(argv: Sequence[str] | None = None) -> int:
    args = _build_parser().parse_args(argv)
    try:
        if args.command == "paper":
            return _cmd_paper(args)
    except UavplanError as exc:
        print(f"uavplan-fleet: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return EXIT_USAGE  # pragma: no cover - argparse requires a command


if __name__ == "__main__":
    raise SystemExit(main())
