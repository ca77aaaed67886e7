"""Executors on this machine: this process (``--workers 1``) and a pool of local worker processes."""

from __future__ import annotations

import concurrent.futures as cf
import pickle
import signal
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from uavplan.errors import ClusterError

from .base import Executor


def worker_signals() -> None:
    """In a worker process: Ctrl-C (sent to the whole process group) is the parent's to report, and SIGTERM
    stops the worker (the parent's handler, inherited by fork, would unwind only the task)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def stop_pool(pool: cf.ProcessPoolExecutor) -> None:
    """Stop a pool now, without waiting for its running tasks (interrupted or failed)."""
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        proc.kill()
    pool.shutdown(wait=False, cancel_futures=True)


@contextmanager
def worker_pool(workers: int) -> Iterator[cf.ProcessPoolExecutor]:
    """A process pool whose workers leave Ctrl-C to this process, stopped at once when the block fails."""
    pool = cf.ProcessPoolExecutor(max_workers=workers, initializer=worker_signals)
    try:
        yield pool
    except BaseException:
        stop_pool(pool)
        raise
    pool.shutdown()


class InlineExecutor(Executor):
    """Everything in this process, one task after the other (``--workers 1``)."""

    def __init__(self) -> None:
        super().__init__("in-process", 1)
        self._site: Any = None

    def _start(self, site: Any) -> None:
        self._site = site

    def _map(self, fn: Callable[..., Any], items: Sequence[tuple[Any, ...]], labels: Sequence[str],
             context: str, on_done: Callable[[int], None]) -> list[Any]:
        out = []
        for k, item in enumerate(items):
            out.append(fn(*item, self._site))
            on_done(k)
        return out


REBUILDS = 3  # pools rebuilt within one batch after lost workers before the run gives up


class ProcessExecutor(Executor):
    """A pool of local worker processes (``--workers N``), each given the site once when it starts.

    A worker process that dies (killed, out of memory) breaks Python's pool and every task still outstanding in
    it; the pool is then rebuilt and those tasks are submitted again, so the batch completes with the results
    it would have had (a task's result depends only on its inputs). The lost worker (pid and exit code) and
    the tasks re-run go to the report (``workers_lost``, ``tasks_rerun``); after REBUILDS losses in one batch
    the run stops with :class:`uavplan.errors.ClusterError`.

    Parameters
    ----------
    workers : number of processes, >= 1.
    initializer : called in each process with the site (stores it where ``fn`` finds it when given None).
    """

    def __init__(self, workers: int, initializer: Callable[[Any], None]) -> None:
        super().__init__(f"{workers} local processes", workers)
        self._initializer = initializer
        self._pool: Any = None
        self._site: Any = None

    def _start(self, site: Any) -> None:
        self.close()
        self._site = site
        self._open()

    def _open(self) -> None:
        self._pool = cf.ProcessPoolExecutor(max_workers=self.report.workers, initializer=self._initializer,
                                            initargs=(self._site,))

    def worker_pids(self) -> list[int]:
        """Process ids of the pool's current workers (those started so far)."""
        procs = getattr(self._pool, "_processes", None) or {}
        return sorted(int(pid) for pid in procs)

    @staticmethod
    def _dead_workers(procs: dict[int, Any]) -> list[str]:
        """The workers of ``procs`` (pid -> Process, taken before the pool broke) that died on their own: the
        pool terminates the others (SIGTERM) once one is lost."""
        dead = [(pid, p.exitcode) for pid, p in sorted(procs.items()) if p.exitcode is not None]
        own = [(pid, c) for pid, c in dead if c != -signal.SIGTERM] or dead
        return [f"local pid {pid} (exit code {c})" for pid, c in own] or ["a local worker process (pid unknown)"]

    def _map(self, fn: Callable[..., Any], items: Sequence[tuple[Any, ...]], labels: Sequence[str],
             context: str, on_done: Callable[[int], None]) -> list[Any]:
        from concurrent.futures.process import BrokenProcessPool

        if self._pool is None:
            raise RuntimeError("ProcessExecutor.map before start")
        self.report.task_payload_bytes.extend(len(pickle.dumps(item, protocol=5)) for item in items)
        results: dict[int, Any] = {}
        for rebuild in range(REBUILDS + 1):
            futures: dict[int, Any] = {}
            # the workers, to name a lost one afterwards: those alive before the wave (one may die between two
            # waves, and then the submission itself finds the pool broken) and those the wave starts
            procs: dict[int, Any] = dict(getattr(self._pool, "_processes", None) or {})
            try:
                for k in range(len(items)):
                    if k not in results:
                        futures[k] = self._pool.submit(fn, *items[k], None)
                procs.update(getattr(self._pool, "_processes", None) or {})
                index = {fut: k for k, fut in futures.items()}
                for fut in cf.as_completed(futures.values()):
                    k = index[fut]
                    results[k] = fut.result()
                    on_done(k)
                break
            except BrokenProcessPool:
                for k, fut in futures.items():  # keep what finished before the loss
                    if k not in results and fut.done() and not fut.cancelled() and fut.exception() is None:
                        results[k] = fut.result()
                self._pool.shutdown(wait=True, cancel_futures=True)  # the broken pool's processes are reaped
                for proc in procs.values():
                    proc.join(timeout=5.0)
                lost = self._dead_workers(procs)
                rerun = [labels[k] for k in range(len(items)) if k not in results]
                where = f" during {context}" if context else ""
                for w in lost:
                    self.report.workers_lost.append(w)
                    self.report.tasks_rerun[w] = rerun if w == lost[0] else []
                self.report.notes.append(f"{lost[0]} lost{where}; the pool was restarted and {len(rerun)} "
                                         f"outstanding vehicle plan{'s' if len(rerun) != 1 else ''} re-run")
                if rebuild == REBUILDS:
                    self._pool = None
                    raise ClusterError(f"local workers were lost {REBUILDS + 1} times{where}; the vehicle plans "
                                       f"{', '.join(rerun[:5])}{' ...' if len(rerun) > 5 else ''} did not complete"
                                       ) from None
                self._open()
        return [results[k] for k in range(len(items))]

    def __exit__(self, exc_type: object = None, *exc: object) -> None:
        if exc_type is not None and self._pool is not None:
            # interrupted or failed: do not wait for the running plans (minutes); stop the workers now
            stop_pool(self._pool)
            self._pool = None
        self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
