"""Exact clearance with FCL (python-fcl) on the original geometry: the collision backend the fleet plugs into
the certificate (:class:`FCLClearance`, a :class:`uavplan.checks.StateCheck`)."""

from __future__ import annotations

import hashlib
import math
import threading
from collections import OrderedDict

import fcl
import numpy as np
from numpy.typing import NDArray

from uavplan.checks import CLEARANCE, CheckResult, StateCheck
from uavplan.errors import MissionError
from uavplan.obstacles import Box, Obstacle, Sphere, VerticalCylinder, World
from uavplan.resolution import Resolution

from .world import MeshObstacle

Array = NDArray[np.float64]


def _fcl_object(o: Obstacle, z_span: tuple[float, float]) -> fcl.CollisionObject:
    if isinstance(o, MeshObstacle):
        bvh = fcl.BVHModel()
        bvh.beginModel(len(o.vertices), len(o.faces))
        bvh.addSubModel(np.asarray(o.vertices, float), np.asarray(o.faces, np.int32))
        bvh.endModel()
        return fcl.CollisionObject(bvh, fcl.Transform())
    if isinstance(o, Sphere):
        return fcl.CollisionObject(fcl.Sphere(o.radius_m), fcl.Transform(np.asarray(o.center_m)))
    if isinstance(o, Box):
        c, s = math.cos(o.yaw_rad), math.sin(o.yaw_rad)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return fcl.CollisionObject(fcl.Box(*o.size_m), fcl.Transform(rot, np.asarray(o.center_m)))
    if isinstance(o, VerticalCylinder):
        z0 = o.z_min_m if math.isfinite(o.z_min_m) else z_span[0]
        z1 = o.z_max_m if math.isfinite(o.z_max_m) else z_span[1]
        return fcl.CollisionObject(fcl.Cylinder(o.radius_m, z1 - z0),
                                   fcl.Transform(np.array([*o.center_xy_m, 0.5 * (z0 + z1)])))
    raise MissionError(f"obstacle {o.name!r}: no FCL geometry for {type(o).__name__}")


BOUND_SLACK_M = 1e-6
"""Taken off the world's signed distance before it bounds FCL's from below (round-off between the two)."""
NEAREST_FIRST, NEAREST_BATCH = 4, 64
"""Points measured by FCL at a time in :meth:`FCLWorld.nearest`: the first batch, and the most (the batches
double in between)."""


class FCLWorld:
    """The static obstacles as FCL objects in a broad-phase manager, for exact clearance certification."""

    def __init__(self, world: World) -> None:
        lo, hi = world.bounds_min_m[2], world.bounds_max_m[2]
        z_span = (lo - 10.0 if math.isfinite(lo) else -1e4, hi + 10.0 if math.isfinite(hi) else 1e4)
        self.world = world
        self.objects = [_fcl_object(o, z_span) for o in world.obstacles]
        self.manager = fcl.DynamicAABBTreeCollisionManager()
        if self.objects:
            self.manager.registerObjects(self.objects)
            self.manager.setup()
        self.meshes = [o for o in world.obstacles if isinstance(o, MeshObstacle)]
        # judgements of whole sample sets (FCLClearance.check_parts), kept for this process's certificates
        self.known: OrderedDict[bytes, tuple[CheckResult, ...]] = OrderedDict()
        self.known_lock = threading.Lock()

    def __reduce__(self) -> tuple[type[FCLWorld], tuple[World]]:
        # FCL objects do not pickle: a worker that receives the site rebuilds them from the same triangles
        return FCLWorld, (self.world,)

    def distances(self, points: Array) -> Array:
        """Exact distance (m) from each point (N, 3) to the nearest obstacle surface (0 on contact or inside;
        +inf without obstacles)."""
        if not self.objects:
            return np.full(points.shape[0], math.inf)
        # a point probe: FCL reports the exact distance to the nearest surface (0 on contact)
        probe = fcl.CollisionObject(fcl.Sphere(1e-9), fcl.Transform())
        out = np.empty(points.shape[0])
        for i, p in enumerate(points):
            probe.setTranslation(p)
            data = fcl.DistanceData()
            self.manager.distance(probe, data, fcl.defaultDistanceCallback)
            out[i] = max(float(data.result.min_distance), 0.0)
        return out

    def lower_bounds(self, points: Array) -> Array:
        """A lower bound of each point's distance to the nearest obstacle surface (N,), m: the exact signed
        distance of a primitive, and for a mesh the distance to its bounding box (0 inside the box: a mesh's
        surrogate grid is no bound for features thinner than its cells)."""
        out = np.full(points.shape[0], np.inf)
        for o in self.world.obstacles:
            np.minimum(out, self._bound(o, points), out=out)
        return out - BOUND_SLACK_M

    def obstacle_bounds(self, points: Array) -> Array:
        """:meth:`lower_bounds` per obstacle (O, N), m."""
        return np.array([self._bound(o, points) for o in self.world.obstacles]).reshape(-1, points.shape[0]) \
            - BOUND_SLACK_M

    @staticmethod
    def _bound(o: Obstacle, points: Array) -> Array:
        if isinstance(o, MeshObstacle):
            lo, hi = o.aabb_m
            gap = np.maximum(np.maximum(lo - points, points - hi), 0.0)
            return np.sqrt(np.sum(gap * gap, axis=1))  # type: ignore[no-any-return]
        return o.signed_distance(points)

    def nearest(self, points: Array, radii_m: Array | None = None) -> tuple[int, float]:
        """The point (index) nearest to an obstacle surface and its exact distance (m), as FCL measures every
        point, with FCL asked only where it can matter: every point is bounded from below
        (:meth:`lower_bounds`), and the points are measured in increasing order of that bound until it exceeds the
        smallest exact distance found. With ``radii_m`` (N,): the point of least distance - radius instead (its
        distance returned), each point's own radius (one check for samples with different allowances)."""
        r = np.zeros(points.shape[0]) if radii_m is None else np.broadcast_to(np.asarray(radii_m, float),
                                                                             (points.shape[0],))
        key = self.lower_bounds(points) - r
        order = np.argsort(key, kind="stable")
        best_i, best, best_d = int(order[0]), math.inf, math.inf
        c0, batch = 0, NEAREST_FIRST
        while c0 < order.size:  # batches growing from NEAREST_FIRST to NEAREST_BATCH points: often the first
            idx = order[c0:c0 + batch]  # few prove the nearest
            c0, batch = c0 + batch, min(2 * batch, NEAREST_BATCH)
            if key[idx[0]] >= best:
                break
            idx = idx[key[idx] < best]
            d = self.distances(points[idx])
            k = int(np.argmin(d - r[idx]))
            if d[k] - r[idx[k]] < best:
                best_i, best, best_d = int(idx[k]), float(d[k] - r[idx[k]]), float(d[k])
        return best_i, best_d

    def clearance(self, points: Array, safety_radius_m: float | Array) -> CheckResult:
        """Exact minimum over points (N, 3) of (distance to the nearest obstacle surface) - safety_radius_m (FCL,
        :meth:`nearest`; one radius or one per point (N,)); a point inside a solid counts as -inf (and names that
        obstacle)."""
        n = points.shape[0]
        if not self.objects:
            return CheckResult(CLEARANCE, True, math.inf, n_samples=n)
        per_point = np.ndim(safety_radius_m) > 0
        best_i, nearest = self.nearest(points, np.asarray(safety_radius_m, float) if per_point else None)
        radius = float(np.asarray(safety_radius_m, float)[best_i]) if per_point else float(safety_radius_m)
        best = nearest - radius
        probe = fcl.CollisionObject(fcl.Sphere(1e-9), fcl.Transform())
        probe.setTranslation(points[best_i])  # name the nearest obstacle at the worst sample: FCL asks only the
        # obstacles whose lower bound there does not exceed the nearest distance (the others are further)
        per_bound = self.obstacle_bounds(points[best_i][None])[:, 0]
        asked = np.flatnonzero(per_bound <= nearest + 1e-9)
        if asked.size == 0:
            asked = np.arange(len(self.objects))
        per = [fcl.distance(probe, self.objects[k], fcl.DistanceRequest(), fcl.DistanceResult()) for k in asked]
        best_name = self.world.obstacles[int(asked[int(np.argmin(per))])].name
        inside = next((m.name for m in self.meshes if np.any(m.occupied(points))), None)
        if inside is not None:
            best, best_name = -math.inf, inside
        reason = None if best >= 0.0 else (
            f"inside obstacle {inside!r}" if inside is not None else
            f"clearance {best:.4f} m below the safety radius {radius} m (FCL, obstacle {best_name!r})")
        return CheckResult(CLEARANCE, best >= 0.0, best, best_name, reason, n, inside)


    def clearance_parts(self, points: Array, radii_m: Array, parts: NDArray[np.intp], n_parts: int
                        ) -> list[CheckResult]:
        """:meth:`clearance` of each part of ``points`` (parts (N,): each point's part, 0 .. n_parts - 1), each
        point with its own radius. Exact for every part whose lower bound (:meth:`lower_bounds` less the radius)
        goes below zero (it may fail, or a point is inside a mesh's box) and for the part with the smallest
        margin over all (:meth:`nearest`, exact); every other part reports its lower bound, raised to just above
        that smallest margin (both are bounds of its own), without asking FCL."""
        counts = np.bincount(parts, minlength=n_parts)
        if not self.objects:
            return [CheckResult(CLEARANCE, True, math.inf, n_samples=int(c)) for c in counts]
        key = self.lower_bounds(points) - radii_m
        low = np.full(n_parts, math.inf)
        np.minimum.at(low, parts, key)
        gi, gd = self.nearest(points, radii_m)
        floor = float(np.nextafter(gd - radii_m[gi], math.inf))
        exact = set(np.flatnonzero(low < 0.0).tolist()) | {int(parts[gi])}
        out = []
        for p in range(n_parts):
            if p in exact:
                sel = np.flatnonzero(parts == p)
                out.append(self.clearance(points[sel], radii_m[sel]))
            else:
                out.append(CheckResult(CLEARANCE, True, max(float(low[p]), floor), n_samples=int(counts[p])))
        return out


KNOWN_PARTS = 256
"""Judgements of whole sample sets kept by :meth:`FCLClearance.check_parts` (least recently used dropped)."""


def _digest(positions_m: Array, parts: NDArray[np.intp], radii_m: Array, resolution: Resolution) -> bytes:
    h = hashlib.blake2b(digest_size=16)
    for a in (positions_m, parts, radii_m):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(repr(resolution).encode())
    return h.digest()


class FCLClearance(StateCheck):
    """Clearance by FCL on the original triangles and primitives (exact), at the resolution's clearance step."""

    name = CLEARANCE

    def __init__(self, fcl_world: FCLWorld) -> None:
        self.fcl_world = fcl_world

    def check(self, positions_m: Array, world: World, safety_radius_m: float, resolution: Resolution
              ) -> CheckResult:
        keep = resolution.thin(positions_m, resolution.clearance_step_m(safety_radius_m))
        return self.fcl_world.clearance(positions_m[keep], safety_radius_m)

    def check_parts(self, positions_m: Array, parts: NDArray[np.intp], safety_radii_m: Array, world: World,
                    resolution: Resolution) -> list[CheckResult]:
        """All parts in one pass (:meth:`FCLWorld.clearance_parts`): each part thinned to the clearance step of
        its smallest radius; FCL asked only where a part may fail and for the smallest margin."""
        key = _digest(positions_m, parts, safety_radii_m, resolution)
        w = self.fcl_world
        with w.known_lock:
            known = w.known.get(key)
            if known is not None:  # the same samples again (a mission form that changes only the timing)
                w.known.move_to_end(key)
                return list(known)
        n_parts = int(parts[-1]) + 1 if parts.size else 0
        bounds = np.searchsorted(parts, np.arange(n_parts + 1))
        keep = np.concatenate([a + resolution.thin(positions_m[a:b], resolution.clearance_step_m(
            float(safety_radii_m[a:b].min()))) for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]
            or [np.zeros(0, np.intp)])
        found = self.fcl_world.clearance_parts(positions_m[keep], safety_radii_m[keep], parts[keep], n_parts)
        with w.known_lock:
            w.known[key] = tuple(found)
            while len(w.known) > KNOWN_PARTS:
                w.known.popitem(last=False)
        return found
