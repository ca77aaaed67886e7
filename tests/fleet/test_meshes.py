"""Mesh obstacles: every format gives the same triangles, placed by scale, then rpy, then translation."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from uavplan.fleet.meshes import MeshSource, load_mesh, rpy_matrix
from uavplan.fleet.mission import MissionFileError, ObstacleSpec, adapter, load_mission

CUBE = Path(__file__).parent / "data" / "meshes" / "cube.obj"


def obstacle(folder: Path, **mesh: Any) -> ObstacleSpec:
    return ObstacleSpec.model_validate({"name": "thing", "mesh": mesh}, context={"base_dir": folder})


def _area(v: np.ndarray, f: np.ndarray) -> float:
    return float(0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1).sum())


def test_rpy_matrix_is_extrinsic_xyz() -> None:
    angles = np.radians([10.0, -25.0, 140.0])
    # scipy's lower-case "xyz": rotate about the fixed x, then y, then z, i.e. Rz Ry Rx
    np.testing.assert_allclose(rpy_matrix(*angles), Rotation.from_euler("xyz", angles).as_matrix(), atol=1e-15)


def test_scale_then_rotate_then_translate() -> None:
    spec = obstacle(CUBE.parent, file="cube.obj", scale=[8, 12, 6], rpy_deg=[10, 20, 30], position_m=[10, 5, -1])
    v, f = load_mesh(adapter.mesh_source(spec))
    raw = trimesh.load_mesh(CUBE, process=False)
    want = Rotation.from_euler("xyz", [10, 20, 30], degrees=True).apply(raw.vertices * [8, 12, 6]) + [10, 5, -1]
    np.testing.assert_allclose(v, want, atol=1e-12)  # vertex order is the file's
    np.testing.assert_array_equal(f, raw.faces)
    assert _area(v, f) == pytest.approx(2 * (8 * 12 + 12 * 6 + 6 * 8), rel=1e-12)  # rotation keeps area
    assert v.dtype == np.float64 and f.dtype == np.int64 and v.shape == (8, 3) and f.shape == (12, 3)
    assert not v.flags.writeable and not f.flags.writeable


def test_uniform_scale() -> None:
    spec = obstacle(CUBE.parent, file="cube.obj", scale=2.5)
    assert spec.mesh is not None and spec.mesh.scale == (2.5, 2.5, 2.5)
    v, _ = load_mesh(adapter.mesh_source(spec))
    np.testing.assert_allclose(np.ptp(v, axis=0), [2.5, 2.5, 2.5])


@pytest.mark.parametrize("suffix", ["stl", "ply", "glb", "obj"])
def test_formats_agree(suffix: str, tmp_path: Path) -> None:
    box = trimesh.creation.box(extents=(2.0, 3.0, 4.0))
    box.export(tmp_path / f"box.{suffix}")
    spec = obstacle(tmp_path, file=f"box.{suffix}", position_m=[1, 2, 3])
    v, f = load_mesh(adapter.mesh_source(spec))
    assert len(f) == 12
    assert _area(v, f) == pytest.approx(2 * (2 * 3 + 3 * 4 + 4 * 2), rel=1e-6)  # float32 in STL / GLB
    np.testing.assert_allclose(v.min(axis=0), [0, 0.5, 1], atol=1e-6)
    np.testing.assert_allclose(v.max(axis=0), [2, 3.5, 5], atol=1e-6)


def test_scene_geometry_is_concatenated_with_node_transforms(tmp_path: Path) -> None:
    scene = trimesh.Scene()
    cube = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    scene.add_geometry(cube, node_name="a", geom_name="cube", transform=trimesh.transformations.translation_matrix(
        [10.0, 0.0, 0.0]))
    turn = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1])
    turn[:3, 3] = [0.0, 0.0, 5.0]
    scene.add_geometry(trimesh.creation.box(extents=(4.0, 1.0, 1.0)), node_name="b", geom_name="bar",
                       transform=turn)
    scene.export(tmp_path / "two.glb")
    spec = obstacle(tmp_path, file="two.glb")
    v, f = load_mesh(adapter.mesh_source(spec))
    assert len(f) == 24
    assert _area(v, f) == pytest.approx(6 * 1 + 2 * (4 + 4 + 1), rel=1e-6)
    np.testing.assert_allclose(v.min(axis=0), [-0.5, -2.0, -0.5], atol=1e-6)  # the bar turned to lie along y
    np.testing.assert_allclose(v.max(axis=0), [10.5, 2.0, 5.5], atol=1e-6)


def test_degenerate_faces_are_dropped_when_others_remain(tmp_path: Path) -> None:
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\n")
    spec = obstacle(tmp_path, file="m.obj")
    v, f = load_mesh(adapter.mesh_source(spec))
    np.testing.assert_array_equal(f, [[0, 1, 2]])


@pytest.mark.parametrize(("content", "message"), [
    (b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "contains no triangles (found only PointCloud)"),
    (b"v 1 1 1\nv 1 1 1\nv 1 1 1\nf 1 2 3\n", "is degenerate: all 1 faces collapse to one point (zero size)"),
    (b"v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "is degenerate: all 1 faces have zero area"),
    (b"v 0 0 0\nv inf 0 0\nv 0 1 0\nf 1 2 3\n", "has non-finite vertex coordinates (vertex 1:"),
    (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "cannot be read as a mesh (IndexError"),
])
def test_unusable_meshes(content: bytes, message: str, tmp_path: Path) -> None:
    (tmp_path / "m.obj").write_bytes(content)
    spec = obstacle(tmp_path, file="m.obj")
    with pytest.raises(MissionFileError, match="^" + re.escape(f"obstacle 'thing': mesh file m.obj {message}")):
        load_mesh(adapter.mesh_source(spec))


def test_garbage_stl_and_a_mesh_section_alone(tmp_path: Path) -> None:
    (tmp_path / "junk.stl").write_bytes(bytes(range(256)) * 3)
    spec = obstacle(tmp_path, file="junk.stl")
    assert spec.mesh is not None
    with pytest.raises(MissionFileError, match=r"^mesh file junk\.stl (contains no triangles|cannot be read)"):
        load_mesh(MeshSource(spec.mesh.file, spec.mesh.resolved_path))  # without the obstacle: the file only


def test_mesh_errors_of_a_loaded_mission_name_the_obstacle_line(tmp_path: Path) -> None:
    flat = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [2, 0, 0]], [[0, 1, 2]], process=False)
    (tmp_path / "flat.stl").write_bytes(trimesh.exchange.stl.export_stl(flat))
    (tmp_path / "m.yaml").write_text(
        "version: 1\nsite:\n  name: s\n  origin: {latitude_deg: 0, longitude_deg: 0, altitude_amsl_m: 0}\n"
        "  bounds: {min_enu_m: [0, 0, 0], max_enu_m: [9, 9, 9]}\n"
        "obstacles:\n  - {name: ok, sphere: {center_m: [5, 5, 5], radius_m: 1}}\n"
        "  - name: wall\n    mesh:\n      file: flat.stl\n"
        "vehicles: [{id: a, start: {position_m: [1, 1, 1]}, goal: {position_m: [2, 2, 2]}}]\n")
    with pytest.raises(MissionFileError, match=r"^.*m\.yaml:8: obstacles\[1\]: obstacle 'wall': mesh file flat\.stl is "
                                               r"degenerate: all 1 faces have zero area"):
        load_mission(tmp_path / "m.yaml")
