"""Obstacles behind one interface: signed distance (m, negative inside) of world points, ENU.

Primitives live here; the fleet layer adds FCL-backed meshes behind the same :class:`Obstacle` interface.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray

from . import kernels
from .errors import ParameterError
from .geofence import Geofence

Array = NDArray[np.float64]


def _positive(owner: str, name: str, value: float) -> float:
    v = float(value)
    if not (v > 0.0 and math.isfinite(v)):
        raise ParameterError(f"obstacle {owner!r}: {name} must be > 0 and finite, got {value!r}")
    return v


def _vec(owner: str, name: str, value: ArrayLike, n: int) -> tuple[float, ...]:
    a = np.asarray(value, float)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ParameterError(f"obstacle {owner!r}: {name} must be {n} finite numbers, got {value!r}")
    return tuple(float(x) for x in a)


def _rows(x: Array, y: Array, z: Array) -> tuple[Array, Array, Array]:
    """Coordinates (B, M) as contiguous float arrays for a compiled kernel."""
    return (np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(y, dtype=np.float64),
            np.ascontiguousarray(z, dtype=np.float64))


_DISC_QUAD_SEGS = 64  # 256-gon


def _disc(center: tuple[float, ...], radius: float, outer: bool) -> shapely.Geometry:
    grow = 1.0 / math.cos(math.pi / (4 * _DISC_QUAD_SEGS)) if outer else 1.0
    return shapely.Point(center[:2]).buffer(radius * grow, quad_segs=_DISC_QUAD_SEGS)


class Obstacle(ABC):
    """A static obstacle. ``scale_m`` is its characteristic radius, used to normalise penetration (eq. 11)."""

    name: str
    scale_m: float

    def signed_distance(self, points: ArrayLike) -> Array:
        """Signed distance (m) from points (..., 3) to the surface: > 0 outside, < 0 inside; shape (...)."""
        p = np.asarray(points, float)
        return self.distance_xyz(p[..., 0], p[..., 1], p[..., 2])

    @abstractmethod
    def distance_xyz(self, x: Array, y: Array, z: Array) -> Array:
        """Signed distance (m) of points given as coordinate arrays of one shape."""

    def penetration_xyz(self, x: Array, y: Array, z: Array, need_m: float, *,
                        compiled: bool = False) -> tuple[Array, Array]:
        """max(need_m - distance, 0) for points (B, M), and a lower bound of each row's smallest distance (B,).
        Subclasses may skip points that cannot be within need_m; with ``compiled`` (the swarm's compiled kernels,
        :mod:`uavplan.kernels`) they may compute the same figures in a compiled kernel."""
        sd = self.distance_xyz(x, y, z)
        return np.maximum(need_m - sd, 0.0), sd.min(axis=-1)

    @property
    def aabb_m(self) -> tuple[Array, Array]:
        """Axis-aligned bounding box (lower (3,), upper (3,)) in m; infinite where the obstacle is unbounded
        (the default: an obstacle that does not know its extent)."""
        return np.full(3, -np.inf), np.full(3, np.inf)

    def penetration_box_m(self, need_m: float) -> tuple[Array, Array]:
        """A box outside of which :meth:`penetration_xyz` is exactly 0 for ``need_m`` and every point's distance is
        more than ``need_m``: the bounding box grown by ``need_m`` for an exact distance (the default); larger
        for a surrogate that may report less distance than there is."""
        lo, hi = self.aabb_m
        return lo - need_m, hi + need_m

    @abstractmethod
    def cross_section(self, z_m: float, *, outer: bool = False) -> shapely.Geometry | None:
        """The obstacle's horizontal section at altitude z_m as a shapely (multi)polygon, or None.

        Curved boundaries are polygons with vertices on the curve (inside the true section); with ``outer``
        their edges are tangent to it instead (the polygon contains the true section)."""


@dataclass(frozen=True)
class Sphere(Obstacle):
    name: str
    center_m: tuple[float, float, float]
    radius_m: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", _vec(self.name, "center_m", self.center_m, 3))
        object.__setattr__(self, "radius_m", _positive(self.name, "radius_m", self.radius_m))

    @property
    def scale_m(self) -> float:  # type: ignore[override]
        return self.radius_m

    @property
    def aabb_m(self) -> tuple[Array, Array]:
        c = np.asarray(self.center_m)
        return c - self.radius_m, c + self.radius_m

    def distance_xyz(self, x: Array, y: Array, z: Array) -> Array:
        cx, cy, cz = self.center_m
        return np.sqrt((x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2) - self.radius_m

    def penetration_xyz(self, x: Array, y: Array, z: Array, need_m: float, *,
                        compiled: bool = False) -> tuple[Array, Array]:
        if compiled and kernels.AVAILABLE:
            return kernels.sphere_penetration(*_rows(x, y, z), *self.center_m, self.radius_m, float(need_m))
        return super().penetration_xyz(x, y, z, need_m)

    def cross_section(self, z_m: float, *, outer: bool = False) -> shapely.Geometry | None:
        dz = z_m - self.center_m[2]
        if abs(dz) >= self.radius_m:
            return None
        return _disc(self.center_m[:2], math.sqrt(self.radius_m**2 - dz**2), outer)


@dataclass(frozen=True)
class VerticalCylinder(Obstacle):
    """A vertical cylinder; z_min_m / z_max_m default to infinite extent (the paper's 2-D obstacles)."""

    name: str
    center_xy_m: tuple[float, float]
    radius_m: float
    z_min_m: float = -math.inf
    z_max_m: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_xy_m", _vec(self.name, "center_xy_m", self.center_xy_m, 2))
        object.__setattr__(self, "radius_m", _positive(self.name, "radius_m", self.radius_m))
        if not self.z_min_m < self.z_max_m:
            raise ParameterError(
                f"obstacle {self.name!r}: z_min_m must be < z_max_m, got {self.z_min_m} and {self.z_max_m}"
            )

    @property
    def scale_m(self) -> float:  # type: ignore[override]
        return self.radius_m

    @property
    def aabb_m(self) -> tuple[Array, Array]:
        cx, cy = self.center_xy_m
        r = self.radius_m
        return np.array([cx - r, cy - r, self.z_min_m]), np.array([cx + r, cy + r, self.z_max_m])

    def distance_xyz(self, x: Array, y: Array, z: Array) -> Array:
        dx = x - self.center_xy_m[0]
        dy = y - self.center_xy_m[1]
        radial = np.sqrt(dx * dx + dy * dy) - self.radius_m
        if math.isinf(self.z_min_m) and math.isinf(self.z_max_m):
            return radial
        axial = np.maximum(self.z_min_m - z, z - self.z_max_m)  # -inf-safe
        outside = np.sqrt(np.maximum(radial, 0.0) ** 2 + np.maximum(axial, 0.0) ** 2)
        return outside + np.minimum(np.maximum(radial, axial), 0.0)

    def penetration_xyz(self, x: Array, y: Array, z: Array, need_m: float, *,
                        compiled: bool = False) -> tuple[Array, Array]:
        if compiled and kernels.AVAILABLE:
            return kernels.cylinder_penetration(*_rows(x, y, z), *self.center_xy_m, self.radius_m,
                                                float(self.z_min_m), float(self.z_max_m), float(need_m))
        return super().penetration_xyz(x, y, z, need_m)

    def cross_section(self, z_m: float, *, outer: bool = False) -> shapely.Geometry | None:
        if not self.z_min_m <= z_m <= self.z_max_m:
            return None
        return _disc(self.center_xy_m, self.radius_m, outer)


@dataclass(frozen=True)
class Box(Obstacle):
    """A box with centre, full edge lengths and a yaw about +z (rad)."""

    name: str
    center_m: tuple[float, float, float]
    size_m: tuple[float, float, float]
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", _vec(self.name, "center_m", self.center_m, 3))
        size = _vec(self.name, "size_m", self.size_m, 3)
        for s in size:
            _positive(self.name, "size_m", s)
        object.__setattr__(self, "size_m", size)
        if not math.isfinite(float(self.yaw_rad)):
            raise ParameterError(f"obstacle {self.name!r}: yaw_rad must be finite, got {self.yaw_rad!r}")
        object.__setattr__(self, "yaw_rad", float(self.yaw_rad))

    @property
    def scale_m(self) -> float:  # type: ignore[override]
        return 0.5 * min(self.size_m[0], self.size_m[1])

    @property
    def aabb_m(self) -> tuple[Array, Array]:
        c, s = abs(math.cos(self.yaw_rad)), abs(math.sin(self.yaw_rad))
        hx, hy, hz = (0.5 * v for v in self.size_m)
        half = np.array([c * hx + s * hy, s * hx + c * hy, hz])
        return np.asarray(self.center_m) - half, np.asarray(self.center_m) + half

    def distance_xyz(self, x: Array, y: Array, z: Array) -> Array:
        px, py, pz = x - self.center_m[0], y - self.center_m[1], z - self.center_m[2]
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        qx = np.abs(c * px + s * py) - 0.5 * self.size_m[0]
        qy = np.abs(-s * px + c * py) - 0.5 * self.size_m[1]
        qz = np.abs(pz) - 0.5 * self.size_m[2]
        outside = np.sqrt(np.maximum(qx, 0.0) ** 2 + np.maximum(qy, 0.0) ** 2 + np.maximum(qz, 0.0) ** 2)
        return outside + np.minimum(np.maximum(np.maximum(qx, qy), qz), 0.0)

    def penetration_xyz(self, x: Array, y: Array, z: Array, need_m: float, *,
                        compiled: bool = False) -> tuple[Array, Array]:
        if compiled and kernels.AVAILABLE:
            return kernels.box_penetration(*_rows(x, y, z), *self.center_m, math.cos(self.yaw_rad),
                                           math.sin(self.yaw_rad), 0.5 * self.size_m[0], 0.5 * self.size_m[1],
                                           0.5 * self.size_m[2], float(need_m))
        return super().penetration_xyz(x, y, z, need_m)

    def cross_section(self, z_m: float, *, outer: bool = False) -> shapely.Geometry | None:
        if abs(z_m - self.center_m[2]) > 0.5 * self.size_m[2]:
            return None
        hx, hy = 0.5 * self.size_m[0], 0.5 * self.size_m[1]
        rect = shapely.Polygon([(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)])
        rect = shapely.affinity.rotate(rect, self.yaw_rad, origin=(0, 0), use_radians=True)
        return shapely.affinity.translate(rect, self.center_m[0], self.center_m[1])


@dataclass(frozen=True)
class World:
    """The static environment: obstacles, the flight volume (axis-aligned, ENU, m) and an optional geofence
    (:class:`uavplan.geofence.Geofence`: polygon, floor, ceiling, exclusion zones), which the vehicle's safety
    sphere must respect like an obstacle."""

    obstacles: tuple[Obstacle, ...] = ()
    bounds_min_m: tuple[float, float, float] = (-math.inf, -math.inf, -math.inf)
    bounds_max_m: tuple[float, float, float] = (math.inf, math.inf, math.inf)
    geofence: Geofence | None = None
    _names: tuple[str, ...] = field(default=(), init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        names = [o.name for o in self.obstacles]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ParameterError(f"World: obstacle names must be unique, {sorted(dup)} appear more than once")
        lo, hi = np.asarray(self.bounds_min_m, float), np.asarray(self.bounds_max_m, float)
        if lo.shape != (3,) or hi.shape != (3,) or np.any(np.isnan(lo)) or np.any(np.isnan(hi)) or np.any(lo >= hi):
            raise ParameterError(
                f"World: bounds_min_m must be below bounds_max_m on every axis, got {self.bounds_min_m} "
                f"and {self.bounds_max_m}"
            )
        object.__setattr__(self, "_names", tuple(names))

    @classmethod
    def of(cls, obstacles: Iterable[Obstacle], bounds_min_m: Sequence[float] | None = None,
           bounds_max_m: Sequence[float] | None = None, geofence: Geofence | None = None) -> World:
        lo = (-math.inf,) * 3 if bounds_min_m is None else tuple(float(v) for v in bounds_min_m)
        hi = (math.inf,) * 3 if bounds_max_m is None else tuple(float(v) for v in bounds_max_m)
        return cls(tuple(obstacles), lo, hi, geofence)  # type: ignore[arg-type]

    def signed_distances(self, points: ArrayLike) -> Array:
        """(..., n_obstacles) signed distances (m)."""
        p = np.asarray(points, float)
        if not self.obstacles:
            return np.empty(p.shape[:-1] + (0,))
        return np.stack([o.signed_distance(p) for o in self.obstacles], axis=-1)

    def clearance(self, points: ArrayLike) -> Array:
        """Distance (m) to the nearest obstacle surface, (...); +inf without obstacles."""
        d = self.signed_distances(points)
        return d.min(axis=-1) if d.shape[-1] else np.full(d.shape[:-1], np.inf)

    def boxes_m(self) -> Array:
        """(n, 2, 3) axis-aligned bounding boxes (lower, upper) of the obstacles and the geofence's exclusion
        zones, m; infinite where unbounded."""
        boxes = [np.stack(o.aabb_m) for o in self.obstacles]
        out = np.stack(boxes) if boxes else np.empty((0, 2, 3))
        return out if self.geofence is None else np.concatenate([out, self.geofence.boxes_m()])

    @property
    def scales_m(self) -> Array:
        return np.array([o.scale_m for o in self.obstacles])

    def bounds_excess(self, points: ArrayLike) -> Array:
        """How far (m) points (..., 3) lie outside the flight volume (0 inside), (...)."""
        p = np.asarray(points, float)
        return self.bounds_excess_xyz(p[..., 0], p[..., 1], p[..., 2])

    def bounds_excess_xyz(self, x: Array, y: Array, z: Array) -> Array:
        out = np.zeros(np.shape(x))
        for c, lo, hi in zip((x, y, z), self.bounds_min_m, self.bounds_max_m, strict=True):
            if math.isfinite(lo) or math.isfinite(hi):
                out = np.maximum(out, np.maximum(lo - c, 0.0) + np.maximum(c - hi, 0.0))
        return out

    @property
    def bounded(self) -> bool:
        return any(math.isfinite(v) for v in (*self.bounds_min_m, *self.bounds_max_m))
