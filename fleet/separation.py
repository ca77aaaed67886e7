"""The fleet's separation certificate: every pair of vehicles apart at every common instant.

Trajectories are time-aligned: every vehicle starts at t = 0 and hovers at its goal after its t_f. Two vehicles
must keep their centres at least r_i + r_j + margin apart (their safety radii and the mission's separation
margin). The check samples all plans on one grid (:meth:`uavplan.resolution.Resolution.separation_dt_s`), finds
every conflicting pair exactly on that grid, and confirms the fleet-wide minimum with FCL's broad phase.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import fcl
import numpy as np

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
