"""The ground-station subscriber (``uavplan-fleet watch``): fetch the plans already published, then print each
plan as it arrives over Zenoh, record what was received to MCAP, and optionally show it live in Foxglove.

History comes from two places: the caches of zenoh-ext advanced publishers that are still running (a
``serve``, a ``plan`` that has not exited), through an ``AdvancedSubscriber`` with history, and stores that
answer plain ``get`` (a ``serve`` keeps the plans of one-shot ``plan`` runs; a ``zenohd`` storage). A plan
received from both is shown once.
"""

from __future__ import annotations

import hashlib
import json
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import zenoh
import zenoh.ext as zx

from uavplan.io.archive import ArchiveWriter
from uavplan.io.messages import PLAN_SCHEMA, plan_json_schema
from uavplan.io.zenoh_io import plans_selector

from .service import stop_event

Received = tuple[int, str, bytes, str, int | None]
"""Receive time (ns since the epoch), key, payload, encoding, the sample's Zenoh timestamp (ns) if any."""


def describe(key: str, data: bytes) -> str:
    """One console line for a received plan."""
    try:
        plan = json.loads(data)
        o = plan.get("objectives", {})
        return (f"{plan.get('vehicle')}: length {o.get('length_m', float('nan')):.2f} m, "
                f"t_f {plan.get('t_f_s', float('nan')):.2f} s, certified {plan.get('certified')}")
    except (ValueError, AttributeError, TypeError):
        return f"{key}: {len(data)} bytes (not a uavplan plan)"


def _ts_ns(sample: zenoh.Sample) -> int | None:
    ts = sample.timestamp
    return None if ts is None else int(ts.get_time().timestamp() * 1e9)


def watch(session: zenoh.Session, site: str | None, *, record: Path | None = None, count: int | None = None,
          timeout_s: float | None = None, history: bool = True,
          on_plan: Callable[[str, bytes], None] | None = None) -> int:
    """Print each plan (the published history first, then live; and record it to MCAP); stops on
    SIGINT/SIGTERM, after ``count`` plans, or after ``timeout_s``. ``on_plan(key, payload)`` sees every plan
    too (the Foxglove view). Takes over ``session`` (closes it). Returns 0, or 1 if a count was asked for and
    not reached."""
    stop = stop_event()
    received: list[Received] = []
    seen: set[tuple[str, bytes]] = set()
    lock = threading.Lock()

    def take(sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        key = str(sample.key_expr)
        with lock:
            digest = (key, hashlib.sha256(data).digest())
            if digest in seen:  # the same plan from a publisher's cache and from a store
                return
            seen.add(digest)
            received.append((time.time_ns(), key, data, str(sample.encoding), _ts_ns(sample)))
            if count is not None and len(received) >= count:
                stop.set()
            print(describe(key, data), flush=True)  # under the lock: history and live samples come from two threads
        if on_plan is not None:
            on_plan(key, data)

    def missed(miss: zx.Miss) -> None:
        print(f"uavplan-fleet watch: warning: {miss.nb} samples missed from publisher {miss.source}",
              file=sys.stderr, flush=True)

    selector = plans_selector(site)
    sub = zx.declare_advanced_subscriber(
        session, selector, take,
        history=zx.HistoryConfig(detect_late_publishers=True) if history else None,
        recovery=zx.RecoveryConfig(periodic_queries=None, heartbeat=True), subscriber_detection=True)
    listener = sub.sample_miss_listener(missed)
    if history:  # stores (a serve's, a zenohd storage) answer plain get
        for reply in session.get(selector, timeout=2.0):
            if reply.ok is not None:
                take(reply.ok)
    t_end = None if timeout_s is None else time.monotonic() + timeout_s
    try:
        while not stop.wait(0.05):
            if t_end is not None and time.monotonic() > t_end:
                break
    finally:
        listener.undeclare()
        sub.undeclare()
        session.close()
    if record is not None:
        _record(record, received)
    return 0 if count is None or len(received) >= count else 1


def _record(path: Path, received: list[Received]) -> None:
    """What was received, one channel per key expression with the plan's JSON Schema (``uavplan.Plan/1``, as
    shipped in the package), written atomically; the log time is the receive time, the publish time the
    sample's Zenoh timestamp where it has one."""
    with ArchiveWriter(path, library="uavplan watch") as w:
        w.schema(PLAN_SCHEMA, plan_json_schema())
        for t_ns, key, data, enc, ts in received:
            w.channel("/" + key, PLAN_SCHEMA, metadata={"encoding": enc})
            w.put_bytes("/" + key, t_ns, data, publish_ns=ts)
