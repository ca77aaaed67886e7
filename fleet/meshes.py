"""Mesh obstacles: triangles read with trimesh (STL, OBJ, PLY, GLB/GLTF), checked, and placed in the ENU frame."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import trimesh
from numpy.typing import NDArray

from .errors import MissionFileError

# A face is degenerate when its area is below this fraction of the squared size of the mesh: far below any
# modelling resolution, yet well above the rounding of float64 cross products.
_DEGENERATE_AREA_REL = 1e-12


@dataclass(frozen=True)
class MeshSource:
    """Where a mesh obstacle's triangles come from and how they are placed (a mission file's ``mesh`` section).

    file: as written in the mission file; path: the file itself; scale applied first, then the rotation
    R = Rz(yaw) Ry(pitch) Rx(roll), then the translation position_m (ENU, m). obstacle and where name the
    obstacle and its place in the mission file ('file', line, 'obstacles[i]') for messages."""

    file: str
    path: Path
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy_rad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    obstacle: str | None = None
    where: tuple[str | None, int | None, str] | None = None


class MeshArrays(NamedTuple):
    """Triangles in world coordinates (ENU, m): vertices (V, 3) float64 and faces (F, 3) int64 indices."""

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]


def rpy_matrix(roll_rad: float, pitch_rad: float, yaw_rad: float) -> NDArray[np.float64]:
    """R = Rz(yaw) Ry(pitch) Rx(roll), (3, 3): roll about x first, then pitch about y, then yaw about z."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return rz @ ry @ rx


def _fail(src: MeshSource, what: str) -> MissionFileError:
    text = f"mesh file {src.file} {what}"
    if src.obstacle is None:
        return MissionFileError(text)
    text = f"obstacle {src.obstacle!r}: {text}"
    if src.where is None:
        return MissionFileError(text)
    source, line, path = src.where
    return MissionFileError(text, source=source, line=line, path=path)


def _triangles(fail: Callable[[str], MissionFileError], resolved_path: Path
               ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Every triangle geometry of the file, concatenated, with its scene transform applied."""
    try:
        scene = trimesh.load_scene(str(resolved_path), process=False)
    except Exception as exc:  # noqa: BLE001 - trimesh's parsers raise anything on a malformed file
        raise fail(f"cannot be read as a mesh ({type(exc).__name__}: {' '.join(str(exc).split())[:200]})"
                    ) from None
    verts: list[NDArray[np.float64]] = []
    faces: list[NDArray[np.int64]] = []
    offset, other = 0, set()
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        geom = scene.geometry.get(name)
        if not isinstance(geom, trimesh.Trimesh):
            other.add(type(geom).__name__)
            continue
        v = np.asarray(geom.vertices, dtype=np.float64).reshape(-1, 3)
        f = np.asarray(geom.faces, dtype=np.int64).reshape(-1, 3)
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise fail(f"has faces that refer to missing vertices (indices {f.min()}..{f.max()} for "
                              f"{len(v)} vertices)")
        finite = np.all(np.isfinite(v), axis=1)
        if not np.all(finite):
            bad = int(np.flatnonzero(~finite)[0])
            raise fail(f"has non-finite vertex coordinates (vertex {offset + bad}: {v[bad].tolist()})")
        t = np.asarray(transform, dtype=np.float64)
        with np.errstate(over="ignore", invalid="ignore"):  # checked once placed
            verts.append(v @ t[:3, :3].T + t[:3, 3])
        faces.append(f + offset)
        offset += len(v)
    if not faces or sum(len(f) for f in faces) == 0:
        extra = f" (found only {', '.join(sorted(other))})" if other else ""
        raise fail(f"contains no triangles{extra}")
    return np.concatenate(verts), np.concatenate(faces)


def _binary_stl_triangles(path: Path, nbytes: int) -> int | None:
    """The triangle count in a binary STL's header (when the file's size agrees with it), else None."""
    if path.suffix.lower() != ".stl" or nbytes < 84:
        return None
    try:
        with open(path, "rb") as fh:
            fh.seek(80)
            n = int.from_bytes(fh.read(4), "little")
    except OSError:
        return None
    return n if 84 + 50 * n == nbytes else None


def load_mesh(src: MeshSource) -> MeshArrays:
    """Read a mesh obstacle's triangles and place them: scale, then rotate by rpy, then translate.

    Parameters
    ----------
    src : the file and its placement (without an obstacle name, messages name the file only).

    Returns
    -------
    MeshArrays
        vertices (V, 3) float64 in m, ENU; faces (F, 3) int64, degenerate (zero-area) faces dropped. Scenes
        (GLB/GLTF) are flattened with each node's transform. Arrays are read-only.

    Raises
    ------
    MissionFileError
        Unreadable file, no triangles, non-finite vertices, a mesh of zero size or only degenerate faces; the
        message names the obstacle, the file and, for a loaded mission, the obstacle's line.
    """
    from .mission import limits

    def fail(what: str) -> MissionFileError:
        return _fail(src, what)

    try:
        nbytes = src.path.stat().st_size
    except OSError:
        nbytes = 0  # not there or unreadable: the reader says which
    if nbytes > limits.MAX_MESH_FILE_BYTES:
        raise fail(f"is {nbytes / 2**20:.1f} MiB, more than the limit of {limits.MAX_MESH_FILE_BYTES / 2**20:g} "
                   f"MiB: decimate the model")
    n = _binary_stl_triangles(src.path, nbytes)
    if n is not None and n > limits.MAX_TRIANGLES_PER_MESH:  # from its header, before reading it
        raise fail(f"has {n} triangles, more than the limit of {limits.MAX_TRIANGLES_PER_MESH} per mesh: "
                   f"decimate the model (e.g. Blender's Decimate modifier)")
    v, f = _triangles(fail, src.path)
    if len(f) > limits.MAX_TRIANGLES_PER_MESH:
        raise fail(f"has {len(f)} triangles, more than the limit of {limits.MAX_TRIANGLES_PER_MESH} per mesh: "
                   f"decimate the model (e.g. Blender's Decimate modifier)")
    with np.errstate(over="ignore", invalid="ignore"):
        v = (v * np.asarray(src.scale)) @ rpy_matrix(*src.rpy_rad).T + np.asarray(src.position_m)
    if not np.all(np.isfinite(v)):
        raise fail("has vertex coordinates that overflow once scaled and placed")
    far = float(np.max(np.abs(v[np.unique(f)])))
    if far > limits.MAX_COORDINATE_M:
        raise fail(f"has vertices {far:.3g} m from the origin once scaled and placed, more than the limit of "
                   f"{limits.MAX_COORDINATE_M:g} m: check its position_m and scale")
    used = v[np.unique(f)]
    size = float(np.max(np.ptp(used, axis=0)))
    if not size > 0:
        raise fail(f"is degenerate: all {len(f)} faces collapse to one point (zero size)")
    lo, hi = used.min(axis=0), used.max(axis=0)
    cells = limits.surrogate_cells(lo, hi)
    if cells > limits.MAX_SURROGATE_CELLS:
        raise fail(limits.surrogate_text(cells, (hi - lo).tolist()))
    area = 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    keep = area > _DEGENERATE_AREA_REL * size * size
    if not np.any(keep):
        raise fail(f"is degenerate: all {len(f)} faces have zero area (total area {area.sum():.3g} m^2)")
    vertices = np.ascontiguousarray(v, dtype=np.float64)
    faces = np.ascontiguousarray(f[keep], dtype=np.int64)
    vertices.flags.writeable = False
    faces.flags.writeable = False
    return MeshArrays(vertices, faces)


def watertight_warning(name: str, file: str, arrays: MeshArrays) -> str | None:
    """One line when a mesh is not closed (edges used by one face only, after merging coincident vertices):
    what was found and what the planner assumes instead; None for a closed mesh."""
    from .world import open_edge_count

    mesh = trimesh.Trimesh(np.asarray(arrays.vertices), np.asarray(arrays.faces), process=True)
    n = open_edge_count(mesh)
    if n == 0:
        return None
    return (f"obstacle {name!r}: mesh file {file} is not watertight ({n} open edges): its inside is taken where the "
            f"generalised winding number exceeds 1/2, i.e. the shell closed across its openings")
