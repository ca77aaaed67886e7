"""Where a fleet's vehicle plans run: the executor interface and its report (pymoo's parallelism as an
injected strategy). Every executor runs the same task function on the same inputs and hands back the results
in input order, so a fleet's plans do not depend on where they ran. The site (world meshes with their distance
surrogates, FCL twin, geofence) travels to each worker once; a task carries only one vehicle's problem (its
world stripped), its seed and round, and the trajectories it must deconflict against."""

from __future__ import annotations

import statistics
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any


@dataclass
class ExecutionReport:
    """How a run was executed: what ran where, how big the tasks were, which workers were lost."""

    executor: str
    workers: int
    tasks: int = 0
    task_payload_bytes: list[int] = field(default_factory=list)  # pickled size of each task's arguments
    site_bytes: int | None = None  # pickled size of the site, sent once per worker (Dask only)
    site_ship_s: float | None = None  # wall time to scatter it to every worker (Dask only)
    workers_lost: list[str] = field(default_factory=list)
    tasks_rerun: dict[str, list[str]] = field(default_factory=dict)  # lost worker -> task labels re-run
    computed_on: dict[str, str] = field(default_factory=dict)  # task label -> worker that returned it
    notes: list[str] = field(default_factory=list)
    batches: list[dict[str, Any]] = field(default_factory=list)  # context, tasks, wall_s (and task_s if known)

    def to_dict(self) -> dict[str, Any]:
        p = self.task_payload_bytes
        return {
            "executor": self.executor, "workers": self.workers, "tasks": self.tasks,
            "task_payload_bytes": {"median": statistics.median(p), "max": max(p)} if p else None,
            "site_bytes": self.site_bytes, "site_ship_s": self.site_ship_s, "workers_lost": list(self.workers_lost),
            "tasks_rerun": {k: list(v) for k, v in self.tasks_rerun.items()}, "notes": list(self.notes),
        }


class Executor(ABC):
    """Runs ``fn(*args, site)`` for many argument tuples against one site, results in input order."""

    def __init__(self, description: str, workers: int) -> None:
        self.report = ExecutionReport(description, workers)

    def start(self, site: Any) -> None:
        """Make ``site`` available to the workers (once per run); starts a fresh report."""
        self.report = ExecutionReport(self.report.executor, self.report.workers)
        self._start(site)

    @abstractmethod
    def _start(self, site: Any) -> None: ...

    @abstractmethod
    def _map(self, fn: Callable[..., Any], items: Sequence[tuple[Any, ...]], labels: Sequence[str],
             context: str, on_done: Callable[[int], None]) -> list[Any]: ...

    def map(self, fn: Callable[..., Any], items: Sequence[tuple[Any, ...]], labels: Sequence[str], *,
            context: str = "", on_done: Callable[[int], None] | None = None) -> list[Any]:
        """``[fn(*item, site) for item in items]``, computed wherever this executor computes.

        Parameters
        ----------
        fn : a module-level function (workers import it by name).
        items : argument tuples, without the site.
        labels : one name per item for reports (a vehicle id).
        context : where in the run this batch belongs (e.g. "round 1"), for reports.
        on_done : called with an item's index as soon as its result is in (progress reports).
        """
        import time

        self.report.tasks += len(items)
        t0 = time.perf_counter()
        out = self._map(fn, items, labels, context, on_done or (lambda k: None))
        self.report.batches.append({"context": context, "tasks": len(items), "wall_s": time.perf_counter() - t0})
        return out

    def close(self) -> None:
        """Release workers and connections; idempotent."""
        return None  # nothing to release in this process

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
