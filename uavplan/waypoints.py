"""A trajectory reduced to waypoints: Douglas-Peucker within a cross-track tolerance, and headings at most a
quarter turn apart (what a waypoint mission file carries)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .trajectory import Trajectory

Array = NDArray[np.float64]


def simplify(points: Array, tol_m: float | ArrayLike, *, times_s: ArrayLike | None = None,
             synchronised: ArrayLike | None = None) -> NDArray[np.intp]:
    """Indices of a subset of points (N, 3), first and last included, such that every point lies within its
    tolerance of the polyline through the subset (Douglas-Peucker, 3-D).

    tol_m: one tolerance (m) or one per point (N,). synchronised: (N,) bool, with ``times_s`` (N,) s: those
    points are measured to the polyline's point at their own time, the chord flown at constant speed (the
    synchronised Euclidean distance of trajectory compression), so the subset keeps their timing as well."""
    n = points.shape[0]
    tol = np.broadcast_to(np.asarray(tol_m, float), (n,))
    sync = np.zeros(n, bool) if synchronised is None else np.asarray(synchronised, bool)
    t = np.zeros(n) if times_s is None else np.asarray(times_s, float)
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
        if sync[a + 1:b].any() and t[b] > t[a]:
            f = (t[a + 1:b] - t[a]) / (t[b] - t[a])
            d = np.where(sync[a + 1:b], np.linalg.norm(rel - f[:, None] * seg, axis=1), d)
        i = int(np.argmax(d - tol[a + 1:b]))
        if d[i] > tol[a + 1 + i]:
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


def plan_waypoints(traj: Trajectory, tolerance_m: float | Callable[[Array], Array], *, dt_s: float = 0.02,
                   synchronised: Callable[[Array], NDArray[np.bool_]] | None = None) -> tuple[Array, Array, Array]:
    """The plan reduced to waypoints within ``tolerance_m`` cross-track (Douglas-Peucker on a ``dt_s`` grid) and
    at most a quarter turn of heading apart (:func:`keep_turns`): ENU positions (K, 3) m, the plan's times there
    (K,) s and its yaw (K,) rad, start and goal included.

    tolerance_m: a tolerance (m), or a function of the plan's time (s, (N,)) giving one per sample, e.g. smaller
    where the clearance is tight. synchronised: a function of the plan's time giving where the waypoints must
    keep the plan's timing too (:func:`simplify`'s synchronised distance)."""
    t = np.linspace(0.0, traj.t_f, max(2, int(math.ceil(traj.t_f / dt_s)) + 1))
    d = traj.derivatives(t)
    pos, yaw = d[0, :, :3], d[0, :, 3]
    tol = tolerance_m(t) if callable(tolerance_m) else tolerance_m
    sync = None if synchronised is None else synchronised(t)
    idx = keep_turns(yaw, simplify(pos, tol, times_s=t, synchronised=sync))
    return pos[idx], t[idx], yaw[idx]
