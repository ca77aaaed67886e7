"""A cheap check of many candidate trajectories at a coarse time step, with bounds between the samples.

:func:`uavplan.certificate.certify` samples every 1 ms; a loop that tries many time laws or paths (the retiming's
repair passes, the path polish) cannot pay that for every candidate. :func:`screen` samples every ``dt_s``
(default 10 ms) and bounds each constrained quantity between two samples from what is known at them:

- per-axis speed: the exact interpolation error of a C^2 function, max|v| <= max(|v_k|, |v_k+1|) + dt^2 / 8
  sup|jerk|, with sup|jerk| <= (|j_k| + |j_k+1| + dt sup|snap|) / 2 and sup|snap| from the two samples plus
  half its own change (the flat outputs' derivatives up to snap are exact at every sample);
- rotor torques: max(tau_k, tau_k+1) plus a quarter of the larger neighbouring second difference (twice the
  exact bound dt^2 / 8 |tau''| of a function whose second derivative the second difference measures);
- clearance, flight volume, geofence, separation (``positions=True``): distances are 1-Lipschitz in position,
  so between two samples the margin is at least (m_k + m_k+1 - l) / 2, with l a bound on the arc between them.

A candidate that passes is expected to pass the certificate's dense grid (and only the final plan is certified
there); one that fails gets, per interval, how far over each limit it is, which is what a repair reads. The
clearance here is the world's own signed distance (conservative for mesh surrogates); the certificate's
injected checks (exact FCL clearance) run only in :func:`uavplan.certificate.certify`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .flatness import vehicle_state
from .problem import MissionProblem
from .trajectory import flat_from_derivatives

Array = NDArray[np.float64]
DT_S = 0.01
"""Default step of the screening grid, s."""


@dataclass(frozen=True)
class Screening:
    """What :func:`screen` found, per interval between consecutive samples (M - 1 of them).

    speed_ratio : (M - 1,) bound on max_i |v_i| / v_max_i over the interval (> 1: over the speed limit).
    torque_ratio : (M - 1,) bound on the rotor torques' excursion from hover as a share of the room the limits
        leave: (tau - tau_hover) / (tau_max - tau_hover) above hover, (tau_hover - tau) / tau_hover below
        (> 1: outside [0, tau_max]).
    clearance_m : (M - 1,) lower bound on the smallest margin of clearance, flight volume, geofence and
        separation over the interval, m (< 0 fails); +inf when positions were not screened.
    """

    ok: bool
    t_s: Array
    speed_ratio: Array
    torque_ratio: Array
    clearance_m: Array
    reasons: tuple[str, ...]

    @property
    def worst(self) -> float:
        """The largest of the speed and torque ratios (<= 1 passes those two)."""
        return float(max(self.speed_ratio.max(initial=0.0), self.torque_ratio.max(initial=0.0)))


def _pair_max(x: Array) -> Array:
    """(M - 1, ...) the larger of each pair of consecutive rows of x (M, ...)."""
    return np.maximum(x[:-1], x[1:])


def _lipschitz_floor(margin: Array, arc: Array) -> Array:
    """(M - 1,) lower bound of a 1-Lipschitz margin between samples (margins (M,), arc bounds (M - 1,))."""
    return 0.5 * (margin[:-1] + margin[1:] - arc)


def screen(traj: Any, problem: MissionProblem, *, dt_s: float = DT_S, positions: bool = True) -> Screening:
    """Screen ``traj`` (anything with ``t_f`` and ``derivatives(t)``) against ``problem``'s limits every ``dt_s``
    seconds (see the module docstring for the bounds). ``positions=False`` skips the checks of position (for a
    new time law on a path already certified: the positions it passes through are the same)."""
    n = max(int(np.ceil(traj.t_f / dt_s)) + 1, 3)
    t = np.linspace(0.0, traj.t_f, n)
    h = float(t[1] - t[0])
    d = np.asarray(traj.derivatives(t))  # (5, M, 4)
    vel, jerk, snap = np.abs(d[1, :, :3]), np.abs(d[3, :, :3]), np.abs(d[4, :, :3])
    snap_sup = _pair_max(snap) + 0.5 * np.abs(np.diff(d[4, :, :3], axis=0))
    jerk_sup = 0.5 * (jerk[:-1] + jerk[1:] + h * snap_sup)
    v_bound = _pair_max(vel) + h * h / 8.0 * jerk_sup
    speed_ratio = (v_bound / np.asarray(problem.v_max_mps, float)).max(axis=1)

    af = problem.airframe
    tau = vehicle_state(flat_from_derivatives(d), af).rotor_torques_nm  # (M, 4)
    d2 = np.zeros_like(tau)
    d2[1:-1] = np.abs(tau[:-2] - 2.0 * tau[1:-1] + tau[2:])
    slack = 0.25 * _pair_max(d2)
    hover = af.hover_torque_nm
    up = (_pair_max(tau) + slack - hover) / (af.tau_max_nm - hover)
    down = (hover - (np.minimum(tau[:-1], tau[1:]) - slack)) / hover
    torque_ratio = np.maximum(up, down).max(axis=1)

    clearance = np.full(n - 1, np.inf)
    reasons = []
    if positions:
        pos = d[0, :, :3]
        acc = np.linalg.norm(d[2, :, :3], axis=1)
        speed = np.linalg.norm(d[1, :, :3], axis=1)
        arc = h * (_pair_max(speed) + 0.5 * h * _pair_max(acc))  # >= the arc between two samples
        r = problem.safety_radius_m
        world = problem.world
        if world.obstacles:
            sd = world.signed_distances(pos).min(axis=1) - r
            clearance = np.minimum(clearance, _lipschitz_floor(sd, arc))
        if world.bounded:
            lo, hi = np.asarray(world.bounds_min_m), np.asarray(world.bounds_max_m)
            inside = np.minimum(pos - lo, hi - pos).min(axis=1)  # signed distance to the volume's faces
            clearance = np.minimum(clearance, _lipschitz_floor(inside, arc))
        if world.geofence is not None:
            fd = world.geofence.signed_distance_xyz(pos[:, 0], pos[:, 1], pos[:, 2]) - r
            clearance = np.minimum(clearance, _lipschitz_floor(fd, arc))
        for mo in problem.moving_obstacles:
            q = mo.positions(t)
            rel = arc + np.linalg.norm(np.diff(q, axis=0), axis=1) * 1.5  # the other's arc, with room for its turns
            sep = np.linalg.norm(pos - q, axis=1) - mo.separation_m
            clearance = np.minimum(clearance, _lipschitz_floor(sep, rel))
        if clearance.min(initial=np.inf) < 0:
            reasons.append(f"clearance bound {clearance.min():.4f} m below zero")
    if speed_ratio.max() > 1.0:
        reasons.append(f"speed bound {speed_ratio.max():.4f} x the limit")
    if torque_ratio.max() > 1.0:
        reasons.append(f"rotor torque bound {torque_ratio.max():.4f} x the room the limits leave")
    return Screening(not reasons, t, speed_ratio, torque_ratio, clearance, tuple(reasons))
