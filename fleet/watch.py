"""The ground-station subscriber (``uavplan-fleet watch``): print each plan as it arrives over Zenoh and
record what was received to MCAP."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import zenoh

from uavplan.io.archive import ArchiveWriter

from .service import stop_event


def watch(conf: zenoh.Config, site: str | None, *, record: Path | None = None, count: int | None = None,
          timeout_s: float | None = None) -> int:
    """Print each plan as it arrives (and record it to MCAP); stops on SIGINT/SIGTERM, after ``count``
    plans, or after ``timeout_s``. Returns 0, or 1 if a count was asked for and not reached."""
    stop = stop_event()
    session = zenoh.open(conf)
    received: list[tuple[int, str, bytes, str]] = []
    lock = threading.Lock()

    def on_sample(sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        try:
            plan = json.loads(data)
            o = plan.get("objectives", {})
            line = (f"{plan.get('vehicle')}: length {o.get('length_m', float('nan')):.2f} m, "
                    f"t_f {plan.get('t_f_s', float('nan')):.2f} s, certified {plan.get('certified')}")
        except (ValueError, AttributeError, TypeError):
            line = f"{sample.key_expr}: {len(data)} bytes (not a uavplan plan)"
        print(line, flush=True)
        with lock:
            received.append((time.time_ns(), str(sample.key_expr), data, str(sample.encoding)))
            if count is not None and len(received) >= count:
                stop.set()

    sub = session.declare_subscriber(f"uavplan/{site or '*'}/*/plan", on_sample)
    t_end = None if timeout_s is None else time.monotonic() + timeout_s
    try:
        while not stop.wait(0.05):
            if t_end is not None and time.monotonic() > t_end:
                break
    finally:
        sub.undeclare()
        session.close()
    if record is not None:
        _record(record, received)
    return 0 if count is None or len(received) >= count else 1


def _record(path: Path, received: list[tuple[int, str, bytes, str]]) -> None:
    """What was received, one channel per key expression, written atomically."""
    with ArchiveWriter(path, library="uavplan watch") as w:
        w.schema("uavplan.Plan", {"title": "uavplan.Plan", "type": "object"})
        for t_ns, key, data, enc in received:
            w.channel("/" + key, "uavplan.Plan", metadata={"encoding": enc})
            w.put_bytes("/" + key, t_ns, data)
