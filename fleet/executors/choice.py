"""What ``workers`` and ``cluster`` ask for, checked before anything starts, and the executor that runs it."""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from uavplan.errors import ClusterError

from .base import Executor
from .dask_cluster import DaskExecutor
from .local import InlineExecutor, ProcessExecutor

_LOCAL = re.compile(r"local:(\d+)")
_ADDRESS = re.compile(r"(tcp|tls)://(\[[0-9a-fA-F:]+\]|[A-Za-z0-9.\-]+):(\d{1,5})")
CLUSTER_HELP = "tcp://HOST:PORT (a running Dask scheduler) or local:N (a Dask cluster of N local worker processes)"

@dataclass(frozen=True)
class ExecutorChoice:
    """What ``workers`` and ``cluster`` ask for (validated, nothing started yet)."""

    workers: int = 1
    cluster: str | None = None  # "local:N" or a scheduler address

    @property
    def local_dask_workers(self) -> int | None:
        m = _LOCAL.fullmatch(self.cluster or "")
        return int(m.group(1)) if m else None

    @property
    def build_workers(self) -> int:
        """Local processes for building the site's surrogates."""
        return self.local_dask_workers or (self.workers if self.cluster is None else 1)


def parse_executor(workers: int = 1, cluster: str | None = None) -> ExecutorChoice:
    """Check ``workers`` and ``cluster``; raises ClusterError naming the parameter and what was wrong."""
    if workers < 1:
        raise ClusterError(f"workers must be >= 1, got {workers}")
    if cluster is None:
        return ExecutorChoice(workers, None)
    if workers != 1:
        raise ClusterError(f"workers={workers} and cluster={cluster!r} exclude each other: the cluster's "
                           f"workers do the planning (for N local Dask workers give cluster='local:N')")
    m = _LOCAL.fullmatch(cluster)
    if m:
        if int(m.group(1)) < 1:
            raise ClusterError(f"cluster={cluster!r}: local:N needs N >= 1 workers")
        return ExecutorChoice(1, cluster)
    m = _ADDRESS.fullmatch(cluster)
    if m is None or not 0 < int(m.group(3)) < 65536:
        raise ClusterError(f"cluster={cluster!r}: expected {CLUSTER_HELP}")
    return ExecutorChoice(1, cluster)


def open_executor(choice: ExecutorChoice, initializer: Callable[[Any], None]) -> Executor:
    """Start what ``choice`` names: InlineExecutor, ProcessExecutor or DaskExecutor."""
    if choice.cluster is None:
        return InlineExecutor() if choice.workers == 1 else ProcessExecutor(choice.workers, initializer)
    n = choice.local_dask_workers
    return DaskExecutor(local_workers=n) if n is not None else DaskExecutor(choice.cluster)
