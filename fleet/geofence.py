"""The site's geofence as a certificate check: a vertical prism (a polygon in the ENU x-y plane between a floor
and a ceiling) that every sampled position must stay inside."""

from __future__ import annotations

import math

import numpy as np
import shapely
from numpy.typing import NDArray

from uavplan.certify import CheckResult, StateCheck
from uavplan.problem import MissionProblem
from uavplan.resolution import Resolution

Array = NDArray[np.float64]
GEOFENCE = "geofence"


class GeofenceCheck(StateCheck):
    """Positions inside ``polygon`` (x, y, m) and within [floor_m, ceiling_m] (z, m), boundary included.

    The margin is the smallest of: the distance inside the polygon's boundary, the height above the floor and
    the height below the ceiling (m); negative outside."""

    name = GEOFENCE

    def __init__(self, polygon: shapely.Polygon, floor_m: float = -math.inf, ceiling_m: float = math.inf) -> None:
        self.polygon, self.floor_m, self.ceiling_m = polygon, floor_m, ceiling_m
        shapely.prepare(self.polygon)

    def __reduce__(self) -> tuple[type[GeofenceCheck], tuple[shapely.Polygon, float, float]]:
        return GeofenceCheck, (self.polygon, self.floor_m, self.ceiling_m)  # a worker's copy is prepared again

    def check(self, positions_m: Array, problem: MissionProblem, resolution: Resolution) -> CheckResult:
        x, y, z = positions_m[:, 0], positions_m[:, 1], positions_m[:, 2]
        inside = shapely.covers_xy(self.polygon, x, y)
        parts = {"polygon": np.inf, "floor": float(np.min(z - self.floor_m)),
                 "ceiling": float(np.min(self.ceiling_m - z))}
        if not np.all(inside):
            out = ~inside
            parts["polygon"] = -float(np.max(shapely.distance(self.polygon, shapely.points(x[out], y[out]))))
        else:  # how far inside: the nearest approach to the boundary
            parts["polygon"] = float(np.min(shapely.distance(self.polygon.boundary, shapely.points(x, y))))
        binding = min(parts, key=parts.__getitem__)
        margin = parts[binding]
        reason = None
        if margin < 0:
            reason = {"polygon": f"leaves the geofence polygon by {-margin:.3f} m",
                      "floor": f"flies {-margin:.3f} m below the geofence floor {self.floor_m:g} m",
                      "ceiling": f"flies {-margin:.3f} m above the geofence ceiling {self.ceiling_m:g} m"}[binding]
        return CheckResult(self.name, margin >= 0, margin, binding, reason, positions_m.shape[0])
