"""Resource limits of a mission, checked before any work: a file beyond them is an input error of one line.

Each limit keeps a run within a few GB of memory and minutes of planning on one machine (measured figures in
``missions/README.md``, "Limits"). They are module constants so that a deployment may change them in one place.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

MAX_FILE_BYTES = 2**20
"""A mission file's size, bytes (1 MiB, some 10,000 primitives one per line; its parse with line numbers takes
some 15 s)."""
MAX_OBSTACLES = 2_000
"""Obstacles (primitives and meshes) in one mission; counted before the file is parsed with line numbers."""
MAX_MESH_FILE_BYTES = 256 * 2**20
"""A mesh file's size, bytes (256 MiB: 500,000 triangles as ASCII STL), checked before it is read."""
MAX_TRIANGLES_PER_MESH = 500_000
"""Triangles of one mesh obstacle (a larger model should be decimated, e.g. with Blender or meshlab)."""
MAX_TRIANGLES_PER_SITE = 1_000_000
"""Triangles of every mesh obstacle of the site together."""
MAX_SURROGATE_CELLS = 40_000_000
"""Cells of one mesh's signed-distance grid (pitch 0.15 m): about 1.5 GB while it is built."""
MAX_SWARM_EVALUATIONS = 1_000_000
"""planner.particles x planner.iterations: candidate evaluations per vehicle and attempt."""
MAX_COORDINATE_M = 1.0e5
"""|coordinate| of every ENU position in the file and of every mesh vertex once placed, m (100 km)."""

SURROGATE_PITCH_M = 0.15
"""Grid spacing of the mesh surrogates, m (:class:`uavplan.fleet.world.MeshObstacle`)."""
SURROGATE_BAND_M = 1.5
"""How far the surrogate grid reaches beyond a mesh's box, m."""


def surrogate_cells(lo: Sequence[float], hi: Sequence[float], pitch_m: float = SURROGATE_PITCH_M,
                    band_m: float = SURROGATE_BAND_M) -> int:
    """Cells of the signed-distance grid of a mesh whose box is [lo, hi] (m): the size
    :meth:`uavplan.fleet.world.MeshObstacle._build_grid` allocates."""
    pad = int(math.ceil(band_m / pitch_m)) + 2
    n = 1
    for a, b in zip(lo, hi, strict=True):
        origin = math.floor(a / pitch_m) * pitch_m - pad * pitch_m
        n *= int(math.ceil((b - origin) / pitch_m)) + pad + 1
    return n


def surrogate_text(cells: int, extent_m: Sequence[float]) -> str:
    """Why a mesh's surrogate grid is refused, with the fix for a model drawn in millimetres."""
    size = " x ".join(f"{e:.4g}" for e in extent_m)
    hint = (" (a model drawn in millimetres needs 'scale: 0.001'; else split it into smaller obstacles)"
            if max(extent_m) >= 100 else " (split it into smaller obstacles)")
    return (f"is {size} m: its distance grid at {SURROGATE_PITCH_M:g} m would have {cells:.3g} cells, more than "
            f"the limit of {MAX_SURROGATE_CELLS:.3g}{hint}")
