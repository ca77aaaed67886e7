"""Cluster benchmark: a generated site's fleet planned by local processes and by a Dask LocalCluster.

    python -m tools.bench cluster                                  # 100 and 500 vehicles, 2 workers each
    python -m tools.bench cluster --vehicles 100 --iterations 30 --particles 24   # a bigger swarm

Both executors plan the same fleet (the site of the fleet benchmark, tools/bench/fleet.py: 20 meshes of ~5,000
triangles on a 120 m square; its crossing routes between opposite edges, at 3-30 m so that 500 fit) with the
same seed; the plans are compared bit for bit. Measured per executor: wall time of plan_fleet (site shipping
included), its waves (each a batch of tasks with their compute times, measured inside the tasks), and the round trip of
no-op tasks that take the site as their argument, as a vehicle plan does.

Projection to W workers, from what one run measured (the waves do not depend on W: every wave's inputs are
fixed before it starts, so the same tasks run whatever the worker count):

    T(W) = T_client + sum over waves b of max( LS_W(d_i + o for i in b), n_b * s )

    T_client  wall time of the run outside the waves (conflict checks between waves, the final FCL
              separation certificate, site shipping): it does not shrink with W
    LS_W      makespan of greedy list scheduling, in submission order, on W workers
    d_i       compute time of task i, measured inside the task on this machine
    o         per-task cost that occupies a worker slot: 2 x (no-op batch wall / no-op tasks) on 2 workers
    s         per-task cost at the scheduler, at most (no-op batch wall / no-op tasks): a floor per wave
    n_b       tasks in wave b; the sequential last pass is a chain of one-task waves and does not speed up

The model is checked against the measured run at W = 2 (column "model@2").
"""

from __future__ import annotations

import argparse
import heapq
import os
import statistics
import sys
import tempfile
import time
from typing import Any

from uavplan import DecompositionPSO
from uavplan.fleet.deconflict import FleetResult, plan_fleet
from uavplan.fleet.executors import DaskExecutor, Executor, ProcessExecutor
from uavplan.fleet.separation import SeparationReport
from uavplan.fleet.site import Site, build_site
from uavplan.fleet.task import VehicleTask, init_worker, plan_vehicle

from .fleet import FleetTooLarge, generate_site, generate_vehicles


def generate_fleet(seed: int, n: int, site: Site, algo: DecompositionPSO, iterations: int) -> list[VehicleTask]:
    """The fleet benchmark's crossing routes between opposite edges of the square (:func:`generate_vehicles`:
    endpoint slots 2 m apart at 3-30 m, up to 3,136 vehicles), with this benchmark's swarm and iterations."""
    try:
        return generate_vehicles(seed, n, site, algorithm=algo, iterations=iterations)
    except FleetTooLarge as e:
        raise SystemExit(f"bench_cluster: {e}") from None


def _noop(i: int, site: Any) -> int:
    """A task that does nothing with the site it is given."""
    return i


def list_schedule(durations: list[float], workers: int) -> float:
    """Makespan of giving each task, in order, to the first worker to come free."""
    free = [0.0] * workers
    for d in durations:
        heapq.heappush(free, heapq.heappop(free) + d)
    return max(free)


def noop_cost(ex: Executor, n: int) -> tuple[float, float]:
    """(wall of an n-task no-op batch / n, median latency of a one-task batch), in s."""
    t0 = time.perf_counter()
    ex.map(_noop, [(i,) for i in range(n)], [f"noop{i}" for i in range(n)])
    per = (time.perf_counter() - t0) / n
    lat = []
    for i in range(10):
        t0 = time.perf_counter()
        ex.map(_noop, [(i,)], ["noop"])
        lat.append(time.perf_counter() - t0)
    return per, statistics.median(lat)


def one(kind: str, site: Site, specs: list[VehicleTask], workers: int, noops: int, wave0_only: bool = False
        ) -> dict[str, Any]:
    t0 = time.perf_counter()
    ex: Executor = DaskExecutor(local_workers=workers) if kind == "dask" else ProcessExecutor(workers, init_worker)
    startup = time.perf_counter() - t0
    try:
        t0 = time.perf_counter()
        if wave0_only:  # the independent plans alone, as plan_fleet's first wave runs them
            ex.start(site)
            light: list[tuple[VehicleTask, list[Any], int]] = [(sp.detached(site), [], 0) for sp in specs]
            outs = ex.map(plan_vehicle, light, [sp.id for sp in specs], context="round 0")
            ex.report.batches[-1]["task_s"] = [p.plan_time_s for p in outs]
            res = FleetResult("bench", {p.vehicle_id: p for p in outs}, SeparationReport(float("nan"), None, ()), 0, 0,
                              {}, [], ex.report)
        else:
            res = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, executor=ex)
        wall = time.perf_counter() - t0
        rep = res.execution
        if rep is None:
            raise RuntimeError("plan_fleet returned no execution report")
        waves = [b for b in rep.batches if "task_s" in b]
        per, lat = noop_cost(ex, noops)  # on the same warm workers, with the site they already hold
    finally:
        ex.close()
    d = [t for b in waves for t in b["task_s"]]
    in_waves = sum(b["wall_s"] for b in waves)
    o, s = workers * per, per
    client = wall - in_waves

    def model(w: int) -> float:
        return client + sum(max(list_schedule([t + o for t in b["task_s"]], w), len(b["task_s"]) * s)
                            for b in waves)

    return {
        "kind": kind, "wall_s": wall, "startup_s": startup, "site_ship_s": rep.site_ship_s or 0.0,
        "site_mb": (rep.site_bytes or 0) / 1e6, "payload_kb": max(rep.task_payload_bytes) / 1e3,
        "tasks": len(d), "waves": len(waves), "parallel_waves": sum(1 for b in waves if len(b["task_s"]) > 1),
        "task_median_s": statistics.median(d), "task_sum_s": sum(d), "client_s": client,
        "noop_per_task_ms": 1e3 * per, "noop_latency_ms": 1e3 * lat,
        "eff_overhead_ms": 1e3 * (in_waves * workers - sum(d)) / len(d),
        "model2_s": model(workers), "proj8_s": model(8), "proj64_s": model(64),
        "certified": sum(p.certified for p in res.plans.values()), "success": res.success,
        "fingerprint": res.digest()[:12], "conflicts": res.conflicts_resolved, "rounds": res.rounds,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vehicles", type=int, nargs="+", default=[100, 500])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--iterations", type=int, default=15, help="PSO iterations per plan (bench_fleet: 100)")
    ap.add_argument("--particles", type=int, default=16, help="swarm size (bench_fleet: 48)")
    ap.add_argument("--subproblems", type=int, default=4, help="decomposition subproblems (bench_fleet: 8)")
    ap.add_argument("--meshes", type=int, default=20)
    ap.add_argument("--triangles", type=int, default=5000)
    ap.add_argument("--noops", type=int, default=200, help="no-op tasks for the round-trip probe")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--wave0-only", type=int, nargs="*", default=[], metavar="N",
                    help="for these vehicle counts plan wave 0 only (independent plans, no repair waves)")
    args = ap.parse_args(argv)
    os.environ.setdefault("UAVPLAN_CACHE", tempfile.mkdtemp(prefix="uavplan-bench-cluster-"))
    t0 = time.perf_counter()
    site = build_site(generate_site(args.seed, args.meshes, args.triangles, 0.15, args.workers))
    print(f"site: {args.meshes} meshes, {site.n_triangles:,} triangles, built in {time.perf_counter() - t0:.1f} s; "
          f"PSO {args.particles} particles x {args.iterations} iterations, {args.subproblems} subproblems; "
          f"{args.workers} workers; {os.cpu_count()} cores")
    algo = DecompositionPSO(n_particles=args.particles, n_subproblems=args.subproblems)
    cols = ("vehicles", "executor", "wall s", "startup s", "site ship s", "site MB", "task KB", "tasks",
            "waves (par.)", "median task s", "client s", "no-op ms/task", "no-op latency ms", "eff. overhead ms",
            "model@2 s", "proj. 8 s", "proj. 64 s", "certified", "plans")
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for n in args.vehicles:
        specs = generate_fleet(args.seed, n, site, algo, args.iterations)
        first = None
        for kind in ("processes", "dask"):
            r = one(kind, site, specs, args.workers, args.noops, wave0_only=n in args.wave0_only)
            first = first or r["fingerprint"]
            same = r["fingerprint"] == first
            print(f"| {n}{' (wave 0 only)' if n in args.wave0_only else ''} | "
                  f"{'local processes' if r['kind'] == 'processes' else 'Dask LocalCluster'} | "
                  f"{r['wall_s']:.1f} | {r['startup_s']:.1f} | {r['site_ship_s']:.2f} | "
                  f"{r['site_mb'] if r['kind'] == 'dask' else float('nan'):.0f} | {r['payload_kb']:.1f} | "
                  f"{r['tasks']} | {r['waves']} ({r['parallel_waves']}) | {r['task_median_s']:.2f} | "
                  f"{r['client_s']:.1f} | {r['noop_per_task_ms']:.2f} | {r['noop_latency_ms']:.1f} | "
                  f"{r['eff_overhead_ms']:.0f} | {r['model2_s']:.1f} | {r['proj8_s']:.1f} | {r['proj64_s']:.1f} | "
                  f"{r['certified']}/{n} | {'same' if same else 'DIFFER'} {r['fingerprint']} |")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
