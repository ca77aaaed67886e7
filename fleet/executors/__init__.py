"""Where a fleet's vehicle plans run, one variant per module: ``local`` (this process, local processes),
``dask_cluster`` (a Dask cluster); ``base`` has the interface and report, ``choice`` what the user asked for."""

from __future__ import annotations

from .base import ExecutionReport, Executor
from .choice import CLUSTER_HELP, ExecutorChoice, open_executor, parse_executor
from .dask_cluster import ALLOWED_FAILURES, DaskExecutor
from .local import InlineExecutor, ProcessExecutor

__all__ = ["ALLOWED_FAILURES", "CLUSTER_HELP", "DaskExecutor", "ExecutionReport", "Executor", "ExecutorChoice",
           "InlineExecutor", "ProcessExecutor", "open_executor", "parse_executor"]
