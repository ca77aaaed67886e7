"""The long-running planner service (``uavplan-fleet serve``) and the ground-station subscriber
(``uavplan-fleet watch``), both over Zenoh.

serve: a queryable ``uavplan/<site>/request`` takes a mission (YAML or JSON text) as the query payload, plans
it, publishes every certified plan, and replies with the summary (JSON) or a clear error; it keeps serving
after a bad request and stops cleanly on SIGINT/SIGTERM. Its liveliness token ``uavplan/<site>/planner``
exists while it runs.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import zenoh

from uavplan.errors import UavplanError
from uavplan.io.zenoh_io import PlanPublisher, publish_run

FLEET_SCHEMA_ENC = "application/json;uavplan.FleetSummary/1"


def _stop_event() -> threading.Event:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def serve(conf: zenoh.Config, site: str, *, base_dir: Path, workers: int = 1, ready: Any = None,
          state: str | None = None) -> int:
    """Serve planning requests for ``site`` until SIGINT/SIGTERM; returns the exit code (0). Every request is
    planned with the airframes' wear read from the aging ledger of ``state`` at that moment (never written)."""
    from .fleetplan import finite, run_mission, summary
    from .ledger import Ledger, state_dir
    from .mission import load_mission

    stop = _stop_event()
    session = zenoh.open(conf)
    token = session.liveliness().declare_token(f"uavplan/{site}/planner")
    publisher = PlanPublisher(session, site)
    lock = threading.Lock()

    def on_request(query: zenoh.Query) -> None:
        text = query.payload.to_bytes() if query.payload is not None else b""
        with lock:  # one plan at a time: the machine's cores go to its workers
            fd, tmp = tempfile.mkstemp(dir=base_dir, prefix=".request-", suffix=".yaml")
            try:
                with os.fdopen(fd, "wb") as fh:
                    fh.write(text)
                mission = load_mission(tmp)
                if mission.site.name != site:
                    raise UavplanError(f"request for site {mission.site.name!r}, but this service plans {site!r}")
                with Ledger(state_dir(state), create=False) as ledger:
                    wear = {v.id: ledger.state(mission.identity(v.id)).damage for v in mission.vehicles}
                run = run_mission(mission, workers=workers, wear=wear)
                data = finite(summary(run))
                if run.result.success:
                    data["published"] = publish_run(publisher, mission, run, data)
                query.reply(str(query.key_expr), json.dumps(data, allow_nan=False).encode(),
                            encoding=zenoh.Encoding(FLEET_SCHEMA_ENC))
            except UavplanError as exc:
                msg = str(exc).replace(tmp, "<request>")
                query.reply_err(json.dumps({"error": msg}).encode())
            except Exception as exc:  # noqa: BLE001 - a service must survive any request
                query.reply_err(json.dumps({"error": f"internal error: {type(exc).__name__}: {exc}"}).encode())
            finally:
                Path(tmp).unlink(missing_ok=True)

    queryable = session.declare_queryable(f"uavplan/{site}/request", on_request)
    print(f"uavplan-fleet serve: planning requests on uavplan/{site}/request", file=sys.stderr, flush=True)
    if ready is not None:
        ready()
    try:
        while not stop.wait(0.2):
            pass
    finally:
        queryable.undeclare()
        publisher.close()
        token.undeclare()
        session.close()
    print("uavplan-fleet serve: stopped", file=sys.stderr, flush=True)
    return 0


def watch(conf: zenoh.Config, site: str | None, *, record: Path | None = None, count: int | None = None,
          timeout_s: float | None = None) -> int:
    """Print each plan as it arrives (and record it to MCAP); stops on SIGINT/SIGTERM, after ``count``
    plans, or after ``timeout_s``. Returns 0, or 1 if a count was asked for and not reached."""
    stop = _stop_event()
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
    from mcap.writer import CompressionType, Writer

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            w = Writer(fh, compression=CompressionType.ZSTD)
            w.start(profile="", library="uavplan watch")
            sid = w.register_schema("uavplan.Plan", "jsonschema", json.dumps({"title": "uavplan.Plan",
                                                                              "type": "object"}).encode())
            channels: dict[str, int] = {}
            for t_ns, key, data, enc in received:
                if key not in channels:
                    channels[key] = w.register_channel("/" + key, "json", sid, metadata={"encoding": enc})
                w.add_message(channels[key], log_time=t_ns, publish_time=t_ns, data=data)
            w.finish()
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
