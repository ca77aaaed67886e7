"""``python -m tools.bench [SUBCOMMAND] [ARGS]``: every benchmark of uavplan, one subcommand each.

    peers     uavplan against OMPL + minimum snap and pymoo, and the physical limit (the default)
    plan      planning time of the paper scenario: in-process medians, evaluations per second, cold process
    plantime  plan time at default settings on the paper scenario and the suite's sites (compare checkouts)
    fleet     generated fleets among mesh obstacles: wall time by phase, scaling with vehicles and triangles
    cluster   local processes against a Dask LocalCluster, projected to more workers
    outputs   MCAP archive size and write time, Zenoh publish-to-receive latency
    latency   Zenoh publish-to-receive of 100 plans on loopback: peer to peer, and through the default rendezvous
    aging     aging per mission, surrogate against exact f5, the cost of f5 in the swarm
    paper     the seed paper's Table 2 and figures, PSO+SVR against PSO+B-spline
    hash      a hash over the bundled missions' and the quick suite's plans (same hash: same plans)
    separation  the separation certificate on 10,000 drone-show trajectories (broad phase), time and memory
    flown     mission-file coverage, exports certified as flown and flown in the simulator (bundled and hard sites)
    serve     the planner service under 50 concurrent clients (good, malformed, oversized, escaping, slow), SIGTERM
    limits    peak memory and wall time of a plan at the mission limits, and the error just beyond each
    timeopt   time-weighted t_f against the minimum-time OCP at default settings (suite and a time-only mission file)
    delays    departure delays against replanning: the fleet's first-wave conflicts resolved by a hold at the start
    faults    a fuzz and fault run of uavplan-fleet: cases tried, clear errors, tracebacks, hangs, partial outputs
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from importlib import import_module

SUBCOMMANDS = {"peers": "run", "plan": "plan", "plantime": "plan_time", "fleet": "fleet", "cluster": "cluster",
               "outputs": "outputs", "latency": "latency", "aging": "aging", "paper": "paper", "hash": "planhash",
               "flown": "flown", "serve": "serveload", "faults": "faults", "limits": "limits",
               "separation": "separation", "timeopt": "timeopt", "delays": "delays"}


def entry(name: str) -> Callable[[list[str] | None], int]:
    """The ``main`` of a subcommand's module."""
    main: Callable[[list[str] | None], int] = import_module(f"tools.bench.{SUBCOMMANDS[name]}").main
    return main


def dispatch(argv: list[str]) -> int:
    if argv and argv[0] in ("-h", "--help") and len(argv) == 1:
        print(__doc__)
        return 0
    # no subcommand: the peers benchmark, so that `python -m tools.bench --quick` stays as it was
    name = argv[0] if argv and argv[0] in SUBCOMMANDS else "peers"
    sys.argv[0] = f"python -m tools.bench {name}"  # argparse's prog in every subcommand's usage line
    return entry(name)(argv[1:] if argv and argv[0] in SUBCOMMANDS else argv)


if __name__ == "__main__":
    sys.exit(dispatch(sys.argv[1:]))
