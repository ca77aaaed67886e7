"""Minimum-snap time law through a geometric path (Mellinger & Kumar 2011), with the usual repair loop.

A piecewise degree-7 polynomial per flat output (x, y, z, yaw) through the waypoints, rest to rest (velocity,
acceleration and jerk zero at both ends), minimising the integral of squared snap. The QP has only equality
constraints, so it is solved exactly through its KKT system (numpy) rather than iteratively: OSQP at its
default 1e-3 tolerances would miss the certificate's 1 mm boundary check, and the optimum is the same.

Repair (Richter, Bry & Roy 2013): where the polynomial leaves the free space, insert the midpoint of that
segment's straight chord (which the geometric planner proved free) and solve again; then scale all segment
times by one factor, found by bisection, until per-axis speed and every rotor torque are within their limits.
Uniform time scaling leaves the path's shape unchanged, so the clearance repair and the timing are independent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavplan.flatness import FlatOutputs, vehicle_state
from uavplan.problem import MissionProblem
from uavplan.trajectory import flat_from_derivatives

Array = NDArray[np.float64]
DEGREE = 7
N_COEF = DEGREE + 1


def _deriv_factors(order: int) -> Array:
    """(N_COEF,) factor i!/(i-order)! of the order-th derivative of u^i (0 where i < order)."""
    return np.array([math.perm(i, order) if i >= order else 0.0 for i in range(N_COEF)])


_FACT = np.stack([_deriv_factors(r) for r in range(N_COEF)])  # (8, 8)


def _basis(u: Array, order: int) -> Array:
    """(M, N_COEF) d^order/du^order of u^i at u."""
    pw = np.arange(N_COEF) - order
    with np.errstate(divide="ignore", invalid="ignore"):
        b = np.where(pw >= 0, np.asarray(u, float)[:, None] ** np.maximum(pw, 0), 0.0)
    return b * _FACT[order][None, :]


def _snap_cost(duration_s: float) -> Array:
    """(8, 8) Q with c^T Q c = integral over the segment of (d^4 p / dt^4)^2 dt, coefficients in u = t / T."""
    q = np.zeros((N_COEF, N_COEF))
    for i in range(4, N_COEF):
        for j in range(4, N_COEF):
            q[i, j] = _FACT[4, i] * _FACT[4, j] / (i + j - 7)
    return q / duration_s**7


def solve_min_snap(waypoints: ArrayLike, durations_s: ArrayLike, *, continuity: int = 4) -> Array:
    """Coefficients (K, 8, D) in u = (t - t_k) / T_k of the minimum-snap piecewise polynomial through
    ``waypoints`` (K + 1, D) with segment durations (K,) s, at rest at both ends (v = a = j = 0).

    Interior knots: position fixed, derivatives 1..``continuity`` continuous (the optimum is C^6 anyway).
    """
    w = np.asarray(waypoints, float)
    T = np.asarray(durations_s, float)
    k = T.size
    if w.shape[0] != k + 1 or np.any(~(T > 0)):
        raise ValueError(f"need K + 1 = {k + 1} waypoints and K positive durations, got {w.shape[0]} and {T}")
    n = k * N_COEF
    Q = np.zeros((n, n))
    for s in range(k):
        Q[s * N_COEF:(s + 1) * N_COEF, s * N_COEF:(s + 1) * N_COEF] = _snap_cost(float(T[s]))
    rows: list[Array] = []
    rhs: list[Array] = []
    zero = np.zeros(w.shape[1])
    b0, b1 = _basis(np.array([0.0]), 0)[0], _basis(np.array([1.0]), 0)[0]
    for s in range(k):  # both ends of every segment at their waypoints
        for b, val in ((b0, w[s]), (b1, w[s + 1])):
            r = np.zeros(n)
            r[s * N_COEF:(s + 1) * N_COEF] = b
            rows.append(r)
            rhs.append(val)
    for order in range(1, 4):  # rest at both ends
        for s, u in ((0, 0.0), (k - 1, 1.0)):
            r = np.zeros(n)
            r[s * N_COEF:(s + 1) * N_COEF] = _basis(np.array([u]), order)[0] / T[s] ** order
            rows.append(r)
            rhs.append(zero)
    for s in range(k - 1):  # continuity in time (not in u) at interior knots
        for order in range(1, continuity + 1):
            r = np.zeros(n)
            r[s * N_COEF:(s + 1) * N_COEF] = _basis(np.array([1.0]), order)[0] / T[s] ** order
            r[(s + 1) * N_COEF:(s + 2) * N_COEF] = -_basis(np.array([0.0]), order)[0] / T[s + 1] ** order
            rows.append(r)
            rhs.append(zero)
    A = np.asarray(rows)
    b_eq = np.asarray(rhs)
    m = A.shape[0]
    # equilibrate: the snap cost scales as T^-7, the constraints as T^-r
    scale = max(float(np.abs(Q).max()), 1e-300)
    kkt = np.block([[2.0 * Q / scale, A.T], [A, np.zeros((m, m))]])
    rhs_all = np.vstack([np.zeros((n, w.shape[1])), b_eq])
    try:
        sol = np.linalg.solve(kkt, rhs_all)
    except np.linalg.LinAlgError:  # a degenerate segment: the least-squares solution of the same system
        sol = np.linalg.lstsq(kkt, rhs_all, rcond=None)[0]
    return sol[:n].reshape(k, N_COEF, w.shape[1])


@dataclass(frozen=True)
class RestToRest:
    """What the certificate asks of a time law: this trajectory starts and ends at rest."""

    name: str = "minsnap"
    rest_to_rest: bool = True


@dataclass(frozen=True)
class MinSnapTrajectory:
    """Piecewise degree-7 polynomial flat outputs (x, y, z m; yaw rad), behind the interface of
    :class:`uavplan.trajectory.Trajectory` that the certificate and the scorer read."""

    coefficients: Array  # (K, 8, 4) in u = (t - t_k) / T_k
    durations_s: Array  # (K,)
    waypoints: Array  # (K + 1, 4) the knots the polynomial passes through
    time_law: RestToRest = RestToRest()

    @property
    def t_f(self) -> float:
        return float(np.sum(self.durations_s))

    def derivatives(self, t: ArrayLike) -> Array:
        """(5, M, 4) derivatives of (x, y, z, yaw) up to snap at times t (s, clipped to [0, t_f])."""
        ta = np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.t_f)
        starts = np.concatenate([[0.0], np.cumsum(self.durations_s)[:-1]])
        seg = np.clip(np.searchsorted(starts, ta, side="right") - 1, 0, self.durations_s.size - 1)
        T = self.durations_s[seg]
        u = np.clip((ta - starts[seg]) / T, 0.0, 1.0)
        c = self.coefficients[seg]  # (M, 8, 4)
        out = np.empty((5, ta.size, 4))
        for order in range(5):
            out[order] = np.einsum("mi,mid->md", _basis(u, order), c) / T[:, None] ** order
        return out

    def positions(self, t: ArrayLike) -> Array:
        ta = np.asarray(t, float)
        return self.derivatives(ta.ravel())[0, :, :3].reshape(ta.shape + (3,))

    def flat_outputs(self, t: ArrayLike) -> FlatOutputs:
        return flat_from_derivatives(self.derivatives(t))

    def update(self, t: float) -> dict[str, Any]:
        d = self.derivatives([t])[:, 0]
        return {"x": d[0, :3], "x_dot": d[1, :3], "x_ddot": d[2, :3], "x_dddot": d[3, :3],
                "x_ddddot": d[4, :3], "yaw": float(d[0, 3]), "yaw_dot": float(d[1, 3]),
                "yaw_ddot": float(d[2, 3])}

    def scaled(self, factor: float) -> MinSnapTrajectory:
        """The same path flown ``factor`` times slower (coefficients in u are unchanged)."""
        return MinSnapTrajectory(self.coefficients, self.durations_s * factor, self.waypoints, self.time_law)


def fit(waypoints: Array, durations_s: Array) -> MinSnapTrajectory:
    return MinSnapTrajectory(solve_min_snap(waypoints, durations_s), np.asarray(durations_s, float),
                             np.asarray(waypoints, float))


def prune_waypoints(path_xyz: ArrayLike, problem: MissionProblem, clearance_m: float, step_m: float = 0.02) -> Array:
    """Greedy shortcut: from each kept point jump to the farthest later point whose chord keeps
    ``clearance_m`` (sampled every ``step_m``). Fewer, farther waypoints let minimum snap fly faster."""
    pts = np.asarray(path_xyz, float)
    world = problem.world
    keep, i = [0], 0
    while i < pts.shape[0] - 1:
        j = pts.shape[0] - 1
        while j > i + 1:
            n = max(int(np.linalg.norm(pts[j] - pts[i]) / step_m) + 2, 2)
            seg = pts[i] + np.linspace(0.0, 1.0, n)[:, None] * (pts[j] - pts[i])
            if not world.obstacles or float(world.clearance(seg).min()) >= clearance_m:
                break
            j -= 1
        keep.append(j)
        i = j
    return pts[keep]


@dataclass(frozen=True)
class RepairOutcome:
    trajectory: MinSnapTrajectory
    clear: bool  # the final polynomial keeps the clearance on the repair's sampling
    insertions: int
    time_factor: float
    within_limits: bool


def _limits_ok(traj: MinSnapTrajectory, problem: MissionProblem, margin: float, dt_s: float) -> bool:
    t = np.linspace(0.0, traj.t_f, max(int(math.ceil(traj.t_f / dt_s)) + 1, 50))
    flat = traj.flat_outputs(t)
    if np.any(np.abs(flat.vel).max(axis=0) > np.asarray(problem.v_max_mps) * (1.0 - margin)):
        return False
    tau = vehicle_state(flat, problem.airframe).rotor_torques_nm
    tmax = problem.airframe.tau_max_nm
    return bool(tau.min() >= margin * tmax and tau.max() <= (1.0 - margin) * tmax)


def min_snap_with_repair(path_xyz: ArrayLike, problem: MissionProblem, *, clearance_m: float,
                         max_insertions: int = 200, limit_margin: float = 0.01, dt_s: float = 0.01,
                         samples_per_segment: int = 60) -> RepairOutcome:
    """A flyable minimum-snap trajectory through the geometric path ``path_xyz`` (P, 3) of ``problem``.

    clearance_m : distance every sample must keep from the obstacles (world distances); samples must also stay
        inside the flight volume.
    limit_margin : fraction by which the speed and torque limits are tightened for the timing search.
    """
    pts = np.asarray(path_xyz, float)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-6])
    pts = pts[keep]
    if pts.shape[0] < 2:
        raise ValueError("a path needs two distinct points")
    yaw0, yaw1 = problem.start[3], problem.goal[3]
    d = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    frac = np.concatenate([[0.0], np.cumsum(d)]) / d.sum()
    wp = np.column_stack([pts, yaw0 + frac * (yaw1 - yaw0)])
    v_ref = 0.5 * min(problem.v_max_mps[:2])
    durations = np.maximum(d / v_ref, 0.05)
    insertions = 0
    world = problem.world
    u = np.linspace(0.0, 1.0, samples_per_segment)
    clear = False
    traj = fit(wp, durations)
    while True:
        k = durations.size
        t = (np.concatenate([[0.0], np.cumsum(durations)[:-1]])[:, None] + u[None, :] * durations[:, None]).ravel()
        pos = traj.positions(t)
        bad = world.bounds_excess(pos) > 0.0  # the flight volume is a hard limit too
        if world.obstacles:
            bad |= world.clearance(pos) < clearance_m
        if not bad.any():
            clear = True
            break
        segs = np.unique(np.nonzero(bad.reshape(k, -1))[0])
        if insertions + segs.size > max_insertions:
            break
        for s in segs[::-1]:  # from the end so that indices stay valid
            mid = 0.5 * (wp[s] + wp[s + 1])
            wp = np.insert(wp, s + 1, mid, axis=0)
            durations = np.insert(durations, s + 1, 0.5 * durations[s])
            durations[s] *= 0.5
        insertions += segs.size
        traj = fit(wp, durations)
    # uniform time scaling: the smallest factor that keeps speed and torques within the (margined) limits
    lo, hi = 1.0, 1.0
    if _limits_ok(traj, problem, limit_margin, dt_s):
        while lo > 1e-3 and _limits_ok(traj.scaled(lo * 0.5), problem, limit_margin, dt_s):
            lo *= 0.5
        hi, lo = lo, lo * 0.5
    else:
        while hi < 1e3 and not _limits_ok(traj.scaled(hi * 2.0), problem, limit_margin, dt_s):
            hi *= 2.0
        lo, hi = hi, hi * 2.0
    ok = _limits_ok(traj.scaled(hi), problem, limit_margin, dt_s)
    for _ in range(14):
        mid = math.sqrt(lo * hi)
        if _limits_ok(traj.scaled(mid), problem, limit_margin, dt_s):
            hi = mid
        else:
            lo = mid
    return RepairOutcome(traj.scaled(hi), clear, insertions, hi, ok)
