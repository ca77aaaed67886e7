"""The long-running planner service (``uavplan-fleet serve``) over Zenoh.

A queryable on :func:`uavplan.io.zenoh_io.request_key` (``uavplan/<site>/@planner/request``) takes a mission
(YAML or JSON text) as the query payload, plans it through the same pipeline as ``uavplan-fleet plan``
(:func:`uavplan.fleet.pipeline.plan_and_deliver`), publishes every certified plan (and keeps the site's latest
plans, its own and those of one-shot ``plan`` runs, for plain ``get``), and replies with the summary (JSON) or
a clear error; it keeps serving after a bad request and stops cleanly on SIGINT/SIGTERM. Its liveliness token
``uavplan/<site>/planner`` exists while it runs.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import tempfile
import threading
from collections.abc import Callable
from pathlib import Path

import zenoh

from uavplan.errors import UavplanError
from uavplan.io.messages import FLEET_SCHEMA
from uavplan.io.zenoh_io import PlanPublisher, request_key

FLEET_SCHEMA_ENC = f"application/json;{FLEET_SCHEMA}"


def stop_event() -> threading.Event:
    """An event set by SIGINT or SIGTERM."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop


def serve(conf: zenoh.Config | zenoh.Session, site: str, *, base_dir: Path, workers: int = 1,
          ready: Callable[[], None] | None = None, state: str | None = None) -> int:
    """Serve planning requests for ``site`` until SIGINT/SIGTERM; returns the exit code (0). Every request is
    planned with the airframes' wear read from the aging ledger of ``state`` at that moment (never written).
    ``conf`` is a Zenoh config, or an open session that the service takes over (and closes)."""
    from .mission import load_mission
    from .pipeline import plan_and_deliver

    stop = stop_event()
    session = conf if isinstance(conf, zenoh.Session) else zenoh.open(conf)
    publisher = PlanPublisher(session, site, store=True)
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
                outcome = plan_and_deliver(mission, workers=workers, state=state, publisher=publisher)
                query.reply(str(query.key_expr), json.dumps(outcome.to_json(), allow_nan=False).encode(),
                            encoding=zenoh.Encoding(FLEET_SCHEMA_ENC))
            except UavplanError as exc:
                msg = str(exc).replace(tmp, "<request>")
                query.reply_err(json.dumps({"error": msg}).encode())
            except Exception as exc:  # noqa: BLE001 - a service must survive any request
                query.reply_err(json.dumps({"error": f"internal error: {type(exc).__name__}: {exc}"}).encode())
            finally:
                Path(tmp).unlink(missing_ok=True)

    queryable = session.declare_queryable(request_key(site), on_request)
    token = session.liveliness().declare_token(f"uavplan/{site}/planner")  # once requests are answered
    print(f"uavplan-fleet serve: planning requests on {request_key(site)}", file=sys.stderr, flush=True)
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
