"""Vehicle plans as Dask tasks (``--cluster tcp://HOST:PORT`` or ``--cluster local:N``).

The site is scattered to every worker with ``broadcast=True`` and each task names that one future, so a worker
deserialises the site once and every task on it shares that copy (a replacement worker fetches it from a peer).
A worker that dies is noticed through the scheduler's own ``remove-worker`` event on that worker's topic, which
lists the tasks it held; the scheduler reschedules those tasks (up to ``allowed-failures`` worker deaths per
task) and the run reports which vehicles' plans were re-run and which worker returned each result.
"""

from __future__ import annotations

import logging
import pickle
import uuid
from collections.abc import Callable, Sequence
from typing import Any

from uavplan.errors import ClusterError

from .base import Executor

WORKER_POLL_S = 1.0  # how often a running batch notes the cluster's workers
ALLOWED_FAILURES = 3  # worker deaths a task may witness before the scheduler gives it up (Dask's default)

HANDSHAKE_MAX_BYTES = 1 << 16  # a scheduler's greeting is some 60 bytes


def probe_scheduler(address: str, timeout_s: float) -> None:
    """Check, within ``timeout_s``, that a Dask scheduler listens at ``tcp://HOST:PORT``: a scheduler greets
    every connection with a handshake message (8-byte length, frame count and lengths, one msgpack map with
    ``python`` and ``pickle-protocol``). Anything else (an HTTP server, a listener that never answers, a closed
    port) raises ClusterError before Dask is trusted with the connection (it would read an HTTP reply's first
    8 bytes as a length of exbibytes, or retry for minutes)."""
    import socket
    import struct
    import time

    scheme, _, rest = address.partition("://")
    if scheme != "tcp":
        return  # TLS: Dask's own handshake, under its own timeout
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    deadline = time.monotonic() + timeout_s

    def left() -> float:
        t = deadline - time.monotonic()
        if t <= 0:
            raise TimeoutError
        return t

    def read(sock: socket.socket, n: int) -> bytes:
        out = b""
        while len(out) < n:
            sock.settimeout(left())
            chunk = sock.recv(n - len(out))
            if not chunk:
                raise ConnectionResetError("closed the connection")
            out += chunk
        return out

    where = f"cluster={address!r}"
    try:
        with socket.create_connection((host, int(port)), timeout=left()) as sock:
            (n,) = struct.unpack("<Q", read(sock, 8))
            if not 16 < n <= HANDSHAKE_MAX_BYTES:
                raise ClusterError(f"{where}: not a Dask scheduler (its first message announces {n} bytes); "
                                   f"give the address of `dask scheduler` (tcp://HOST:8786), or use local:N")
            body = read(sock, n)
    except TimeoutError:
        raise ClusterError(f"{where}: no Dask scheduler answered within {timeout_s:g} s (a listener there sent "
                           f"no Dask handshake); give the address of `dask scheduler`, or use local:N") from None
    except OSError as exc:
        raise ClusterError(f"{where}: no Dask scheduler answered within {timeout_s:g} s ({exc.strerror or exc}); "
                           f"start one with `dask scheduler`, or use local:N") from None
    try:
        import msgpack  # type: ignore[import-untyped]

        (frames,) = struct.unpack_from("<Q", body)
        lengths = struct.unpack_from(f"<{frames}Q", body, 8) if 0 < frames <= 16 else ()
        start = 8 + 8 * len(lengths)
        info = msgpack.unpackb(body[start:start + lengths[-1]], raw=False) if lengths else None
    except Exception:  # noqa: BLE001 - bytes from an unknown peer: anything but a handshake is refused
        info = None
    if not (isinstance(info, dict) and "pickle-protocol" in info and "python" in info):
        raise ClusterError(f"{where}: not a Dask scheduler (its greeting is not a Dask handshake); give the "
                           f"address of `dask scheduler` (tcp://HOST:8786), or use local:N")


def _limit_threads() -> None:
    """One BLAS thread per task slot: the workers already use every core (done once per process)."""
    global _THREADS_LIMITED
    if not _THREADS_LIMITED:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
        _THREADS_LIMITED = True


_THREADS_LIMITED = False


def _run_on_worker(fn: Callable[..., Any], args: tuple[Any, ...], site: Any) -> tuple[str, Any]:
    """The Dask task: ``fn(*args, site)`` with the worker's own copy of the site; returns (worker, result)."""
    from distributed import get_worker

    _limit_threads()
    return get_worker().address, fn(*args, site)


def _worker_versions() -> dict[str, str]:
    """Versions that decide whether a worker computes what this machine computes, bit for bit."""
    import importlib.metadata as md

    import uavplan

    def version(dist: str) -> str:
        try:
            return md.version(dist)
        except md.PackageNotFoundError:
            return "absent"

    return {"uavplan": uavplan.__version__, **{d: version(d) for d in ("numpy", "scipy", "osqp", "python-fcl",
                                                                       "trimesh", "networkx", "shapely")}}


class DaskExecutor(Executor):
    """Vehicle plans as Dask tasks on a scheduler at ``address`` or on a ``LocalCluster`` started here.

    Parameters
    ----------
    address : ``tcp://HOST:PORT`` of a running scheduler; or None with ``local_workers``.
    local_workers : start a LocalCluster of this many single-threaded worker processes on 127.0.0.1.
    connect_timeout_s : how long to wait for the scheduler and its first worker (default: Dask's
        ``distributed.comm.timeouts.connect``, e.g. ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=5s``).
    """

    def __init__(self, address: str | None = None, *, local_workers: int | None = None,
                 connect_timeout_s: float | None = None) -> None:
        try:
            import dask
            from distributed import Client, LocalCluster
        except ImportError:
            raise ClusterError("a Dask cluster needs Dask: pip install 'uavplan[cluster]' (here and on every "
                               "worker)") from None
        if (address is None) == (local_workers is None):
            raise ValueError("DaskExecutor: give exactly one of address and local_workers")
        if connect_timeout_s is None:
            connect_timeout_s = float(dask.utils.parse_timedelta(
                dask.config.get("distributed.comm.timeouts.connect"), default="s"))
        self._cluster: Any = None
        self._seen: set[str] = set()
        self._version_notes: list[str] = []
        self._site: Any = None
        self._run = uuid.uuid4().hex[:12]
        self._calls = 0
        if local_workers is not None:
            # the active memory manager would drop the site's replicas between waves (no task holds them then),
            # and every worker would fetch 10-100 MB again in the next wave: off for the clusters we start
            with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
                                  "distributed.scheduler.active-memory-manager.start": False}):
                self._cluster = LocalCluster(n_workers=local_workers, threads_per_worker=1, processes=True,
                                             host="127.0.0.1", dashboard_address="127.0.0.1:0",
                                             silence_logs=logging.CRITICAL)
            self.client = Client(self._cluster, timeout=connect_timeout_s)
            where = f"local:{local_workers}"
        else:
            assert address is not None
            import time

            t0 = time.monotonic()
            probe_scheduler(address, connect_timeout_s)  # before Dask reads anything from the peer
            try:
                self.client = Client(address, timeout=max(connect_timeout_s - (time.monotonic() - t0), 1.0))
            except (OSError, TimeoutError) as exc:
                raise ClusterError(f"cluster={address!r}: no Dask scheduler answered within "
                                   f"{connect_timeout_s:g} s ({type(exc).__name__}); start one with "
                                   f"`dask scheduler`, or use local:N") from None
            where = address
        try:
            # a LocalCluster is ready when all its workers are; an existing cluster may still be growing
            self.client.wait_for_workers(local_workers or 1, timeout=connect_timeout_s)
        except (OSError, TimeoutError):
            self.close()
            raise ClusterError(f"cluster={where!r}: the scheduler has no workers after {connect_timeout_s:g} s; "
                               f"start some with `dask worker {address or 'ADDRESS'} --nthreads 1`") from None
        self._check_workers(where)
        n = len(self.client.scheduler_info()["workers"])
        super().__init__(f"dask {where} ({n} workers)", n)

    def _check_workers(self, where: str) -> None:
        mine = _worker_versions()
        try:
            theirs: dict[str, dict[str, str]] = self.client.run(_worker_versions)
        except Exception as exc:  # noqa: BLE001 - a worker without uavplan cannot unpickle the function
            self.close()
            raise ClusterError(f"cluster={where!r}: a worker cannot run uavplan ({type(exc).__name__}: {exc}); "
                               f"install uavplan {mine['uavplan']} and its dependencies on every worker") from None
        for worker, v in sorted(theirs.items()):
            if v["uavplan"] != mine["uavplan"]:
                self.close()
                raise ClusterError(f"cluster={where!r}: worker {worker} runs uavplan {v['uavplan']}, this machine "
                                   f"{mine['uavplan']}; install the same version on every worker")
            diff = [f"{k} {v[k]} (here {mine[k]})" for k in mine if v.get(k) != mine[k]]
            if diff:
                self._version_notes.append(f"worker {worker} has {', '.join(diff)}: its plans may differ from "
                                           f"this machine's in the last bits")

    def _start(self, site: Any) -> None:
        self.report.notes.extend(self._version_notes)
        import time

        self.report.site_bytes = len(pickle.dumps(site, protocol=5))
        t0 = time.perf_counter()
        self._site = self.client.scatter(site, broadcast=True, hash=False)
        self.report.site_ship_s = time.perf_counter() - t0
        self._seen = set(self.client.ncores())

    def _map(self, fn: Callable[..., Any], items: Sequence[tuple[Any, ...]], labels: Sequence[str],
             context: str, on_done: Callable[[int], None]) -> list[Any]:
        from distributed import KilledWorker, wait
        from distributed.client import FutureCancelledError

        if self._site is None:
            raise RuntimeError("DaskExecutor.map before start")
        self._calls += 1
        keys = [f"uavplan-plan-{self._run}-{self._calls}-{k}" for k in range(len(items))]
        self.report.task_payload_bytes.extend(len(pickle.dumps((fn, item), protocol=5)) for item in items)
        futures = [self.client.submit(_run_on_worker, fn, item, self._site, key=key, pure=False)
                   for item, key in zip(items, keys, strict=True)]
        try:
            while True:  # note every worker that takes part, to read its removal event afterwards
                self._seen |= set(self.client.ncores())
                try:
                    wait(futures, timeout=WORKER_POLL_S)
                    break
                except TimeoutError:
                    continue
            out = self.client.gather(futures)
            for k in range(len(futures)):  # (reported when the batch is in: the scheduler keeps the order)
                on_done(k)
        except FutureCancelledError:
            raise ClusterError("the Dask cluster lost the site data with every worker that held it; "
                               "plan again") from None
        except KilledWorker as exc:
            task = getattr(exc, "task", None)
            label = labels[keys.index(task)] if task in keys else str(task)
            raise ClusterError(f"vehicle {label!r}: its plan task was on {ALLOWED_FAILURES + 1} workers that "
                               f"died (allowed-failures {ALLOWED_FAILURES}); giving up") from None
        finally:
            del futures
        by_key = dict(zip(keys, labels, strict=True))
        for key, (worker, _) in zip(keys, out, strict=True):
            self.report.computed_on[by_key[key]] = worker
        self._note_lost_workers(by_key, labels, context)
        return [r for _, r in out]

    def _note_lost_workers(self, by_key: dict[str, str], labels: Sequence[str], context: str) -> None:
        """The scheduler logs ``remove-worker`` (with the tasks the worker held) on the worker's own topic."""
        where = f" during {context}" if context else ""
        alive = set(self.client.ncores())
        for worker in sorted(self._seen - alive - set(self.report.workers_lost)):
            events = [m for _, m in self.client.get_events(worker)
                      if isinstance(m, dict) and m.get("action") == "remove-worker"]
            held: set[str] = set()
            for m in events:
                held |= set(m.get("processing-tasks", ())) | set(m.get("lost-computed-tasks", ()))
            ours = sorted({by_key[k] for k in held if k in by_key}, key=list(labels).index)
            if events and all(m.get("expected") for m in events) and not ours:
                continue  # retired on purpose and held none of ours: nothing to report
            self.report.workers_lost.append(worker)
            self.report.tasks_rerun[worker] = ours
            if ours:
                elsewhere = sorted({self.report.computed_on[v] for v in ours})
                self.report.notes.append(
                    f"worker {worker} lost{where}; {len(ours)} vehicle plan{'s' if len(ours) != 1 else ''} "
                    f"it held re-run on {', '.join(elsewhere)}: {', '.join(ours)}")
            else:
                self.report.notes.append(f"worker {worker} lost{where}; it held none of this run's tasks")

    def close(self) -> None:
        client = getattr(self, "client", None)
        if client is not None:
            client.close()
            self.client = None  # type: ignore[assignment]
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None
