"""Executors on this machine: this process (``--workers 1``) and a pool of local worker processes."""

from __future__ import annotations

import concurrent.futures as cf
import pickle
import signal
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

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
             context: str) -> list[Any]:
        return [fn(*item, self._site) for item in items]


class ProcessExecutor(Executor):
    """A pool of local worker processes (``--workers N``), each given the site once when it starts.

    Parameters
    ----------
    workers : number of processes, >= 1.
    initializer : called in each process with the site (stores it where ``fn`` finds it when given None).
    """

    def __init__(self, workers: int, initializer: Callable[[Any], None]) -> None:
        super().__init__(f"{workers} local processes", workers)
        self._initializer = initializer
        self._pool: Any = None

    def _start(self, site: Any) -> None:
        self.close()
        self._pool = cf.ProcessPoolExecutor(max_workers=self.report.workers, initializer=self._initializer,
                                            initargs=(site,))

    def _map(self, fn: Callable[..., Any], items: Sequence[tuple[Any, ...]], labels: Sequence[str],
             context: str) -> list[Any]:
        if self._pool is None:
            raise RuntimeError("ProcessExecutor.map before start")
        self.report.task_payload_bytes.extend(len(pickle.dumps(item, protocol=5)) for item in items)
        columns = [list(c) for c in zip(*items, strict=True)] if items else []
        return list(self._pool.map(fn, *columns, [None] * len(items)))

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
