"""The fleet's separation certificate: every pair of vehicles apart at every common instant.

Trajectories are time-aligned: every vehicle starts at t = 0 and hovers at its goal after its t_f. Two vehicles
must keep their centres at least r_i + r_j + margin apart (their safety radii and the mission's separation
margin). The check samples all plans on one grid (:meth:`uavplan.resolution.Resolution.separation_dt_s`), finds
every conflicting pair exactly on that grid, and confirms the fleet-wide minimum with FCL's broad phase.

:func:`flown_separation` certifies what is flown (setpoint streams and waypoint missions under the autopilot
model, :mod:`uavplan.flown`) on the mission clock, with each vehicle's spatial and timing allowances.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import fcl
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavplan.resolution import Resolution
from uavplan.trajectory import Trajectory

Plan = tuple[str, Trajectory, float]
"""(vehicle id, trajectory, safety radius m)."""


@dataclass(frozen=True)
class Conflict:
    """Two vehicles (indices into the plans checked) that come ``shortfall_m`` closer than they must."""

    i: int
    j: int
    shortfall_m: float


@dataclass(frozen=True)
class SeparationReport:
    """min_margin_m: smallest centre distance minus the required one over all pairs and times (inf for < 2
    vehicles); closest: that pair's ids; conflicts: every pair below zero."""

    min_margin_m: float
    closest: tuple[str, str] | None
    conflicts: tuple[Conflict, ...]


def separation(plans: Sequence[Plan], margin_m: float, resolution: Resolution, *, with_fcl: bool = True
               ) -> SeparationReport:
    """Time-aligned separation of the fleet, certified with FCL spheres of radius r_i + margin / 2 at every
    sample (``with_fcl``; without, the exact pairwise figures alone, for the checks between waves)."""
    if len(plans) < 2:
        return SeparationReport(math.inf, None, ())
    horizon = max(t.t_f for _, t, _ in plans)
    vmax = max(float(np.max(np.linalg.norm(t.derivatives(np.linspace(0, t.t_f, 400))[1, :, :3], axis=-1)))
               for _, t, _ in plans)
    dt = resolution.separation_dt_s(min(r for _, _, r in plans), vmax)
    ts = np.linspace(0.0, horizon, int(math.ceil(horizon / dt)) + 1)
    pos = np.stack([t.positions(ts) for _, t, _ in plans])  # (V, T, 3)
    radii = np.array([r for _, _, r in plans]) + 0.5 * margin_m
    conflicts = []
    best, best_pair = math.inf, None
    lo, hi = pos.min(axis=1), pos.max(axis=1)  # swept boxes: pairs whose boxes stay apart cannot meet
    for i in range(len(plans)):
        for j in range(i + 1, len(plans)):
            gap = float(np.max(np.maximum(lo[j] - hi[i], lo[i] - hi[j])))
            if gap > radii[i] + radii[j] and gap - radii[i] - radii[j] > best:
                continue
            d = np.linalg.norm(pos[i] - pos[j], axis=-1) - radii[i] - radii[j]
            m = float(d.min())
            if m < best:
                best, best_pair = m, (plans[i][0], plans[j][0])
            if m < 0:
                conflicts.append(Conflict(i, j, m))
    if not with_fcl:
        return SeparationReport(best, best_pair, tuple(conflicts))
    objs = [fcl.CollisionObject(fcl.Sphere(float(r)), fcl.Transform()) for r in radii]
    manager = fcl.DynamicAABBTreeCollisionManager()
    manager.registerObjects(objs)
    manager.setup()
    fcl_min = math.inf
    # certification: FCL's broad phase gives the fleet-wide minimum at every instant
    for k in range(ts.size):
        for o, p in zip(objs, pos[:, k], strict=True):
            o.setTranslation(p)
        manager.update()
        data = fcl.DistanceData()
        manager.distance(data, fcl.defaultDistanceCallback)
        d = float(data.result.min_distance)
        if d < fcl_min:
            fcl_min = d
    # FCL reports -1 on contact: then trust the exact sphere arithmetic for the depth
    overall = best if fcl_min < 0 or abs(fcl_min - best) < 1e-6 else min(best, fcl_min)
    return SeparationReport(overall, best_pair, tuple(conflicts))


class Motion(Protocol):
    """Anything whose position is known at every instant of the mission clock: a planned trajectory (a
    setpoint stream) or the nominal flight of a waypoint mission (:class:`uavplan.flown.FlownPath`)."""

    @property
    def t_f(self) -> float: ...

    def positions(self, t_s: ArrayLike) -> NDArray[np.float64]: ...

    def derivatives(self, t_s: ArrayLike) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class Flight:
    """One vehicle as it will fly: its motion on the mission clock, its safety radius, and how far it may stray
    from that motion in space (``allowance_m``) and in time (``window_s``, either way)."""

    id: str
    motion: Motion
    radius_m: float
    allowance_m: float = 0.0
    window_s: float = 0.0


def flown_separation(flights: Sequence[Flight], margin_m: float, resolution: Resolution, *, t0_s: float,
                     t1_s: float) -> SeparationReport:
    """Separation of flights over the mission clock [t0_s, t1_s]: every pair must keep its centres
    r_i + r_j + margin + allowance_i + allowance_j apart at every instant, whatever the relative time shift
    within window_i + window_j (each vehicle may run early or late by its window). Exact sphere arithmetic on
    the separation grid of ``resolution``; shifts on the same grid (between two shifts a vehicle moves no more
    than between two samples)."""
    if len(flights) < 2:
        return SeparationReport(math.inf, None, ())
    probe = np.linspace(t0_s, t1_s, 800)
    fastest = max(float(np.max(np.linalg.norm(f.motion.derivatives(probe)[1, :, :3], axis=-1))) for f in flights)
    dt = resolution.separation_dt_s(min(f.radius_m for f in flights), fastest)
    w_max = 2 * max(f.window_s for f in flights)
    pad = int(math.ceil(w_max / dt))
    n = int(math.ceil((t1_s - t0_s) / dt)) + 1
    ts = t0_s + dt * np.arange(-pad, n + pad)
    pos = np.stack([f.motion.positions(ts) for f in flights])  # (V, T, 3)
    core = slice(pad, pad + n)
    lo, hi = pos.min(axis=1), pos.max(axis=1)
    best, best_pair, conflicts = math.inf, None, []
    for i in range(len(flights)):
        for j in range(i + 1, len(flights)):
            a, b = flights[i], flights[j]
            need = a.radius_m + b.radius_m + margin_m + a.allowance_m + b.allowance_m
            gap = float(np.max(np.maximum(lo[j] - hi[i], lo[i] - hi[j])))
            if gap > need and gap - need > best:
                continue
            k_max = int(math.ceil((a.window_s + b.window_s) / dt))
            d_min = math.inf
            for k in range(-k_max, k_max + 1):
                d = np.linalg.norm(pos[i, core] - pos[j, pad + k:pad + k + n], axis=-1)
                d_min = min(d_min, float(d.min()))
            m = d_min - need
            if m < best:
                best, best_pair = m, (a.id, b.id)
            if m < 0:
                conflicts.append(Conflict(i, j, m))
    return SeparationReport(best, best_pair, tuple(conflicts))
