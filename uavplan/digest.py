"""Are these the same plans? One digest, bit for bit, of trajectories and their objectives: what the benchmark's
``hash``, the cluster benchmark and the tests compare between runs, machines and trees."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Mapping

import numpy as np

from .problem import OBJECTIVES
from .trajectory import Trajectory


def update(h: hashlib._Hash, label: str, trajectory: Trajectory | None, objectives: Mapping[str, float] | None
           ) -> None:
    """Feed one plan into ``h``: its label, t_f and knot values (float64 bytes) and its objectives in
    :data:`uavplan.problem.OBJECTIVES` order; ``none`` for a missing plan."""
    h.update(label.encode() + b"\0")
    if trajectory is None or objectives is None:
        h.update(b"none")
        return
    h.update(np.float64(trajectory.t_f).tobytes())
    h.update(np.ascontiguousarray(trajectory.values, np.float64).tobytes())
    h.update(np.array([objectives[k] for k in OBJECTIVES], np.float64).tobytes())


def plans_digest(plans: Iterable[tuple[str, Trajectory | None, Mapping[str, float] | None]]) -> str:
    """sha256 (hex) of labelled plans, in the order given."""
    h = hashlib.sha256()
    for label, trajectory, objectives in plans:
        update(h, label, trajectory, objectives)
    return h.hexdigest()
