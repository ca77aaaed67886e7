"""A trajectory reduced to waypoints: Douglas-Peucker within a cross-track tolerance, and headings at most a
quarter turn apart (what a waypoint mission file carries)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .trajectory import Trajectory

Array = NDArray[np.float64]


def simplify(points: Array, tol_m: float) -> NDArray[np.intp]:
    """Indices of a subset of points (N, 3), first and last included, such that every point lies within
    tol_m of the polyline through the subset (Douglas-Peucker, 3-D)."""
    n = points.shape[0]
    keep = np.zeros(n, bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        seg = points[b] - points[a]
        rel = points[a + 1:b] - points[a]
        ll = float(seg @ seg)
        if ll == 0.0:
            d = np.linalg.norm(rel, axis=1)
        else:
            u = np.clip(rel @ seg / ll, 0.0, 1.0)
            d = np.linalg.norm(rel - u[:, None] * seg, axis=1)
        i = int(np.argmax(d))
        if d[i] > tol_m:
            m = a + 1 + i
            keep[m] = True
            stack.extend([(a, m), (m, b)])
    return np.flatnonzero(keep)


MAX_ITEM_TURN_RAD = math.pi / 2
"""Largest heading change between consecutive mission items: an autopilot turns to each item's heading the
shorter way, so items at most a quarter turn apart make it fly the planned turn (a long or a one-way turn too)."""


def keep_turns(yaw_rad: Array, keep: NDArray[np.intp], max_turn_rad: float = MAX_ITEM_TURN_RAD) -> NDArray[np.intp]:
    """``keep`` (sorted sample indices) plus samples where the continuous yaw (rad) has turned more than
    ``max_turn_rad`` since the last kept sample, so that consecutive kept headings differ by less than a half turn
    and the shorter way between them is the planned one."""
    mark = np.zeros(yaw_rad.size, bool)
    mark[keep] = True
    last = float(yaw_rad[0])
    for i in range(1, yaw_rad.size):
        if mark[i] or abs(float(yaw_rad[i]) - last) > max_turn_rad:
            mark[i] = True
            last = float(yaw_rad[i])
    return np.flatnonzero(mark)


def plan_waypoints(traj: Trajectory, tolerance_m: float, *, dt_s: float = 0.02) -> tuple[Array, Array, Array]:
    """The plan reduced to waypoints within ``tolerance_m`` cross-track (Douglas-Peucker on a ``dt_s`` grid) and
    at most a quarter turn of heading apart (:func:`keep_turns`): ENU positions (K, 3) m, the plan's times there
    (K,) s and its yaw (K,) rad, start and goal included."""
    t = np.linspace(0.0, traj.t_f, max(2, int(math.ceil(traj.t_f / dt_s)) + 1))
    d = traj.derivatives(t)
    pos, yaw = d[0, :, :3], d[0, :, 3]
    idx = keep_turns(yaw, simplify(pos, tolerance_m))
    return pos[idx], t[idx], yaw[idx]
