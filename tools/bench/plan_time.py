"""Plan time at default settings on the paper scenario and the benchmark suite's generated sites.

    python -m tools.bench plantime [--seeds 3] [--sites 20] [--json FILE]

Plans each problem with ``minimize(problem, seed=s)`` (every default: swarm, budget, time law, sampling) for
seeds 0..n-1 and prints the median wall time and CPU time per problem and overall. Run it in two checkouts one
after the other to compare like for like (only ``suite.generated`` and ``paper_problem`` are used, so it runs
against older versions of the package too); read the ratios, not the absolutes (the machine is shared).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

from uavplan import minimize
from uavplan.scenarios import paper_problem


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--sites", type=int, default=20)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    from tools.bench import suite

    problems = [("paper", paper_problem())] + [(f"site{i:02d}", suite.generated(i).problem)
                                               for i in range(args.sites)]
    minimize(problems[0][1], seed=0)  # warm imports and caches
    rows = {}
    for name, prob in problems:
        walls, cpus = [], []
        for seed in range(args.seeds):
            w0, c0 = time.perf_counter(), time.process_time()
            minimize(prob, seed=seed)
            walls.append(time.perf_counter() - w0)
            cpus.append(time.process_time() - c0)
        rows[name] = {"wall_s": statistics.median(walls), "cpu_s": statistics.median(cpus)}
        print(f"{name:8s} median wall {rows[name]['wall_s']:.3f} s, cpu {rows[name]['cpu_s']:.3f} s", flush=True)
    sites = [r for k, r in rows.items() if k != "paper"]
    print(f"suite (sites) median of per-problem medians: wall {statistics.median(r['wall_s'] for r in sites):.3f} s, "
          f"cpu {statistics.median(r['cpu_s'] for r in sites):.3f} s")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path.cwd()))
    sys.exit(main())
