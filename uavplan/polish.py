"""Path polish: a local search on the selected member's free waypoints for a path that retimes faster.

The swarm chose its waypoints for its own time law; retimed (:mod:`uavplan.retime`), the same path may not be
the one the airframe flies fastest. :func:`polish_path` moves the free knots (x, y and z where free; yaw and
the fixed knots stay) by a seeded (1 + lambda) evolution strategy with a one-fifth-style step rule, on batches
of candidate paths scored at once by the time-optimal profile (:func:`uavplan.retime.topp_times` under
:func:`uavplan.retime.path_rates`: per-axis speed, the turn limit of the rotor torques, one tangential
acceleration), plus a penalty for every sample closer to an obstacle than the safety radius and the swarm's
clearance margin, or outside the flight volume. The caller retimes the polished path and keeps it only when it
certifies and improves the selection's objective.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ._validation import Interval, check_params
from .problem import MissionProblem
from .retime import path_rates, topp_times
from .trajectory import Trajectory

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PolishSettings:
    """How :func:`polish_path` searches.

    Parameters
    ----------
    generations : int, default 8. Batches of candidates after the start.
    population : int, default 12. Candidates per batch.
    step_m : float, default 0.2. First standard deviation of the knots' moves, m.
    grid : int, default 161. Points of the path parameter each candidate is scored on.
    clearance_margin_m : float, default 0.03. Clearance beyond the safety radius asked of the samples, m.
    max_route_m : float, default 15.0. Only routes whose straight line is at most this long are polished (short
        cluttered routes, where the path rather than the ramps decides t_f).
    """

    generations: int = 8
    population: int = 12
    step_m: float = 0.2
    grid: int = 161
    clearance_margin_m: float = 0.03
    max_route_m: float = 15.0

    _constraints: ClassVar[dict[str, Interval]] = {
        "generations": Interval(int, 0, 1000), "population": Interval(int, 1, 1000),
        "step_m": Interval(float, 0.0, None, closed="neither"), "grid": Interval(int, 16, 100000),
        "clearance_margin_m": Interval(float, 0.0, None), "max_route_m": Interval(float, 0.0, None)}

    def __post_init__(self) -> None:
        check_params("PolishSettings", {k: getattr(self, k) for k in self._constraints}, self._constraints)


def path_costs(traj: Trajectory, values: Array, problem: MissionProblem, accel_mps2: float,
               settings: PolishSettings) -> Array:
    """(B,) the time-optimal profile's duration (s) of B paths (knot values (B, n, 4) on ``traj``'s path model)
    plus 50 s per metre of the worst shortfall of clearance or of the flight volume."""
    sigma, rate, _ = path_rates(traj.path, values, problem, settings.grid, speed_margin=2e-3, snap_share=0.9, stride=2)
    _, t = topp_times(sigma, rate, np.full_like(sigma, accel_mps2))
    s = np.linspace(0.0, 1.0, settings.grid)
    pos = np.moveaxis(traj.path.evaluate(values[:, :, :3], s, orders=1)[0], 0, -1)  # (B, G, 3)
    short = np.zeros(values.shape[0])
    world = problem.world
    if world.obstacles:
        need = problem.safety_radius_m + settings.clearance_margin_m
        short = np.maximum(short, (need - world.signed_distances(pos).min(axis=-1)).max(axis=-1))
    if world.bounded:
        short = np.maximum(short, world.bounds_excess(pos).max(axis=-1))
    return t[:, -1] + 50.0 * np.maximum(short, 0.0)


def polish_path(traj: Trajectory, problem: MissionProblem, free_index: NDArray[np.intp], free_axes: NDArray[np.intp],
                lower: Array, upper: Array, *, accel_mps2: float, seed: int,
                settings: PolishSettings | None = None) -> Trajectory | None:
    """``traj`` with its free knots (rows ``free_index``, columns ``free_axes`` of its values) moved within
    [lower, upper] (each (len(free_index), len(free_axes))) to the path of least :func:`path_costs`, or None when
    no candidate improved on the start by 0.1 %. The time law and t_f are the original's (the caller retimes)."""
    cfg = settings or PolishSettings()
    pos_axes = free_axes[free_axes < 3]
    if pos_axes.size == 0 or free_index.size == 0:
        return None
    cols = np.flatnonzero(free_axes < 3)
    base = np.asarray(traj.values, float)
    z0 = base[np.ix_(free_index, pos_axes)]
    lo, hi = lower[:, cols], upper[:, cols]
    rng = np.random.default_rng(seed)

    def values_of(z: Array) -> Array:
        v = np.repeat(base[None], z.shape[0], axis=0)
        v[:, free_index[:, None], pos_axes[None, :]] = z
        return v

    f0 = float(path_costs(traj, values_of(z0[None]), problem, accel_mps2, cfg)[0])
    best, f_best, step = z0, f0, cfg.step_m
    for _ in range(cfg.generations):
        cand = np.clip(best[None] + step * rng.standard_normal((cfg.population,) + z0.shape), lo, hi)
        f = path_costs(traj, values_of(cand), problem, accel_mps2, cfg)
        j = int(np.argmin(f))
        if f[j] < f_best:
            best, f_best, step = cand[j], float(f[j]), step * 1.3
        else:
            step *= 0.6
    if not f_best < f0 * (1.0 - 1e-3):
        return None
    return replace(traj, values=values_of(best[None])[0])
