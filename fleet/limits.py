"""What one request to the planner service may use (:mod:`uavplan.fleet.service`); no imports beyond the
standard library, so that the command line shows the defaults without loading the service."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Limits:
    """What one request may use; see the module docstring."""

    jobs: int = 2
    """Requests planned at the same time, each in its own worker process, >= 1."""
    queue: int = 4
    """Requests that may wait for a free worker, >= 0; beyond jobs + queue a request is answered 'busy'."""
    time_limit_s: float = 300.0
    """From a request's arrival to its reply, s (> 0): queueing, validation, planning and publication."""
    max_budget: int = 2_000_000
    """Largest sum over vehicles of particles x iterations x subproblems (ten times the bundled site's
    192,000). Escalation of an infeasible vehicle may use up to 9.5 x its evaluations; the time limit bounds
    that."""
    max_request_bytes: int = 1 << 20
    """Largest query payload, bytes."""
    max_memory_mb: int = 4096
    """Address space of each planning process, MiB (RLIMIT_AS; 0: unlimited); the bundled site peaks at about
    300 MiB resident, 600 MiB of address space."""


def request_budget(particles: int, iterations: int, subproblems: int, vehicles: int) -> int:
    """A request's budget: particles x iterations x subproblems x vehicles (dimensionless work units)."""
    return particles * iterations * subproblems * vehicles
