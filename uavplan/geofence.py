"""Geofence: where the vehicles may fly, as a constraint of the planner (ENU, m).

A fence is an optional inclusion polygon (a vertical prism), a floor and a ceiling, and exclusion zones (vertical
prisms over a polygon, between two altitudes) that no vehicle may enter. Like an obstacle it constrains the
vehicle's safety sphere: every point within the safety radius of the vehicle's centre stays inside the polygon,
between floor and ceiling and outside every zone. :meth:`Geofence.signed_distance` is the distance of a point to
the nearest fence boundary, positive where the point is allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError

Array = NDArray[np.float64]


def _ring(owner: str, polygon: ArrayLike) -> tuple[tuple[float, float], ...]:
    a = np.asarray(polygon, float)
    if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] < 3 or not np.all(np.isfinite(a)):
        raise ParameterError(f"{owner}: polygon must be >= 3 finite (x, y) vertices in m, got {polygon!r}")
    if np.array_equal(a[0], a[-1]):
        a = a[:-1]
    poly = shapely.Polygon(a)
    if not poly.is_valid or not poly.area > 0:
        raise ParameterError(f"{owner}: polygon must be simple with a positive area, got {a.tolist()}")
    return tuple((float(x), float(y)) for x, y in a)


def polygon_signed_distance(vertices: Array, x: Array, y: Array) -> Array:
    """Signed distance (m) of points (x, y) to a simple polygon (V, 2): positive outside, negative inside."""
    a = vertices
    b = np.roll(vertices, -1, axis=0)
    d = np.full(np.shape(x), np.inf)
    inside = np.zeros(np.shape(x), bool)
    for (ax, ay), (bx, by) in zip(a, b, strict=True):
        ex, ey = bx - ax, by - ay
        px, py = x - ax, y - ay
        t = np.clip((px * ex + py * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        np.minimum(d, np.hypot(px - t * ex, py - t * ey), out=d)
        crosses = (ay > y) != (by > y)  # even-odd rule on a ray towards +x
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = ax + (y - ay) * ex / ey
        inside ^= crosses & (x < xi)
    return np.where(inside, -d, d)


@dataclass(frozen=True)
class ExclusionZone:
    """A vertical prism no vehicle may enter: a simple polygon (x, y m, ENU) between z_min_m and z_max_m
    (default: from the ground up without limit)."""

    name: str
    polygon_xy_m: tuple[tuple[float, float], ...]
    z_min_m: float = -math.inf
    z_max_m: float = math.inf
    _v: Array = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "polygon_xy_m", _ring(f"exclusion zone {self.name!r}", self.polygon_xy_m))
        if not self.z_min_m < self.z_max_m:
            raise ParameterError(f"exclusion zone {self.name!r}: z_min_m must be < z_max_m, got {self.z_min_m} and "
                                 f"{self.z_max_m}")
        object.__setattr__(self, "_v", np.asarray(self.polygon_xy_m, float))

    def distance_xyz(self, x: Array, y: Array, z: Array) -> Array:
        """Signed distance (m) to the prism: positive outside (allowed), negative inside."""
        radial = polygon_signed_distance(self._v, x, y)
        axial = np.maximum(self.z_min_m - z, z - self.z_max_m)
        outside = np.sqrt(np.maximum(radial, 0.0) ** 2 + np.maximum(axial, 0.0) ** 2)
        return outside + np.minimum(np.maximum(radial, axial), 0.0)

    @property
    def aabb_m(self) -> tuple[Array, Array]:
        return (np.array([*self._v.min(axis=0), self.z_min_m]), np.array([*self._v.max(axis=0), self.z_max_m]))


@dataclass(frozen=True)
class Geofence:
    """Where vehicles may fly: inside ``polygon_xy_m`` (None: anywhere in x, y), between ``floor_m`` and
    ``ceiling_m`` (m, ENU z) and outside every exclusion zone."""

    polygon_xy_m: tuple[tuple[float, float], ...] | None = None
    floor_m: float = -math.inf
    ceiling_m: float = math.inf
    exclusions: tuple[ExclusionZone, ...] = ()
    _v: Array | None = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        if self.polygon_xy_m is not None:
            object.__setattr__(self, "polygon_xy_m", _ring("geofence", self.polygon_xy_m))
            object.__setattr__(self, "_v", np.asarray(self.polygon_xy_m, float))
        if not self.floor_m < self.ceiling_m or math.isnan(self.floor_m) or math.isnan(self.ceiling_m):
            raise ParameterError(f"geofence: floor_m must be < ceiling_m, got {self.floor_m} and {self.ceiling_m}")
        object.__setattr__(self, "exclusions", tuple(self.exclusions))
        names = [z.name for z in self.exclusions]
        if len(set(names)) != len(names):
            raise ParameterError(f"geofence: exclusion zone names must be unique, got {names}")

    def parts(self, points: ArrayLike) -> dict[str, Array]:
        """Signed distance (m, positive where allowed) of points (..., 3) to each fence boundary, by name:
        'polygon', 'floor', 'ceiling' and each exclusion zone's name (only those that exist)."""
        p = np.asarray(points, float)
        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        out: dict[str, Array] = {}
        if self._v is not None:
            out["polygon"] = -polygon_signed_distance(self._v, x, y)
        if math.isfinite(self.floor_m):
            out["floor"] = z - self.floor_m
        if math.isfinite(self.ceiling_m):
            out["ceiling"] = self.ceiling_m - z
        for zone in self.exclusions:
            out[zone.name] = zone.distance_xyz(x, y, z)
        return out

    def signed_distance(self, points: ArrayLike) -> Array:
        """Distance (m) of points (..., 3) to the nearest fence boundary, positive where allowed (inside the
        polygon, between floor and ceiling, outside every zone), negative outside; +inf for an empty fence."""
        p = np.asarray(points, float)
        return self.signed_distance_xyz(p[..., 0], p[..., 1], p[..., 2])

    def signed_distance_xyz(self, x: Array, y: Array, z: Array) -> Array:
        d = np.full(np.shape(x), np.inf)
        if self._v is not None:
            np.minimum(d, -polygon_signed_distance(self._v, x, y), out=d)
        if math.isfinite(self.floor_m):
            np.minimum(d, z - self.floor_m, out=d)
        if math.isfinite(self.ceiling_m):
            np.minimum(d, self.ceiling_m - z, out=d)
        for zone in self.exclusions:
            np.minimum(d, zone.distance_xyz(x, y, z), out=d)
        return d

    def binding(self, points: ArrayLike) -> tuple[str, float]:
        """The fence boundary nearest to any of points (N, 3) and that smallest distance (m)."""
        best, name = math.inf, ""
        for k, d in self.parts(points).items():
            m = float(np.min(d))
            if m < best:
                best, name = m, k
        return name, best

    def describe(self, part: str) -> str:
        """'floor_m 1 m', 'the polygon', "exclusion zone 'depot'": a boundary named as a user wrote it."""
        if part == "floor":
            return f"floor_m {self.floor_m:g} m"
        if part == "ceiling":
            return f"ceiling_m {self.ceiling_m:g} m"
        if part == "polygon":
            return "polygon_enu_m"
        return f"exclusion zone {part!r}"

    def cross_section(self, z_m: float, box: tuple[Array, Array]) -> list[shapely.Geometry]:
        """Where the fence forbids flight at altitude z_m, within the horizontal box (lower (2,), upper (2,)), as
        polygons: the zones that span z_m and the box outside the polygon (all of the box below the floor or above
        the ceiling). For seeding, like an obstacle's section."""
        lo, hi = np.asarray(box[0], float)[:2], np.asarray(box[1], float)[:2]
        frame = shapely.box(*(lo - 1.0), *(hi + 1.0))
        if not self.floor_m <= z_m <= self.ceiling_m:
            return [frame]
        out = [shapely.Polygon(zone.polygon_xy_m) for zone in self.exclusions if zone.z_min_m <= z_m <= zone.z_max_m]
        if self.polygon_xy_m is not None:
            outside = frame.difference(shapely.Polygon(self.polygon_xy_m))
            if not outside.is_empty:
                out.append(outside)
        return out

    def boxes_m(self) -> Array:
        """(n, 2, 3) bounding boxes of the exclusion zones."""
        if not self.exclusions:
            return np.empty((0, 2, 3))
        return np.stack([np.stack(z.aabb_m) for z in self.exclusions])
