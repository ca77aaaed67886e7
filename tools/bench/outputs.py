"""Output benchmarks: MCAP archive size and write time for the 10-vehicle benchmark site, and Zenoh
publish-to-receive latency of a plan on loopback.

    python -m tools.bench outputs [--runs 3] [--messages 100]
"""

from __future__ import annotations

import argparse
import json
import socket
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import zenoh

from uavplan.fleet.archive import write_run_archive
from uavplan.fleet.deconflict import plan_fleet
from uavplan.fleet.site import build_site
from uavplan.frames import Origin
from uavplan.io.messages import plan_payload
from uavplan.io.zenoh_io import PlanPublisher, session_config, wait_for_peers

from .fleet import bench_run, generate_site, generate_vehicles


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--messages", type=int, default=100)
    args = ap.parse_args(argv)
    site = build_site(generate_site(0, 20, 5000, 0.15, 2))
    specs = generate_vehicles(0, 10, site)
    res = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, workers=2)
    run = bench_run(site, specs, res, workers=2)
    out = Path(tempfile.mkdtemp(prefix="uavplan-bench-")) / "bench.mcap"
    times = []
    for _ in range(args.runs):
        t0 = time.perf_counter()
        write_run_archive(out, run, run.summary())
        times.append(time.perf_counter() - t0)
    print(f"archive of the 10-vehicle benchmark site: {out.stat().st_size:,} bytes, write time median "
          f"{statistics.median(times):.2f} s over {args.runs}")

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    a = zenoh.open(session_config(listen=[f"tcp/127.0.0.1:{port}"]))
    b = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
    try:
        wait_for_peers(b)
        lat: list[float] = []
        got = threading.Event()
        start = [0.0]

        def on_sample(_: zenoh.Sample) -> None:
            lat.append(time.perf_counter() - start[0])
            got.set()

        sub = b.declare_subscriber(f"uavplan/{res.site}/*/plan", on_sample)
        time.sleep(0.3)
        pub = PlanPublisher(a, res.site)
        plan = res.plans[specs[0].id]
        if plan.trajectory is None:
            raise SystemExit(f"outputs benchmark: {specs[0].id} has no plan ({plan.message})")
        payload = plan_payload(site=res.site, mission_id="bench", vehicle=specs[0].id, airframe="table1",
                               objectives=plan.objectives, trajectory=plan.trajectory,
                               origin=Origin(46.6167, 14.2650, 446.0), mission_items=[], certified=plan.certified)
        for _ in range(args.messages):  # each publish includes the JSON encoding of the payload
            got.clear()
            start[0] = time.perf_counter()
            pub.publish_plan(specs[0].id, payload)
            got.wait(2.0)
        sub.undeclare()
        pub.close()
        lat.sort()
        print(f"Zenoh plan publish-to-receive on loopback ({len(json.dumps(payload)):,} bytes): median "
              f"{statistics.median(lat) * 1e3:.3f} ms, p90 {lat[int(0.9 * len(lat)) - 1] * 1e3:.3f} ms over {len(lat)}")
    finally:
        b.close()
        a.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
