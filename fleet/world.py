"""Mesh obstacles behind the core Obstacle interface: a conservative signed-distance grid for the swarm.

Surrogate: each mesh is voxelised, filled, and turned into a signed distance grid by Euclidean distance transforms
(scipy). Inside and outside come from the parity of vertical ray crossings for a closed (watertight) mesh, and from
the generalised winding number (Jacobson et al. 2013; libigl's fast approximation, Barill et al. 2018) for one that
is not: a building without its bottom faces, a shell with gaps, counts as closed across its openings (|w| > 1/2)
instead of turning inside out under the parity rule. The grid value is lowered by its worst-case error (surface
quantisation plus trilinear interpolation, 1.74 x pitch), so the surrogate never reports more clearance than there
is. Grids are cached on disk by content hash (and pitch) and memory-mapped read only, so the processes of a run, and
every later run of the same site, share one copy without rebuilding it. Certification never trusts the surrogate
(:mod:`uavplan.fleet.collision`): distances come from FCL on the original triangles; the grid only decides
inside/outside far from the surface (where FCL's surface distance cannot tell).
"""

from __future__ import annotations

import hashlib
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import scipy.ndimage as ndi
import shapely
import trimesh
from numpy.typing import NDArray

from uavplan import kernels
from uavplan.io.atomic import atomic_write
from uavplan.obstacles import Obstacle

Array = NDArray[np.float64]
SURROGATE_ERROR_FACTOR = math.sqrt(3.0)  # voxel quantisation (sqrt(3)/2 pitch) + interpolation (sqrt(3)/2 pitch)


def cache_dir() -> Path:
    """Where surrogate grids are cached: $UAVPLAN_CACHE, else $XDG_CACHE_HOME/uavplan, else ~/.cache/uavplan."""
    env = os.environ.get("UAVPLAN_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "uavplan"


@dataclass(frozen=True, eq=False)
class MeshObstacle(Obstacle):
    """A triangle mesh (world ENU coordinates) with a conservative signed distance grid for the swarm.

    Parameters
    ----------
    name : str
    vertices : (V, 3) m; faces : (F, 3) vertex indices.
    pitch_m : grid spacing; band_m : how far from the mesh's box the grid extends.
    """

    name: str
    vertices: Array
    faces: NDArray[np.int64]
    pitch_m: float = 0.15
    band_m: float = 1.5
    cache: bool = True
    _grid: Array = field(init=False, repr=False)
    _origin: Array = field(init=False, repr=False)
    _mesh: trimesh.Trimesh = field(init=False, repr=False)
    build_time_s: float = field(init=False, default=0.0)
    from_cache: bool = field(init=False, default=False)
    _aabb: tuple[Array, Array] = field(init=False, repr=False)
    open_edges: int = field(init=False, default=0)
    """Edges used by one face only: 0 for a closed mesh; otherwise inside/outside is by winding number."""

    def __post_init__(self) -> None:
        import time

        t0 = time.perf_counter()
        mesh = trimesh.Trimesh(np.asarray(self.vertices, float), np.asarray(self.faces, np.int64), process=True)
        object.__setattr__(self, "_mesh", mesh)
        lo, hi = (np.array(b, float) for b in mesh.bounds)
        lo.setflags(write=False)
        hi.setflags(write=False)
        object.__setattr__(self, "_aabb", (lo, hi))
        object.__setattr__(self, "open_edges", open_edge_count(mesh))
        grid, origin, cached = self._build_grid(mesh)
        object.__setattr__(self, "_grid", grid)
        object.__setattr__(self, "_origin", origin)
        object.__setattr__(self, "from_cache", cached)
        object.__setattr__(self, "build_time_s", time.perf_counter() - t0)

    # ---- surrogate --------------------------------------------------------------------------------------------
    @property
    def content_hash(self) -> str:
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.vertices, np.float64).tobytes())
        h.update(np.ascontiguousarray(self.faces, np.int64).tobytes())
        h.update(repr((self.pitch_m, self.band_m, SURROGATE_ERROR_FACTOR, 1)).encode())
        if self.open_edges:
            h.update(b"winding-number")  # a closed mesh keeps the parity grid and its cache key
        return h.hexdigest()

    @property
    def inside_test(self) -> str:
        """How the grid tells inside from outside: 'parity' (closed mesh) or 'winding number' (open mesh)."""
        return "winding number" if self.open_edges else "parity"

    def __reduce__(self) -> tuple[Any, ...]:
        # a worker rebuilds the obstacle from its triangles: the grid comes from the on-disk cache, memory-mapped
        # read only, so every process of a run shares one copy of it in the page cache instead of a pickled one
        return MeshObstacle, (self.name, self.vertices, self.faces, self.pitch_m, self.band_m, self.cache)

    def _cache_paths(self) -> tuple[Path, Path]:
        folder = cache_dir() / "sdf"
        return folder / f"{self.content_hash}.grid.npy", folder / f"{self.content_hash}.origin.npy"

    def _build_grid(self, mesh: trimesh.Trimesh) -> tuple[Array, Array, bool]:
        grid_path, origin_path = self._cache_paths()
        if self.cache and grid_path.exists() and origin_path.exists():
            try:
                grid = np.load(grid_path, mmap_mode="r")
                origin = np.load(origin_path)
                if grid.ndim == 3 and grid.dtype == np.float32 and origin.shape == (3,):
                    return grid, origin, True
            except (OSError, ValueError):
                pass  # a damaged cache entry is rebuilt
        p = self.pitch_m
        lo, hi = mesh.bounds
        pad = int(math.ceil(self.band_m / p)) + 2
        origin = np.floor(lo / p) * p - pad * p  # centre of cell (0, 0, 0)
        nx, ny, nz = (int(n) for n in np.ceil((hi - origin) / p).astype(int) + pad + 1)
        shape = (nx, ny, nz)
        from .mission import limits

        if nx * ny * nz > limits.MAX_SURROGATE_CELLS:  # a mission file is refused earlier, at the default pitch
            from uavplan.errors import MissionError

            raise MissionError(f"obstacle {self.name!r} {limits.surrogate_text(nx * ny * nz, (hi - lo).tolist())}")
        if self.open_edges:
            occ = winding_occupancy(mesh.vertices, mesh.faces, origin, shape, p)
        else:
            occ = occupancy(mesh.vertices, mesh.faces, origin, shape, p)
        outside = ndi.distance_transform_edt(~occ) * p
        inside = ndi.distance_transform_edt(occ) * p
        sd = np.where(occ, -inside, outside) - SURROGATE_ERROR_FACTOR * p
        grid = sd.astype(np.float32)
        if self.cache:
            try:  # the origin first: a grid file is only ever read beside its origin (each written atomically)
                with atomic_write(origin_path, "wb") as fh:
                    np.save(fh, origin)
                with atomic_write(grid_path, "wb") as fh:
                    np.save(fh, grid)
            except OSError:
                pass  # a cache that cannot be written only costs the next run the build
        return grid, origin, False

    @property
    def scale_m(self) -> float:  # type: ignore[override]
        ext = self._mesh.extents
        return float(max(0.5 * min(ext[0], ext[1]), 0.1))

    @property
    def aabb_m(self) -> tuple[Array, Array]:
        return self._aabb  # the mesh's bounds, read-only (trimesh's cached bounds cost a hash of the mesh a call)

    @property
    def n_triangles(self) -> int:
        return int(len(self.faces))

    @property
    def mesh(self) -> trimesh.Trimesh:
        return self._mesh

    def distance_xyz(self, x: Array, y: Array, z: Array) -> Array:
        """Conservative signed distance (m): trilinear in the grid; outside the grid (which reaches band_m
        beyond the mesh's box) the lower bound band_m."""
        g = self._grid
        p = self.pitch_m
        x, y, z = np.asarray(x, float), np.asarray(y, float), np.asarray(z, float)
        lo, hi = self._origin, self._origin + (np.asarray(g.shape) - 1) * p
        # outside the grid: band_m plus the distance to the grid's box (L-inf), a lower bound of the distance
        excess = np.maximum.reduce([lo[0] - x, x - hi[0], lo[1] - y, y - hi[1], lo[2] - z, z - hi[2]])
        out = np.array(self.band_m + np.maximum(excess, 0.0), dtype=float)  # an array also for one point
        inside = excess <= 0.0
        if not inside.any():
            return out
        c = self._interpolate(x[inside], y[inside], z[inside])
        out[inside] = c
        return out

    def penetration_box_m(self, need_m: float) -> tuple[Array, Array]:
        """The surrogate grid's box (beyond it distances are at least band_m) when need_m < band_m: inside it the
        grid may report up to its error less than the true distance."""
        if need_m >= self.band_m:
            return super().penetration_box_m(need_m)
        lo = np.asarray(self._origin, float)
        return lo, lo + (np.asarray(self._grid.shape) - 1) * self.pitch_m

    def penetration_xyz(self, x: Array, y: Array, z: Array, need_m: float, *,
                        compiled: bool = False) -> tuple[Array, Array]:
        """Only points inside the grid can be within need_m (< band_m) of the mesh: interpolate those alone (with
        ``compiled``, in :func:`uavplan.kernels.grid_penetration`)."""
        if need_m >= self.band_m:
            return super().penetration_xyz(x, y, z, need_m, compiled=compiled)
        g, p = self._grid, self.pitch_m
        lo, hi = self._origin, self._origin + (np.asarray(g.shape) - 1) * p
        if compiled and kernels.AVAILABLE and x.ndim == 2:
            return kernels.grid_penetration(np.ascontiguousarray(x, dtype=np.float64),
                                            np.ascontiguousarray(y, dtype=np.float64),
                                            np.ascontiguousarray(z, dtype=np.float64), np.asarray(g),
                                            np.asarray(lo, np.float64), np.asarray(hi, np.float64), float(p),
                                            float(need_m), float(self.band_m))
        inside = (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]) & (z >= lo[2]) & (z <= hi[2])
        pen = np.zeros(np.shape(x))
        row_min = np.full(np.shape(x)[0], self.band_m)
        if inside.any():
            sd = self._interpolate(x[inside], y[inside], z[inside])
            pen[inside] = np.maximum(need_m - sd, 0.0)
            rows = np.nonzero(inside)[0]
            np.minimum.at(row_min, rows, sd)
        return pen, row_min

    def _interpolate(self, x: Array, y: Array, z: Array) -> Array:
        g, p = self._grid, self.pitch_m
        shape = np.asarray(g.shape) - 1
        fx, fy, fz = (x - self._origin[0]) / p, (y - self._origin[1]) / p, (z - self._origin[2]) / p
        i0 = np.clip(fx.astype(np.intp), 0, shape[0] - 1)
        j0 = np.clip(fy.astype(np.intp), 0, shape[1] - 1)
        k0 = np.clip(fz.astype(np.intp), 0, shape[2] - 1)
        tx, ty, tz = fx - i0, fy - j0, fz - k0
        c = np.zeros(np.shape(x))
        for di, wx in ((0, 1 - tx), (1, tx)):
            for dj, wy in ((0, 1 - ty), (1, ty)):
                c += wx * wy * ((1 - tz) * g[i0 + di, j0 + dj, k0] + tz * g[i0 + di, j0 + dj, k0 + 1])
        return c

    def occupied(self, points: Array) -> NDArray[np.bool_]:
        """Whether points (N, 3) lie inside the (filled) mesh according to the grid (exact beyond one cell
        of the surface; nearer the surface FCL's distance decides). Only points within the mesh's box can be."""
        lo, hi = self._aabb
        out = np.zeros(points.shape[0], bool)
        box = np.flatnonzero(np.all((points >= lo) & (points <= hi), axis=1))
        if box.size:
            q = points[box]
            out[box] = self.distance_xyz(q[:, 0], q[:, 1], q[:, 2]) < -SURROGATE_ERROR_FACTOR * self.pitch_m
        return out

    def cross_section(self, z_m: float, *, outer: bool = False) -> shapely.Geometry | None:
        lo, hi = self._mesh.bounds
        if not lo[2] < z_m < hi[2]:
            return None
        try:
            sec = self._mesh.section(plane_origin=[0.0, 0.0, z_m], plane_normal=[0.0, 0.0, 1.0])
            if sec is None:
                return None
            planar, to_3d = sec.to_2D()
            polys = [shapely.affinity.affine_transform(pg, [to_3d[0, 0], to_3d[0, 1], to_3d[1, 0], to_3d[1, 1],
                                                            to_3d[0, 3], to_3d[1, 3]])
                     for pg in planar.polygons_full]
        except Exception:  # noqa: BLE001 - a section is only a seeding aid; fall back to the hull
            polys = []
        if not polys:
            band = self._mesh.vertices[np.abs(self._mesh.vertices[:, 2] - z_m) < hi[2] - lo[2]]
            polys = [shapely.MultiPoint(band[:, :2]).convex_hull]
        geom = shapely.union_all(polys)
        return geom.buffer(1e-3) if outer else geom


def occupancy(vertices: Array, faces: NDArray[np.int64], origin: Array, shape: tuple[int, int, int],
              pitch_m: float) -> NDArray[np.bool_]:
    """Inside/outside of a closed triangle mesh at the cell centres origin + (i, j, k) pitch, by the parity of
    vertical ray crossings (one vectorised pass over all triangles and the columns under them)."""
    nx, ny, nz = shape
    tri = np.asarray(vertices, float)[np.asarray(faces)]  # (F, 3, 3)
    # an irrational sub-cell offset keeps rays off shared edges and vertices
    jx, jy = 1e-6 * math.sqrt(2.0), 1e-6 * math.sqrt(3.0)
    gx = (tri[..., 0] - origin[0]) / pitch_m - jx
    gy = (tri[..., 1] - origin[1]) / pitch_m - jy
    i0 = np.clip(np.ceil(gx.min(axis=1)), 0, nx).astype(np.int64)
    i1 = np.clip(np.floor(gx.max(axis=1)), -1, nx - 1).astype(np.int64)
    j0 = np.clip(np.ceil(gy.min(axis=1)), 0, ny).astype(np.int64)
    j1 = np.clip(np.floor(gy.max(axis=1)), -1, ny - 1).astype(np.int64)
    ci, cj = np.maximum(i1 - i0 + 1, 0), np.maximum(j1 - j0 + 1, 0)
    count = ci * cj
    delta = np.zeros((nx, ny, nz + 1), np.int32)
    total = int(count.sum())
    if total:
        tid = np.repeat(np.arange(len(tri)), count)
        start = np.repeat(np.cumsum(count) - count, count)
        local = np.arange(total) - start
        ii = i0[tid] + local // cj[tid]
        jj = j0[tid] + local % cj[tid]
        ax, ay = gx[tid, 0], gy[tid, 0]
        bx, by = gx[tid, 1], gy[tid, 1]
        cx, cy = gx[tid, 2], gy[tid, 2]
        den = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        with np.errstate(divide="ignore", invalid="ignore"):
            wb = ((ii - ax) * (cy - ay) - (jj - ay) * (cx - ax)) / den
            wc = ((bx - ax) * (jj - ay) - (by - ay) * (ii - ax)) / den
            wa = 1.0 - wb - wc
            hit = (den != 0) & (wa >= 0) & (wb >= 0) & (wc >= 0)  # nan (vertical triangle) compares False
        t_h = tid[hit]
        z = wa[hit] * tri[t_h, 0, 2] + wb[hit] * tri[t_h, 1, 2] + wc[hit] * tri[t_h, 2, 2]
        kz = np.clip(np.ceil((z - origin[2]) / pitch_m), 0, nz).astype(np.int64)
        np.add.at(delta, (ii[hit], jj[hit], kz), 1)
    return (np.cumsum(delta, axis=2)[..., :nz] % 2).astype(bool)


def open_edge_count(mesh: trimesh.Trimesh) -> int:
    """Edges of a (vertex-merged) mesh that belong to one face only: 0 when the mesh is closed."""
    from trimesh.grouping import group_rows

    return int(len(group_rows(mesh.edges_sorted, require_count=1)))


def winding_occupancy(vertices: Array, faces: NDArray[np.int64], origin: Array, shape: tuple[int, int, int],
                      pitch_m: float) -> NDArray[np.bool_]:
    """Inside/outside of any triangle soup at the cell centres origin + (i, j, k) pitch: |generalised winding
    number| > 1/2 (libigl's fast winding number; the sign follows the faces' orientation, either is accepted)."""
    import igl

    axes = [origin[k] + pitch_m * np.arange(shape[k]) for k in range(3)]
    q = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    w = igl.fast_winding_number(np.ascontiguousarray(vertices, np.float64), np.ascontiguousarray(faces, np.int64),
                                np.ascontiguousarray(q))
    return (np.abs(np.asarray(w)) > 0.5).reshape(shape)


def _build_one(args: tuple[str, Array, NDArray[np.int64], float, float]) -> str:
    name, v, f, pitch, band = args
    return MeshObstacle(name, v, f, pitch_m=pitch, band_m=band).content_hash


def build_meshes(items: list[tuple[str, Array, NDArray[np.int64]]], *, pitch_m: float = 0.15, band_m: float = 1.5,
                 workers: int = 1) -> list[MeshObstacle]:
    """MeshObstacles for (name, vertices, faces) items; with workers > 1 the surrogate grids are built in
    parallel processes into the on-disk cache first, then loaded from it."""
    if workers > 1 and len(items) > 1:
        from .executors.local import worker_pool

        with worker_pool(workers) as pool:
            list(pool.map(_build_one, [(n, v, f, pitch_m, band_m) for n, v, f in items]))
    return [MeshObstacle(n, v, f, pitch_m=pitch_m, band_m=band_m) for n, v, f in items]
