"""Checks of positions against the world: the backends of the obstacle and geofence constraints.

A :class:`StateCheck` judges sampled positions of a vehicle's safety sphere (OMPL's state validity checker: the
planner never knows which collision backend answers). The core's own are the world's signed distance
(:class:`WorldClearance`, exact for primitives, conservative for mesh surrogates) and its geofence
(:class:`WorldGeofence`); the fleet plugs in exact clearance on the original triangles (FCL) under the same name.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .obstacles import World
from .resolution import Resolution

Array = NDArray[np.float64]
CLEARANCE = "clearance"
"""Name of the check that gives a certificate's ``min_clearance_m`` (exactly one per certificate)."""
GEOFENCE = "geofence"
"""Name of the check of the world's geofence (the safety sphere inside it)."""


@dataclass(frozen=True)
class CheckResult:
    """What one check found over a trajectory's samples.

    margin_m: smallest margin over the samples, in the check's unit (m for positions; -inf for a sample inside a
        solid); >= 0 passes.
    binding: what the margin is measured to (an obstacle's name, the fence part, an axis), or None.
    reason: one line saying what failed, or None when the check holds.
    """

    name: str
    ok: bool
    margin_m: float
    binding: str | None = None
    reason: str | None = None
    n_samples: int = 0
    inside: str | None = None
    """For clearance: an obstacle a sample lies inside, if any."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class StateCheck(ABC):
    """A check of the positions a vehicle's safety sphere passes through."""

    name: str

    @abstractmethod
    def check(self, positions_m: Array, world: World, safety_radius_m: float, resolution: Resolution
              ) -> CheckResult:
        """Judge positions (N, 3) m (ENU) of a sphere of ``safety_radius_m`` in ``world``, consecutive samples no
        further apart than ``resolution.clearance_step_m(safety_radius_m)``."""

    def check_parts(self, positions_m: Array, parts: NDArray[np.intp], safety_radii_m: Array, world: World,
                    resolution: Resolution) -> list[CheckResult]:
        """Judge consecutive parts of a polyline's samples at once (the segments of a flown mission): ``parts``
        (N,) each sample's part, non-decreasing from 0; ``safety_radii_m`` (N,) the radius at each sample. One
        result per part; whether it holds is exact, and so is its margin where it fails and for the part with
        the smallest margin; a backend may report a lower bound of the others' margins, greater than the
        smallest. This default is exact everywhere: :meth:`check` per part and radius."""
        out: list[CheckResult] = []
        bounds = np.searchsorted(parts, np.arange(int(parts[-1]) + 2 if parts.size else 1))
        for a, b in zip(bounds[:-1], bounds[1:], strict=True):
            found = [self.check(positions_m[a:b][sel], world, float(r), resolution)
                     for r in np.unique(safety_radii_m[a:b]) if (sel := safety_radii_m[a:b] == r).any()]
            out.append(min(found, key=lambda x: x.margin_m))
        return out


class WorldClearance(StateCheck):
    """Clearance by the world's own signed distance (exact for primitives, conservative for mesh surrogates)."""

    name = CLEARANCE

    def check(self, positions_m: Array, world: World, safety_radius_m: float, resolution: Resolution
              ) -> CheckResult:
        r = safety_radius_m
        if not world.obstacles:
            return CheckResult(self.name, True, np.inf, n_samples=positions_m.shape[0])
        best, name = np.inf, world.obstacles[0].name
        for i0 in range(0, positions_m.shape[0], 20000):  # (chunk, n_obstacles) at a time
            d = world.signed_distances(positions_m[i0:i0 + 20000])
            j = int(np.argmin(d.min(axis=0)))
            if float(d[:, j].min()) < best:
                best, name = float(d[:, j].min()), world.obstacles[j].name
        margin = best - r
        reason = None if margin >= 0 else f"clearance {margin:.4f} m below the safety radius {r} m"
        return CheckResult(self.name, margin >= 0, margin, name, reason, positions_m.shape[0])


class WorldGeofence(StateCheck):
    """The world's geofence (:class:`uavplan.geofence.Geofence`: polygon, floor, ceiling, exclusion zones) keeps
    the safety sphere in: margin = smallest distance of a sample to a fence boundary minus the safety radius, by
    the fence's exact distances (polygon edges and prism faces)."""

    name = GEOFENCE

    def check(self, positions_m: Array, world: World, safety_radius_m: float, resolution: Resolution
              ) -> CheckResult:
        fence, r = world.geofence, safety_radius_m
        if fence is None:
            return CheckResult(self.name, True, np.inf, n_samples=positions_m.shape[0])
        part, d = fence.binding(positions_m)
        margin = d - r
        reason = None if margin >= 0 else (f"geofence clearance {margin:.4f} m below the safety radius {r} m "
                                           f"({fence.describe(part)})")
        return CheckResult(self.name, margin >= 0, margin, part, reason, positions_m.shape[0])

