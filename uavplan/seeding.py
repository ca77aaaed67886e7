"""Initial guesses for the swarm: the shortest path around the inflated obstacles' horizontal sections
(visibility graph, Lozano-Perez & Wesley 1979), resampled into waypoints."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse
import scipy.sparse.csgraph
import shapely
from numpy.typing import ArrayLike, NDArray

from .obstacles import World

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
            c = np.asarray(poly.exterior.coords)[:-1]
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
    for o in world.obstacles:
        sec = o.cross_section(z_m, outer=circumscribe)
        if sec is None:
            continue
        if circumscribe:
            tol = margin * max(o.scale_m, 0.1)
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
