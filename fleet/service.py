"""The long-running planner service (``uavplan-fleet serve``) over Zenoh, hardened for a network.

A queryable on :func:`uavplan.io.zenoh_io.request_key` (``uavplan/<site>/@planner/request``: the verbatim
``@planner`` chunk keeps wildcard queries over the site's plans from reaching it) takes a mission (YAML or JSON
text) as the query payload, plans it through the same pipeline as ``uavplan-fleet plan``
(:func:`uavplan.fleet.pipeline.plan_and_deliver`), publishes every certified plan (and keeps the site's latest
plans, its own and those of one-shot ``plan`` runs, for plain ``get``), and replies with the summary
(``application/json;uavplan.FleetSummary/1``) or a one-line JSON error ``{"error": "...", "code": "..."}``
(encoding ``application/json``). Its liveliness token
``uavplan/<site>/planner`` exists while it runs.

What a client cannot do (:class:`Limits`):

- **Leave a query unanswered.** Every query on the request key gets exactly one reply, and the query is
  finalised right after it, whatever happened (schema error, crash of the planning process, time limit,
  shutdown). A query on a wildcard that merely covers the request key (a ground station's late-joiner query
  on ``uavplan/<site>/**``) is not a request: it is finalised at once without a reply from the planner.
- **Read files.** Mesh paths are relative to ``--missions-dir`` and confined to it (no absolute path, no escape
  by ``..`` or a symbolic link); a missing file and a forbidden one get the same message
  (:func:`uavplan.fleet.mission.load_mission_bytes`).
- **Ask for unbounded work.** A request of more than ``max_request_bytes`` is refused unread; a mission whose
  budget, sum over vehicles of particles x iterations x subproblems (the mission's ``planner`` section, the
  same for every vehicle, so particles x iterations x subproblems x vehicles), exceeds ``max_budget`` is
  refused before planning; every request has ``time_limit_s`` from its arrival to its reply, after which
  its planning process is killed and the reply says so; and a planning process may use at most
  ``max_memory_mb`` of address space.
- **Block other clients.** Requests are planned in a bounded pool of ``jobs`` worker processes (each its own
  process group, killed with everything it started when its request runs out of time); up to ``queue`` more
  wait for a free worker; a request beyond that is answered at once with ``code: "busy"``.
- **Keep it running.** SIGTERM or SIGINT stops it within about a second, long requests included: queued and
  running requests are answered ``code: "stopping"``, the worker processes are killed, and ``serve`` returns 0.

Error codes: ``bad_request`` (the mission cannot be used: one line naming field and line, as ``validate``
prints), ``too_large``, ``over_budget``, ``over_memory``, ``busy``, ``time_limit``, ``stopping``, ``internal``
(the planning process died or failed unexpectedly; the service carries on with a new one).
"""

from __future__ import annotations

import json
import multiprocessing
import multiprocessing.connection
import os
import queue
import re
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

from uavplan.errors import UavplanError
from uavplan.io.messages import FLEET_SCHEMA
from uavplan.io.zenoh_io import PlanPublisher, planner_token, request_key

from .limits import Limits, request_budget
from .publish import Publication
from .ros2 import Ros2Collector, Ros2Plans, Ros2Settings, settings_of

FLEET_SCHEMA_ENC = f"application/json;{FLEET_SCHEMA}"
ERROR_ENC = zenoh.Encoding.APPLICATION_JSON
REQUEST_LABEL = "<request>"
"""How messages name the mission of a request."""


class RequestError(UavplanError):
    """A request refused with an error code (see the module docstring)."""

    def __init__(self, code: str, text: str) -> None:
        super().__init__(text)
        self.code = code


def error_payload(code: str, text: str) -> bytes:
    """The JSON of an error reply: one line."""
    return json.dumps({"error": " ".join(str(text).split()), "code": code}).encode()


def check_missions_dir(path: Path) -> str | None:
    """Why ``path`` cannot serve as the missions folder (missing, not a folder, not readable, not writable),
    or None when it can."""
    if not path.exists():
        return f"--missions-dir {path}: no such folder; create it or name an existing one"
    if not path.is_dir():
        return f"--missions-dir {path}: is not a folder"
    if not os.access(path, os.R_OK | os.X_OK):
        return f"--missions-dir {path}: cannot be read by this user; grant read access or name another folder"
    if not os.access(path, os.W_OK):
        return f"--missions-dir {path}: is not writable by this user; grant write access or name another folder"
    return None


def zenoh_error_text(exc: BaseException) -> str:
    """One line of a Zenoh error, without its Rust source locations."""
    text = str(exc)
    m = re.search(r'msg: "(.*?)"', text)
    if m is not None:
        text = m.group(1)
    text = re.sub(r" at /\S+:\d+\.?", "", text)
    return " ".join(text.split())


def stop_event() -> threading.Event:
    """An event set by SIGINT or SIGTERM."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop


# ---------------------------------------------------------------------------------------------- worker process


class _Collector(PlanPublisher):
    """A stand-in for the service's publisher inside a worker process: records what would be published, for
    the service to publish from its own session."""

    def __init__(self) -> None:  # no session: nothing is sent from the worker
        self.records: list[tuple[str, str, dict[str, Any]]] = []
        self.sent = self.matched = 0
        self.via = "the planner service's session"

    def publish_plan(self, vehicle: str, payload: dict[str, Any]) -> bool:
        self.records.append(("plan", vehicle, payload))
        return False  # the service publishes it, and counts the matches in its reply

    def publish_fleet(self, summary: dict[str, Any]) -> bool:
        self.records.append(("fleet", "", summary))
        return False

    def close(self) -> None:
        pass


@dataclass(frozen=True)
class _WorkerConfig:
    site: str
    missions_dir: str
    workers: int
    state: str | None
    max_budget: int
    max_memory_mb: int = 0
    ros2: Ros2Settings | None = None
    """The service's ROS 2 publication (``serve --ros2``), or None: then a request's ``outputs.ros2.topics``."""


def _plan_request(raw: bytes, cfg: _WorkerConfig) -> tuple[bool, bytes, str, list[tuple[str, str, dict[str, Any]]]]:
    """Validate, budget and plan one request: (ok, reply payload, error code, what to publish)."""
    from .mission import load_mission_bytes
    from .pipeline import plan_and_deliver

    root = os.path.realpath(cfg.missions_dir)
    try:
        mission = load_mission_bytes(raw, label=REQUEST_LABEL, meshes_in=Path(root))
        if mission.site.name != cfg.site:
            raise RequestError("bad_request", f"{REQUEST_LABEL}: site.name: this service plans {cfg.site!r}, "
                                              f"got {mission.site.name!r}")
        p = mission.planner
        budget = request_budget(p.particles, p.iterations, p.subproblems, len(mission.vehicles))
        if budget > cfg.max_budget:
            raise RequestError("over_budget", f"{REQUEST_LABEL}: planner: particles x iterations x subproblems x "
                                              f"vehicles must be <= {cfg.max_budget:,} on this service, got "
                                              f"{p.particles} x {p.iterations} x {p.subproblems} x "
                                              f"{len(mission.vehicles)} = {budget:,}")
        collector = _Collector()
        spec = mission.outputs.ros2
        ros = (Ros2Collector(cfg.site, cfg.ros2 or settings_of(spec)) if cfg.ros2 is not None
               or (spec is not None and spec.topics) else None)
        outcome = plan_and_deliver(mission, workers=cfg.workers, state=cfg.state, publisher=collector, ros2=ros)
        body = json.dumps(outcome.to_json(), allow_nan=False).encode()
        extra = [] if ros is None else [("ros2", v, {"settings": ros.settings, "path": p, "trajectory": t})
                                        for v, p, t in ros.records]
        return True, body, "", collector.records + extra
    except RequestError as exc:
        return False, error_payload(exc.code, str(exc)), exc.code, []
    except MemoryError as exc:
        text = (f"the request needs more memory than this service allows a planning process "
                f"({cfg.max_memory_mb:,} MiB): {exc}")
        return False, error_payload("over_memory", text), "over_memory", []
    except UavplanError as exc:  # the server's own folder layout is not the client's business
        return False, error_payload("bad_request", str(exc).replace(root + os.sep, "")), "bad_request", []
    except Exception as exc:  # noqa: BLE001 - a service must survive any request
        text = f"internal error: {type(exc).__name__}: {exc}".replace(root + os.sep, "")
        return False, error_payload("internal", text), "internal", []


def _orphan_guard(parent: int) -> None:
    """End this worker once its service has gone (killed without a chance to end it)."""
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(1)


def _worker_main(conn: multiprocessing.connection.Connection, cfg: _WorkerConfig, parent: int) -> None:
    """A worker process: its own process group (so that the service can kill it with whatever it started),
    deaf to the terminal's Ctrl-C (the service stops it), planning one request after the other."""
    os.setpgid(0, 0)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    threading.Thread(target=_orphan_guard, args=(parent,), daemon=True).start()
    if cfg.max_memory_mb > 0:
        import resource

        _, hard = resource.getrlimit(resource.RLIMIT_AS)
        want = cfg.max_memory_mb << 20
        resource.setrlimit(resource.RLIMIT_AS, (want if hard == resource.RLIM_INFINITY else min(want, hard), hard))
    from . import pipeline  # noqa: F401 - import the planner before the first request arrives

    conn.send(("ready",))
    while True:
        try:
            raw = conn.recv_bytes()
        except (EOFError, OSError):
            return
        conn.send(_plan_request(raw, cfg))


class _Worker:
    """One worker process and its pipe, started again after it is killed or dies."""

    def __init__(self, cfg: _WorkerConfig) -> None:
        self.cfg = cfg
        self.proc: Any = None
        self.conn: multiprocessing.connection.Connection | None = None
        self.closed = False
        self._lock = threading.Lock()

    def start(self) -> None:
        """Start a worker process (none once the service is closing)."""
        with self._lock:
            if self.closed:
                return
            # spawn: never fork a process that runs a Zenoh session; not daemonic, so that --workers N can
            # start its own pool (it is killed as a process group instead)
            ctx = multiprocessing.get_context("spawn")
            mine, theirs = ctx.Pipe()
            self.proc = ctx.Process(target=_worker_main, args=(theirs, self.cfg, os.getpid()), daemon=False,
                                    name="uavplan-serve-worker")
            self.proc.start()
            theirs.close()
            self.conn = mine

    def kill(self, *, final: bool = False) -> None:
        """Kill the worker's whole process group and reap it; ``final``: start no other one."""
        with self._lock:
            self.closed = self.closed or final
            proc, self.proc = self.proc, None
            conn, self.conn = self.conn, None
        if conn is not None:
            conn.close()
        if proc is None:
            return
        for target in (lambda: os.killpg(proc.pid, signal.SIGKILL), lambda: os.kill(proc.pid, signal.SIGKILL)):
            try:
                target()
            except (ProcessLookupError, PermissionError):
                pass
        proc.join(timeout=5.0)

    def wait_ready(self, timeout_s: float, stop: threading.Event) -> bool:
        """Wait until the worker has imported the planner (its 'ready'), at most ``timeout_s`` or until
        ``stop`` is set; True if it is ready."""
        end = time.monotonic() + timeout_s
        conn = self.conn
        try:
            while conn is not None and not stop.is_set() and time.monotonic() < end:
                if conn.poll(0.1):
                    return bool(conn.recv() == ("ready",))
        except (EOFError, OSError):
            pass
        return False

    def alive(self) -> bool:
        return self.proc is not None and self.proc.is_alive()


# ------------------------------------------------------------------------------------------------- the service


@dataclass
class _Job:
    query: zenoh.Query
    raw: bytes
    deadline: float


def answer(query: zenoh.Query, key: str, payload: bytes, *, ok: bool, encoding: zenoh.Encoding) -> None:
    """Reply once and finalise the query at once (the querier's ``get`` ends then, not at its timeout)."""
    try:
        if ok:
            query.reply(key, payload, encoding=encoding)
        else:
            query.reply_err(payload, encoding=encoding)
    except Exception:  # noqa: BLE001, S110 - the session may be closing; the query is dropped below anyway
        pass
    finally:
        try:
            query.drop()
        except Exception:  # noqa: BLE001, S110
            pass


class PlannerService:
    """The queryable, the bounded pool of worker processes, and the publisher of certified plans."""

    def __init__(self, session: zenoh.Session, site: str, *, base_dir: Path, limits: Limits, workers: int = 1,
                 state: str | None = None, stop: threading.Event | None = None,
                 ros2: Ros2Settings | None = None) -> None:
        self.session, self.site, self.limits = session, site, limits
        self.key = request_key(site)
        self.publisher = PlanPublisher(session, site, store=True)
        self._publish_lock = threading.Lock()
        self._slots = threading.BoundedSemaphore(limits.jobs + limits.queue)
        self._jobs: queue.Queue[_Job | None] = queue.Queue()
        self.stopping = threading.Event()
        self.ros2: dict[Ros2Settings, Ros2Plans] = {}  # a node per ROS 2 domain and wire asked for
        cfg = _WorkerConfig(site, str(base_dir), workers, state, limits.max_budget, limits.max_memory_mb, ros2)
        self._workers = [_Worker(cfg) for _ in range(limits.jobs)]
        self._threads = [threading.Thread(target=self._dispatch, args=(w,), daemon=True, name=f"serve-{i}")
                         for i, w in enumerate(self._workers)]
        self._token: Any = None
        self._queryable: Any = None
        try:
            for w in self._workers:
                w.start()
            for w in self._workers:  # answer the first requests at full speed (a worker not ready in time is
                w.wait_ready(120.0, stop or threading.Event())  # one whose request waits for its imports)
            for t in self._threads:
                t.start()
            # the queryable before the token: a client that sees the token may ask at once, and the two
            # declarations travel in order, so its query is routed to a queryable that exists
            self._queryable = session.declare_queryable(self.key, self._on_query)
            self._token = session.liveliness().declare_token(planner_token(site))
        except BaseException:
            self.close()
            raise

    def _fail(self, query: zenoh.Query, code: str, text: str) -> None:
        answer(query, self.key, error_payload(code, text), ok=False, encoding=ERROR_ENC)

    def _on_query(self, query: zenoh.Query) -> None:
        """Zenoh's callback: answer at once what can be answered at once, queue the rest."""
        arrived = time.monotonic()
        try:
            if str(query.key_expr) != self.key:  # a wildcard query (a ground station's uavplan/<site>/**) is
                query.drop()                     # not a request: finalised at once, without a reply
                return None
            if self.stopping.is_set():
                return self._fail(query, "stopping", "the service is stopping; send the request again later")
            raw = query.payload.to_bytes() if query.payload is not None else b""
            if len(raw) > self.limits.max_request_bytes:
                return self._fail(query, "too_large", f"{REQUEST_LABEL}: the request must be at most "
                                                      f"{self.limits.max_request_bytes:,} bytes, got {len(raw):,}")
            if not self._slots.acquire(blocking=False):
                return self._fail(query, "busy", f"the service is busy ({self.limits.jobs} requests planning, "
                                                 f"{self.limits.queue} waiting); send the request again later")
            self._jobs.put(_Job(query, raw, arrived + self.limits.time_limit_s))
        except Exception as exc:  # noqa: BLE001 - every query gets its reply
            self._fail(query, "internal", f"internal error: {type(exc).__name__}: {exc}")
        return None

    def _dispatch(self, worker: _Worker) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            try:
                self._run(worker, job)
            except Exception as exc:  # noqa: BLE001 - every query gets its reply
                self._fail(job.query, "internal", f"internal error: {type(exc).__name__}: {exc}")
            finally:
                self._slots.release()

    def _run(self, worker: _Worker, job: _Job) -> None:
        limit = self.limits.time_limit_s
        if self.stopping.is_set():
            return self._fail(job.query, "stopping", "the service stopped before planning this request")
        if time.monotonic() >= job.deadline:  # waited out its time in the queue: the worker stays warm
            return self._fail(job.query, "time_limit", f"the request waited longer than this service's time "
                                                       f"limit of {limit:g} s for a free planning process")
        if not worker.alive():
            worker.kill()
            worker.start()
        conn = worker.conn
        try:
            if conn is None:
                raise EOFError("no worker process")
            conn.send_bytes(job.raw)
            while True:
                remaining = job.deadline - time.monotonic()
                if self.stopping.is_set():
                    worker.kill()
                    return self._fail(job.query, "stopping", "the service stopped while planning this request")
                if remaining <= 0:
                    worker.kill()
                    worker.start()
                    return self._fail(job.query, "time_limit", f"the request took longer than this service's "
                                                               f"time limit of {limit:g} s and was cancelled")
                if conn.poll(min(remaining, 0.1)):
                    msg = conn.recv()
                    if msg[0] == "ready":
                        continue
                    break
        except (EOFError, OSError):
            if self.stopping.is_set():
                return self._fail(job.query, "stopping", "the service stopped while planning this request")
            code = None
            if worker.proc is not None:
                worker.proc.join(timeout=2.0)  # its pipe closes just before it is reaped
                code = worker.proc.exitcode
            worker.kill()
            worker.start()
            how = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
            return self._fail(job.query, "internal", f"internal error: the planning process ended ({how}) "
                                                     f"while planning this request")
        ok, body, _code, sent = msg
        if ok:
            plans = matched = 0
            with self._publish_lock:  # one publisher for every worker
                ros_matched = 0
                for kind, vehicle, payload in sent:
                    if kind == "plan":
                        matched += self.publisher.publish_plan(vehicle, payload)
                        plans += 1
                    elif kind == "ros2":
                        ros = self.ros2.get(payload["settings"])
                        if ros is None:
                            ros = self.ros2[payload["settings"]] = Ros2Plans(self.session, self.site,
                                                                             payload["settings"])
                        ros_matched += ros.publish_vehicle(vehicle, payload["path"], payload["trajectory"])
                    else:
                        self.publisher.publish_fleet(payload)
            if plans:  # the reply counts what the service's own session reached
                reply = json.loads(body)
                reply["published"] = matched
                reply["publication"] = Publication(plans, matched, self.publisher.via).to_json()
                if isinstance(reply.get("ros2"), dict):  # what the service's own node reached
                    reply["ros2"]["matched"] = ros_matched
                body = json.dumps(reply, allow_nan=False).encode()
            answer(job.query, self.key, body, ok=True, encoding=zenoh.Encoding(FLEET_SCHEMA_ENC))
        else:
            answer(job.query, self.key, body, ok=False, encoding=ERROR_ENC)
        return None

    def close(self) -> None:
        """Stop: no new queries, every queued and running request answered 'stopping', workers killed."""
        self.stopping.set()
        try:
            if self._queryable is not None:
                self._queryable.undeclare()
        except Exception:  # noqa: BLE001, S110 - stopping anyway
            pass
        while True:  # queued requests: answered here, not planned
            try:
                job = self._jobs.get_nowait()
            except queue.Empty:
                break
            if job is not None:
                self._fail(job.query, "stopping", "the service stopped before planning this request")
                self._slots.release()
        for w in self._workers:
            w.kill(final=True)
        for _ in self._threads:
            self._jobs.put(None)
        for t in self._threads:
            if t.is_alive():
                t.join(timeout=2.0)
        self.publisher.close()
        for ros in self.ros2.values():
            ros.close()
        if self._token is not None:
            self._token.undeclare()


def serve(conf: zenoh.Config | zenoh.Session, site: str, *, base_dir: Path, workers: int = 1,
          ready: Callable[[], None] | None = None, state: str | None = None, limits: Limits | None = None,
          ros2: Ros2Settings | None = None) -> int:
    """Serve planning requests for ``site`` until SIGINT/SIGTERM; returns the exit code (0 after a requested
    stop). Every request is planned with the airframes' wear read from the aging ledger of ``state`` at that
    moment (never written), with ``workers`` processes of its own. ``conf`` is a Zenoh config, or an open
    session that the service takes over (and closes)."""
    limits = limits or Limits()
    stop = stop_event()
    try:
        session = conf if isinstance(conf, zenoh.Session) else zenoh.open(conf)
    except zenoh.ZError as exc:
        raise UavplanError(f"cannot open the Zenoh session: {zenoh_error_text(exc)}; check --listen and "
                           f"--zenoh-config") from None
    try:
        service = PlannerService(session, site, base_dir=base_dir, limits=limits, workers=workers, state=state,
                                 stop=stop, ros2=ros2)
        print(f"uavplan-fleet serve: planning requests on {service.key} ({limits.jobs} at a time, "
              f"{limits.queue} waiting, {limits.time_limit_s:g} s each)", file=sys.stderr, flush=True)
        if ready is not None:
            ready()
        try:
            while not stop.wait(0.2):
                pass
        finally:
            service.close()
    finally:
        session.close()
    print("uavplan-fleet serve: stopped", file=sys.stderr, flush=True)
    return 0
