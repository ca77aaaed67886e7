"""Generate the bundled site's mesh obstacles (missions/meshes/), deterministically, with trimesh.

    python tools/make_site_meshes.py

Each mesh is in its own local frame (z up, base at z = 0); missions/site.yaml places them.
Formats vary on purpose (STL, OBJ, PLY, GLB) so that every loader path is exercised.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

OUT = Path(__file__).resolve().parent.parent / "missions" / "meshes"


def _refine(mesh: trimesh.Trimesh, max_edge_m: float = 1.5) -> trimesh.Trimesh:
    v, f = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=max_edge_m)
    return trimesh.Trimesh(v, f, process=True)


def _hull(points: np.ndarray) -> trimesh.Trimesh:
    return trimesh.convex.convex_hull(np.asarray(points, float))


def hangar() -> trimesh.Trimesh:
    """Quonset hangar: a half cylinder 18 m long, 7 m radius (7 m high)."""
    a = np.linspace(0.0, np.pi, 25)
    arc = np.column_stack([7.0 * np.cos(a), 7.0 * np.sin(a)])  # (y, z) profile
    pts = [(x, y, z) for x in (-9.0, 9.0) for y, z in arc]
    return _refine(_hull(np.asarray(pts)))


def tower() -> trimesh.Trimesh:
    """Office tower 8 x 8 x 24 m."""
    m = trimesh.creation.box((8.0, 8.0, 24.0))
    m.apply_translation((0, 0, 12.0))
    return _refine(m)


def warehouse() -> trimesh.Trimesh:
    """Warehouse 14 x 8 m, walls 6 m, pitched roof with its ridge along x at 9 m."""
    pts = [(x, y, z) for x in (-7.0, 7.0) for y in (-4.0, 4.0) for z in (0.0, 6.0)]
    pts += [(x, 0.0, 9.0) for x in (-7.0, 7.0)]
    return _refine(_hull(np.asarray(pts)))


def tree(seed: int) -> trimesh.Scene:
    """A tree as a scene of two watertight parts: trunk (cylinder) and crown (sphere)."""
    rng = np.random.default_rng(seed)
    height = 3.0 + rng.uniform(0, 1.5)
    crown_r = 2.0 + rng.uniform(0, 0.8)
    trunk = trimesh.creation.cylinder(radius=0.25, height=height, sections=16)
    trunk.apply_translation((0, 0, height / 2))
    crown = trimesh.creation.icosphere(subdivisions=3, radius=crown_r)
    crown.apply_translation((0, 0, height + 0.7 * crown_r))
    scene = trimesh.Scene()
    scene.add_geometry(trunk, node_name="trunk", geom_name="trunk")
    scene.add_geometry(crown, node_name="crown", geom_name="crown")
    return scene


def water_tower() -> trimesh.Trimesh:
    """Cylindrical tank on a column: 14 m tall."""
    col = trimesh.creation.cylinder(radius=0.8, height=10.0, sections=24)
    col.apply_translation((0, 0, 5.0))
    tank = trimesh.creation.cylinder(radius=3.0, height=4.0, sections=32)
    tank.apply_translation((0, 0, 12.0))
    both = trimesh.util.concatenate([col, tank])
    if not isinstance(both, trimesh.Trimesh):
        raise TypeError("concatenating two meshes gave no mesh")
    return _refine(both)


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    hangar().export(OUT / "hangar.stl")
    tower().export(OUT / "tower.obj")
    warehouse().export(OUT / "warehouse.ply")
    tree(1).export(OUT / "tree.glb")
    water_tower().export(OUT / "water_tower.stl")
    for p in sorted(OUT.iterdir()):
        print(p.name, p.stat().st_size, "bytes")


if __name__ == "__main__":
    main()
