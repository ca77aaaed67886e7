"""Initial guesses for the swarm: the shortest path around the inflated obstacles' horizontal sections
(visibility graph, Lozano-Perez & Wesley 1979), resampled into waypoints."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
import shapely
from numpy.typing import ArrayLike, NDArray

from .obstacles import World
from .problem import MissionProblem

Array = NDArray[np.float64]


def _blocked(p0: Array, p1: Array, e0: Array, e1: Array, union: shapely.Geometry, chunk: int = 4096) -> NDArray:
    """Whether each segment p0 -> p1 (S, 2) enters the interior of ``union`` (edges e0 -> e1, (E, 2)):
    a proper crossing of an edge, or a point of the segment strictly inside."""
    out = np.zeros(p0.shape[0], dtype=bool)
    d = e1 - e0
    scale = max(1.0, float(np.abs(np.concatenate([p0, p1])).max(initial=1.0)))
    eps = 1e-12 * scale * scale
    for a in range(0, p0.shape[0], chunk):
        s0, s1 = p0[a:a + chunk, None, :], p1[a:a + chunk, None, :]
        r = s1 - s0
        o1 = r[..., 0] * (e0[None, :, 1] - s0[..., 1]) - r[..., 1] * (e0[None, :, 0] - s0[..., 0])
        o2 = r[..., 0] * (e1[None, :, 1] - s0[..., 1]) - r[..., 1] * (e1[None, :, 0] - s0[..., 0])
        o3 = d[None, :, 0] * (s0[..., 1] - e0[None, :, 1]) - d[None, :, 1] * (s0[..., 0] - e0[None, :, 0])
        o4 = d[None, :, 0] * (s1[..., 1] - e0[None, :, 1]) - d[None, :, 1] * (s1[..., 0] - e0[None, :, 0])
        out[a:a + chunk] = np.any((o1 * o2 < -eps) & (o3 * o4 < -eps), axis=1)
    # chords through an obstacle between two of its own vertices cross no edge: probe points on the segment
    inner = shapely.buffer(union, -1e-7 * scale)
    if not inner.is_empty:
        shapely.prepare(inner)
        for frac in (0.5, 0.25, 0.75):
            q = p0 + frac * (p1 - p0)
            out |= shapely.contains_xy(inner, q[:, 0], q[:, 1])
    return out


def _tangent(v: Array, w: Array, prev: Array, nxt: Array) -> NDArray[np.bool_]:
    r = w - v
    a = r[:, 0] * (prev[:, 1] - v[:, 1]) - r[:, 1] * (prev[:, 0] - v[:, 0])
    b = r[:, 0] * (nxt[:, 1] - v[:, 1]) - r[:, 1] * (nxt[:, 0] - v[:, 0])
    return a * b >= 0.0


def visibility_shortest_path(polygons: Sequence[shapely.Geometry], start_xy: ArrayLike,
                             goal_xy: ArrayLike) -> tuple[Array, float]:
    """Shortest polyline (K, 2) from start to goal that does not enter the interior of any polygon, and its
    length (m). Exact for polygonal obstacles (Lozano-Perez & Wesley 1979); (empty, inf) if unreachable."""
    s, g = np.asarray(start_xy, float), np.asarray(goal_xy, float)
    union = shapely.union_all([p for p in polygons if p is not None and not p.is_empty])
    nodes, prev, nxt, e0, e1 = [s, g], [s, g], [s, g], [], []
    if not union.is_empty:
        for poly in getattr(union, "geoms", [union]):
            for ring in [poly.exterior, *poly.interiors]:
                c = np.asarray(ring.coords)
                e0.append(c[:-1])
                e1.append(c[1:])
            for ring in [poly.exterior, *poly.interiors]:  # a hole's vertices too: a fence is a hole in its frame
                c = np.asarray(ring.coords)[:-1]
                nodes.extend(c)
                prev.extend(np.roll(c, 1, axis=0))
                nxt.extend(np.roll(c, -1, axis=0))
    pts, pv, nx = np.asarray(nodes), np.asarray(prev), np.asarray(nxt)
    n = pts.shape[0]
    i, j = np.triu_indices(n, k=1)
    # a shortest path only bends at a vertex it touches tangentially: keep segments tangent at both ends
    # (both ring neighbours of the vertex on one side of the segment's line)
    keep = _tangent(pts[i], pts[j], pv[i], nx[i]) & _tangent(pts[j], pts[i], pv[j], nx[j])
    i, j = i[keep], j[keep]
    if union.is_empty:
        visible = np.ones(i.size, dtype=bool)
    else:
        visible = ~_blocked(pts[i], pts[j], np.vstack(e0), np.vstack(e1), union)
    w = np.linalg.norm(pts[i] - pts[j], axis=1)
    graph = scipy.sparse.coo_matrix((w[visible], (i[visible], j[visible])), shape=(n, n)).tocsr()
    dist, pred = scipy.sparse.csgraph.dijkstra(graph, directed=False, indices=0, return_predecessors=True)
    if not np.isfinite(dist[1]):
        return np.empty((0, 2)), float("inf")
    path = [1]
    while path[-1] != 0:
        path.append(int(pred[path[-1]]))
    return pts[path[::-1]], float(dist[1])


def inflated_sections(world: World, z_m: float, inflate_m: float, *, quad_segs: int = 3,
                      circumscribe: bool = True, margin: float = 0.02) -> list[shapely.Geometry]:
    """Obstacle sections at altitude z_m grown by ``inflate_m`` (the Minkowski sum with a disc).

    circumscribe=False: vertices on the true boundary, so each polygon lies inside the true inflated
    section (a path around them is a lower bound). circumscribe=True: each polygon contains the true
    inflated section (edges outside it), grown further by ``margin`` x the obstacle's scale and simplified
    to few vertices: a coarse, safe outline for seeding.
    """
    out = []
    sections = [(o.cross_section(z_m, outer=circumscribe), o.scale_m) for o in world.obstacles]
    if world.geofence is not None:  # what the fence forbids at this altitude, within the flight volume's box
        lo, hi = np.asarray(world.bounds_min_m, float), np.asarray(world.bounds_max_m, float)
        box = (np.where(np.isfinite(lo), lo, -1e4), np.where(np.isfinite(hi), hi, 1e4))
        sections += [(g, 1.0) for g in world.geofence.cross_section(z_m, box)]
    for sec, scale in sections:
        if sec is None:
            continue
        if circumscribe:
            tol = margin * max(scale, 0.1)
            grow = inflate_m / np.cos(np.pi / (4 * quad_segs)) + 2.0 * tol
            sec = sec.buffer(grow, quad_segs=quad_segs)
            if tol > 0:
                sec = sec.simplify(tol)  # Douglas-Peucker moves the boundary by at most tol < 2 tol grown
        else:
            sec = sec.buffer(inflate_m, quad_segs=quad_segs)
        out.append(sec)
    return out


def shortest_path_bounds(world: World, start_xy: ArrayLike, goal_xy: ArrayLike, z_m: float, inflate_m: float,
                         *, quad_segs: int = 32) -> tuple[float, float]:
    """Lower and upper bound (m) on the shortest 2-D path at altitude z_m around the obstacles inflated by
    ``inflate_m``: the visibility-graph shortest path around inscribed and around circumscribed polygons."""
    lower = visibility_shortest_path(inflated_sections(world, z_m, inflate_m, quad_segs=quad_segs,
                                                       circumscribe=False), start_xy, goal_xy)[1]
    upper = visibility_shortest_path(inflated_sections(world, z_m, inflate_m, quad_segs=quad_segs,
                                                       circumscribe=True, margin=0.0), start_xy, goal_xy)[1]
    return lower, upper


def resample_polyline(poly: Array, fractions: Array) -> Array:
    """Points at the given fractions (0..1) of a polyline's arc length, (len(fractions), dim)."""
    seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    target = np.asarray(fractions) * cum[-1]
    return np.stack([np.interp(target, cum, poly[:, k]) for k in range(poly.shape[1])], axis=-1)


# ---- vertical sections: routes over, under and between obstacles ---------------------------------------------
SECTION_CELLS = 8000
"""Largest number of grid cells of one vertical section (its spacing grows for long legs and tall volumes)."""
SECTION_MIN_PITCH_M = 0.2
"""Finest grid spacing of a vertical section."""
_STEPS = [(du, dz) for du in range(-2, 3) for dz in range(-2, 3)
          if (du, dz) != (0, 0) and math.gcd(abs(du), abs(dz)) == 1]  # 16 directions: angles within 13.3 degrees


def free_clearance(world: World, points: ArrayLike) -> tuple[Array, Array]:
    """For points (N, 3): the clearance to the nearest obstacle (m, +inf without obstacles) and how far the point
    lies inside the flight volume and the geofence (m, negative outside; the smallest margin to any of their
    boundaries; +inf where unbounded)."""
    p = np.asarray(points, float)
    clear = world.clearance(p)
    lo, hi = np.asarray(world.bounds_min_m), np.asarray(world.bounds_max_m)
    with np.errstate(invalid="ignore"):
        inside = np.min(np.minimum(p - lo, hi - p), axis=-1)
    inside = np.where(np.isnan(inside), np.inf, inside)
    fence = world.geofence
    if fence is not None:
        clear = np.minimum(clear, fence.signed_distance(p))
    return clear, inside


def section_route(world: World, spine_xy: ArrayLike, z_start_m: float, z_goal_m: float, need_m: float,
                  z_range_m: tuple[float, float], *, max_cells: int = SECTION_CELLS,
                  z_limit_m: tuple[float, float] | None = None) -> Array | None:
    """The shortest route (K, 3) in the vertical surface over a horizontal polyline ``spine_xy`` (K0, 2), from
    its first point at z_start_m to its last at z_goal_m, that keeps ``need_m`` from every obstacle (and the
    geofence) and stays in the flight volume: a grid over (arc length, z) with the world's own 3-D distances at
    its nodes, a 16-connected shortest path (Dijkstra), then shortcut along line of sight. Over, under and
    between obstacles alike; None if the section holds no such route. ``z_limit_m`` confines the route to a band
    of altitudes (to ask for the route under a wall rather than over it, say)."""
    spine = np.asarray(spine_xy, float)
    seg = np.linalg.norm(np.diff(spine, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    length = float(cum[-1])
    z0, z1 = (float(v) for v in z_range_m)
    if z_limit_m is not None:
        z0, z1 = max(z0, z_limit_m[0]), min(z1, z_limit_m[1])
    if not (z1 > z0 and length > 0 and z0 <= min(z_start_m, z_goal_m) and max(z_start_m, z_goal_m) <= z1):
        return None
    pitch = max(SECTION_MIN_PITCH_M, math.sqrt(length * (z1 - z0) / max_cells))
    nu = max(2, int(math.ceil(length / pitch)) + 1)
    nz = max(2, int(math.ceil((z1 - z0) / pitch)) + 1)
    u = np.linspace(0.0, length, nu)
    z = np.linspace(z0, z1, nz)
    xy = np.stack([np.interp(u, cum, spine[:, 0]), np.interp(u, cum, spine[:, 1])], axis=-1)
    pts = np.concatenate([np.repeat(xy, nz, axis=0), np.tile(z, nu)[:, None]], axis=1)
    clear, inside = free_clearance(world, pts)
    # a node is free when its own clearance holds the need plus the grid's reach: the edges between free nodes
    # are then clear up to the half-diagonal of a cell, which the swarm refines anyway
    free = ((clear >= need_m + 0.5 * pitch) & (inside >= 0.0)).reshape(nu, nz)
    i_s, i_g = (0, int(np.argmin(np.abs(z - z_start_m)))), (nu - 1, int(np.argmin(np.abs(z - z_goal_m))))
    free[i_s] = free[i_g] = True  # the endpoints are the mission's, checked where the mission is posed
    idx = np.arange(nu * nz).reshape(nu, nz)
    rows, cols, w = [], [], []
    for du, dz in _STEPS:
        if du < 0 or (du == 0 and dz < 0):
            continue  # undirected: each pair once
        a = free[max(0, -du):nu - max(0, du), max(0, -dz):nz - max(0, dz)]
        b = free[max(0, du):nu + min(0, du), max(0, dz):nz + min(0, dz)]
        ok = a & b
        src = idx[max(0, -du):nu - max(0, du), max(0, -dz):nz - max(0, dz)][ok]
        dst = idx[max(0, du):nu + min(0, du), max(0, dz):nz + min(0, dz)][ok]
        rows.append(src)
        cols.append(dst)
        w.append(np.full(src.size, math.hypot(du * (u[1] - u[0]), dz * (z[1] - z[0]))))
    graph = scipy.sparse.coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))),
                                    shape=(nu * nz, nu * nz)).tocsr()
    s, g = int(idx[i_s]), int(idx[i_g])
    dist, pred = scipy.sparse.csgraph.dijkstra(graph, directed=False, indices=s, return_predecessors=True)
    if not np.isfinite(dist[g]):
        return None
    cells = [g]
    while cells[-1] != s:
        cells.append(int(pred[cells[-1]]))
    cells = cells[::-1]
    uz = np.stack([u[np.asarray(cells) // nz], z[np.asarray(cells) % nz]], axis=-1)
    uz[0, 1], uz[-1, 1] = z_start_m, z_goal_m

    def visible(a: Array, b: Array) -> bool:  # every grid node within half a cell of the chord is free
        n = int(math.ceil(np.linalg.norm((b - a) / (u[1] - u[0], z[1] - z[0])) * 2)) + 1
        q = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        iu = np.clip(np.rint(q[:, 0] / (u[1] - u[0])).astype(int), 0, nu - 1)
        iz = np.clip(np.rint((q[:, 1] - z0) / (z[1] - z[0])).astype(int), 0, nz - 1)
        return bool(np.all(free[iu, iz]))

    kept, i = [uz[0]], 0
    while i < len(uz) - 1:  # greedy line-of-sight shortcut (string pulling)
        j = len(uz) - 1
        while j > i + 1 and not visible(uz[i], uz[j]):
            j -= 1
        kept.append(uz[j])
        i = j
    out = np.asarray(kept)
    return np.column_stack([np.interp(out[:, 0], cum, spine[:, 0]), np.interp(out[:, 0], cum, spine[:, 1]),
                            out[:, 1]])


# ---- candidate routes for the swarm ---------------------------------------------------------------------------
class SeedRoutes(NamedTuple):
    """Candidate routes of a problem, best first: each a list of per-leg polylines (K, 3) (start, via points,
    goal), and the length (m) of the shortest candidate, the route length the swarm's sample count is chosen for."""

    candidates: list[list[Array]]
    straight: list[Array]
    length_m: float

    def points(self) -> Array:
        """(P, 3) every vertex of every candidate (the waypoints' search box must hold them)."""
        return np.vstack([p for c in self.candidates for p in c])


def _length(poly: Array) -> float:
    return float(np.sum(np.linalg.norm(np.diff(poly, axis=0), axis=1)))


def _blocked_3d(world: World, a: Array, b: Array, need_m: float, step_m: float = 0.25) -> bool:
    n = max(2, int(math.ceil(np.linalg.norm(b - a) / step_m)) + 1)
    clear, inside = free_clearance(world, a + np.linspace(0.0, 1.0, n)[:, None] * (b - a))
    return bool(np.any(clear[1:-1] < need_m) or np.any(inside < 0.0))


def seed_routes(problem: MissionProblem, inflation_m: float) -> SeedRoutes:
    """Candidate routes per leg (start, via points, goal), each keeping ``inflation_m`` from the obstacles:

    - *around*: the visibility-graph shortest path round the obstacles' sections at the leg's mean altitude
      (Lozano-Perez & Wesley 1979), altitude linear along it;
    - unless the altitude is fixed and where the straight leg is blocked: *over or under*, the shortest route in
      the vertical section through the straight leg (:func:`section_route`), then the same confined to the other
      side of the leg's altitude band (under where the first went over, and over where it went under), and
      *around and over*: the vertical section along the *around* route, for a detour that must also climb or
      duck (a gantry, a bridge with piers);
    - the straight leg.

    Candidates are combined leg by leg (a leg without a candidate of one kind takes the *around* route, else the
    straight one) and ordered: around, over or under, the other side, around and over, straight. The length is
    that of the shortest candidate per leg, summed (the straight leg where none is found)."""
    world = problem.world
    route = problem.route
    lo, hi = problem.waypoint_bounds()
    z_range = (float(lo[2]), float(hi[2]))
    kinds = ("around", "section", "other_side", "around_section")
    per_leg: list[dict[str, Array]] = []
    straight: list[Array] = []
    total = 0.0
    for a, b in zip(route[:-1, :3], route[1:, :3], strict=True):
        line = np.stack([a, b])
        straight.append(line)
        found: dict[str, Array] = {}
        polys = inflated_sections(world, 0.5 * (a[2] + b[2]), inflation_m)
        poly, length = visibility_shortest_path(polys, a[:2], b[:2])
        around = None
        if bool(np.isfinite(length)) and poly.shape[0] > 2:
            zs = a[2] + (b[2] - a[2]) * np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0),
                                                                                       axis=1))]) / length
            around = np.column_stack([poly, zs])
            found["around"] = around
        if not problem.fixed_altitude and (around is not None or _blocked_3d(world, a, b, inflation_m)):
            sec = section_route(world, line[:, :2], a[2], b[2], inflation_m, z_range)
            if sec is not None:
                found["section"] = sec
                band = (min(a[2], b[2]), max(a[2], b[2]))
                limit = (z_range[0], band[1]) if sec[:, 2].max() > band[1] + 1e-6 else (band[0], z_range[1])
                other = section_route(world, line[:, :2], a[2], b[2], inflation_m, z_range, z_limit_m=limit)
                if other is not None and not np.array_equal(other, sec):
                    found["other_side"] = other
            if around is not None:
                dev = section_route(world, around[:, :2], a[2], b[2], inflation_m, z_range)
                if dev is not None:
                    found["around_section"] = dev
        lengths = [_length(p) for p in found.values()]
        if problem.fixed_altitude and around is not None:  # the 2-D bound at that altitude, as before
            total += float(np.sum(np.linalg.norm(np.diff(around[:, :2], axis=0), axis=1)))
        else:
            total += min(lengths) if lengths else float(np.linalg.norm(b - a))
        per_leg.append(found)
    candidates = []
    for kind in kinds:
        if any(kind in f for f in per_leg):
            candidates.append([f.get(kind, f.get("around", s)) for f, s in zip(per_leg, straight, strict=True)])
    candidates.append(straight)
    return SeedRoutes(candidates, straight, total)
