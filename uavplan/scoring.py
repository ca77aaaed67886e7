"""The five objectives of any trajectory, whatever produced it: the swarm's objective function on a uniform grid
of the trajectory itself (a retimed plan, a peer planner's answer)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .objectives import Evaluation, Evaluator
from .problem import MissionProblem
from .trajectory import CruiseTimeLaw, SVRPath

Array = NDArray[np.float64]


class TrajectoryScorer(Evaluator):
    """uavplan's :class:`uavplan.objectives.Evaluator`, fed with the derivatives of given trajectories (anything
    with ``t_f`` and ``derivatives(t)``) instead of decision vectors; ``n_samples`` uniform in time, no margins
    (the figures of the trajectory as it is)."""

    def __init__(self, problem: MissionProblem, n_samples: int = 1000) -> None:
        super().__init__(problem, SVRPath(3), CruiseTimeLaw(), n_waypoints=3, n_samples=n_samples,
                         clearance_margin_m=0.0, limit_margin=0.0)
        self._trajs: list[Any] = []

    def derivatives(self, x: Any) -> tuple[Array, Array]:
        idx = np.atleast_2d(np.asarray(x))[:, 0].astype(int)
        out = np.empty((5, 4, idx.size, self.tau.size))
        t_f = np.empty(idx.size)
        for b, i in enumerate(idx):
            tr = self._trajs[i]
            t_f[b] = tr.t_f
            out[:, :, b, :] = np.moveaxis(tr.derivatives(self.tau * tr.t_f), 2, 1)
        return out, t_f

    def score(self, trajectories: list[Any]) -> Evaluation:
        """Objectives and constraint figures of ``trajectories`` (one row each)."""
        self._trajs = list(trajectories)
        return self.evaluate(np.arange(len(self._trajs), dtype=float)[:, None])
