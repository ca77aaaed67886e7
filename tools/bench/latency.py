"""Zenoh publish-to-receive latency of plans on loopback, through uavplan's own publisher (zenoh-ext advanced
publisher, JSON encoding included) to a zenoh-ext advanced subscriber with history (as ``watch`` has):

- ``peer``: a peer listening on a free port, the subscriber a peer connected to it (an explicit --connect);
- ``rendezvous``: the default path: a router hosting the rendezvous (as ``serve``/``watch`` do), the publisher
  and the subscriber its clients (as ``plan`` and a second ``watch``), on a free port instead of 7457.

The payload is a ``uavplan.Plan/1`` of a 75 s straight flight (751 samples at 10 Hz), validated against the
shipped schema; each put waits for the previous sample to arrive.

    python -m tools.bench latency [--plans 100]
"""

from __future__ import annotations

import argparse
import json
import socket
import statistics
import sys
import threading
import time
from collections.abc import Callable

import jsonschema
import zenoh
import zenoh.ext as zx

from uavplan.io.messages import PLAN_SCHEMA, plan_json_schema
from uavplan.io.zenoh_io import PlanPublisher, open_rendezvous, session_config, wait_for_peers
from uavplan.problem import OBJECTIVE_SPECS


def payload(t_f_s: float = 75.0, dt_s: float = 0.1) -> dict[str, object]:
    """A Plan/1 payload of a straight 1 m/s flight east at 8 m (ENU), the size of the bundled site's plans."""
    n = int(round(t_f_s / dt_s)) + 1
    data: dict[str, object] = {
        "schema": PLAN_SCHEMA, "site": "bench", "mission_id": "bench", "vehicle": "uav1", "airframe": "table1",
        "certified": True, "t_f_s": t_f_s,
        "objectives": {**{o.key: None for o in OBJECTIVE_SPECS}, "length_m": t_f_s, "t_f_s": t_f_s},
        "origin": {"latitude_deg": 46.6167, "longitude_deg": 14.2650, "altitude_amsl_m": 446.0},
        "frame": "ENU (x east, y north, z up), m; yaw rad from east towards north, in (-pi, pi]",
        "samples": [[k * dt_s, k * dt_s - 37.5, 0.0, 8.0, 0.0] for k in range(n)],
        "mission_items": [], "aging": None, "exports": None}
    jsonschema.validate(data, plan_json_schema())
    return data


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def measure(pub_session: zenoh.Session, sub_session: zenoh.Session, plans: int) -> list[float]:
    """Publish-to-receive times (s) of ``plans`` puts, one at a time."""
    got = threading.Event()
    start = [0.0]
    lat: list[float] = []

    def on_sample(_: zenoh.Sample) -> None:
        lat.append(time.perf_counter() - start[0])
        got.set()

    sub = zx.declare_advanced_subscriber(sub_session, "uavplan/bench/*/plan", on_sample,
                                         history=zx.HistoryConfig(detect_late_publishers=True))
    pub = PlanPublisher(pub_session, "bench")
    data = payload()
    pub.publish_plan("uav1", data)  # declares the publisher and waits for matching: not timed
    got.wait(5.0)
    lat.clear()
    for _ in range(plans):
        got.clear()
        start[0] = time.perf_counter()
        pub.publish_plan("uav1", data)
        if not got.wait(5.0):
            raise SystemExit("latency benchmark: a plan did not arrive within 5 s")
    pub.close()
    sub.undeclare()
    return lat


def _peer() -> tuple[zenoh.Session, zenoh.Session, Callable[[], None]]:
    port = free_port()
    a = zenoh.open(session_config(listen=[f"tcp/127.0.0.1:{port}"]))
    b = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
    wait_for_peers(b)
    return a, b, lambda: (b.close(), a.close(), None)[-1]


def _rendezvous() -> tuple[zenoh.Session, zenoh.Session, Callable[[], None]]:
    rv = f"tcp/127.0.0.1:{free_port()}"
    host, _ = open_rendezvous(host=True, rendezvous=rv, router=None)
    a, how_a = open_rendezvous(host=False, rendezvous=rv, router=None)
    b, how_b = open_rendezvous(host=True, rendezvous=rv, router=None)  # a second watch joins as a client
    assert how_a.startswith("joined") and how_b.startswith("joined"), (how_a, how_b)
    return a, b, lambda: (b.close(), a.close(), host.close(), None)[-1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plans", type=int, default=100, help="plans published per path (default 100)")
    args = ap.parse_args(argv)
    size = len(json.dumps(payload()))
    for name, make in (("peer", _peer), ("rendezvous", _rendezvous)):
        a, b, close = make()
        try:
            lat = sorted(measure(a, b, args.plans))
        finally:
            close()
        p90 = lat[max(0, int(round(0.9 * len(lat))) - 1)]
        print(f"{name:>10}: plan of {size:,} bytes, publish-to-receive median {statistics.median(lat) * 1e3:.3f} ms, "
              f"p90 {p90 * 1e3:.3f} ms over {len(lat)} plans")
    return 0


if __name__ == "__main__":
    sys.exit(main())
