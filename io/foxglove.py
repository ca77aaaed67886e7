"""Foxglove messages as JSON (schemas ``foxglove.*`` in ``schemas/``): scene entities of core obstacles and
triangle meshes, planned paths, poses along a trajectory, frame transforms and geodetic fixes.

One root frame, ``map`` (ENU, z up); times are ``{"sec", "nsec"}`` from nanoseconds. Every field of a Foxglove
schema is required, so unused arrays are ``[]``.
"""

from __future__ import annotations

import base64
import math
from collections.abc import Iterable, Mapping, Sequence
from importlib import resources
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavplan.obstacles import Box, Obstacle, Sphere, VerticalCylinder

Array = NDArray[np.float64]
FRAME = "map"
MODEL_TRIANGLES = 20_000
"""A mesh with more triangles goes to the scene as a ModelPrimitive holding a binary STL (50 bytes a triangle,
base64 in JSON) instead of a triangle list (some 200 bytes a triangle as JSON points)."""
STL_MEDIA_TYPE = "model/stl"
_STL_TRIANGLE = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])
SCHEMAS = ("foxglove.PosesInFrame", "foxglove.FrameTransform", "foxglove.FrameTransforms", "foxglove.SceneUpdate",
           "foxglove.LocationFix")


@runtime_checkable
class TriangleMesh(Protocol):
    """Anything with a name and triangles in world coordinates (ENU, m): vertices (V, 3), faces (F, 3)."""

    name: str
    vertices: Array
    faces: NDArray[np.int64]


def schema(name: str) -> bytes:
    """The JSON Schema text of a Foxglove message type, as shipped with the package."""
    return resources.files("uavplan.io").joinpath("schemas", f"{name}.json").read_bytes()


def time_of(t_ns: int) -> dict[str, int]:
    return {"sec": int(t_ns // 1_000_000_000), "nsec": int(t_ns % 1_000_000_000)}


def quat_yaw(yaw_rad: float) -> dict[str, float]:
    """Quaternion of a rotation by ``yaw_rad`` about +z."""
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw_rad / 2), "w": math.cos(yaw_rad / 2)}


def pose(p: Sequence[float], yaw_rad: float = 0.0) -> dict[str, Any]:
    return {"position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}, "orientation": quat_yaw(yaw_rad)}


def color(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def _entity(eid: str, t_ns: int, **parts: list[dict[str, Any]]) -> dict[str, Any]:
    base: dict[str, Any] = {"timestamp": time_of(t_ns), "frame_id": FRAME, "id": eid,
                            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "metadata": [],
                            "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [],
                            "triangles": [], "texts": [], "models": []}
    base.update(parts)
    return base


def _points(p: Iterable[Sequence[float]]) -> list[dict[str, float]]:
    return [{"x": float(a), "y": float(b), "z": float(c)} for a, b, c in p]


def stl_bytes(vertices: Array, faces: NDArray[np.int64], name: str = "") -> bytes:
    """A binary STL of the triangles ``vertices[faces]`` (m, in the frame they are given in: ENU here)."""
    tri = np.asarray(vertices, np.float64)[np.asarray(faces)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    out = np.zeros(len(tri), _STL_TRIANGLE)
    out["normal"] = np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)
    out["vertices"] = tri
    header = f"uavplan {name}".encode()[:80].ljust(80, b" ")
    return header + np.uint32(len(tri)).tobytes() + out.tobytes()


def stl_triangles(data: bytes) -> Array:
    """The triangles (n, 3, 3) of a binary STL written by :func:`stl_bytes`."""
    (n,) = np.frombuffer(data, "<u4", 1, 80)
    return np.frombuffer(data, _STL_TRIANGLE, int(n), 84)["vertices"].astype(np.float64)


def model_triangles(model: dict[str, Any]) -> Array:
    """The triangles (n, 3, 3) of a scene's ModelPrimitive as :func:`scene_update` writes them (an STL in the
    scene's frame, identity pose and scale)."""
    if model.get("media_type") != STL_MEDIA_TYPE or not model.get("data"):
        return np.zeros((0, 3, 3))
    return stl_triangles(base64.b64decode(model["data"]))


def scene_update(obstacles: Sequence[Obstacle], paths: Mapping[str, Array], t_ns: int, *,
                 z_span_m: tuple[float, float] = (0.0, 10.0)) -> dict[str, Any]:
    """foxglove.SceneUpdate of obstacles (triangle meshes as triangle lists, or above MODEL_TRIANGLES as a
    ModelPrimitive with a binary STL, boxes, spheres, vertical cylinders
    clipped to ``z_span_m`` where unbounded) and planned paths (line strips, ENU positions (n, 3) by id)."""
    entities = []
    grey = color(0.6, 0.6, 0.65, 0.8)
    for o in obstacles:
        if isinstance(o, TriangleMesh) and len(o.faces) > MODEL_TRIANGLES:
            data = base64.b64encode(stl_bytes(o.vertices, o.faces, o.name)).decode("ascii")
            entities.append(_entity(o.name, t_ns, models=[{
                "pose": pose((0, 0, 0)), "scale": {"x": 1.0, "y": 1.0, "z": 1.0}, "color": grey,
                "override_color": True, "url": "", "media_type": STL_MEDIA_TYPE, "data": data}]))
        elif isinstance(o, TriangleMesh):
            tri = np.asarray(o.vertices)[np.asarray(o.faces)].reshape(-1, 3)
            entities.append(_entity(o.name, t_ns, triangles=[{"pose": pose((0, 0, 0)), "points": _points(tri),
                                                               "color": grey, "colors": [], "indices": []}]))
        elif isinstance(o, Box):
            entities.append(_entity(o.name, t_ns, cubes=[{"pose": pose(o.center_m, o.yaw_rad), "color": grey,
                                                          "size": dict(zip("xyz", o.size_m, strict=True))}]))
        elif isinstance(o, Sphere):
            d = 2 * o.radius_m
            entities.append(_entity(o.name, t_ns, spheres=[{"pose": pose(o.center_m), "color": grey,
                                                            "size": {"x": d, "y": d, "z": d}}]))
        elif isinstance(o, VerticalCylinder):
            z0 = o.z_min_m if math.isfinite(o.z_min_m) else z_span_m[0]
            z1 = o.z_max_m if math.isfinite(o.z_max_m) else z_span_m[1]
            d = 2 * o.radius_m
            entities.append(_entity(o.name, t_ns, cylinders=[{
                "pose": pose((*o.center_xy_m, 0.5 * (z0 + z1))), "size": {"x": d, "y": d, "z": z1 - z0},
                "bottom_scale": 1.0, "top_scale": 1.0, "color": grey}]))
    for vid, p in paths.items():
        entities.append(_entity(f"path/{vid}", t_ns, lines=[{
            "type": 0, "pose": pose((0, 0, 0)), "thickness": 0.08, "scale_invariant": False, "points": _points(p),
            "color": color(0.9, 0.2, 0.2), "colors": [], "indices": []}]))
    return {"deletions": [], "entities": entities}


def poses_in_frame(t_ns: int, positions: Array, yaw_rad: Array) -> dict[str, Any]:
    """foxglove.PosesInFrame: a trajectory as poses (ENU positions (n, 3), yaw (n,) rad)."""
    return {"timestamp": time_of(t_ns), "frame_id": FRAME,
            "poses": [pose(p, float(y)) for p, y in zip(positions, yaw_rad, strict=True)]}


def frame_transform(t_ns: int, child: str, position: Sequence[float], yaw_rad: float) -> dict[str, Any]:
    """foxglove.FrameTransform ``map`` -> ``child`` at ``position`` (ENU, m) rotated by ``yaw_rad``."""
    return {"timestamp": time_of(t_ns), "parent_frame_id": FRAME, "child_frame_id": child,
            "translation": dict(zip("xyz", map(float, position), strict=True)), "rotation": quat_yaw(yaw_rad)}


def frame_transforms(t_ns: int, children: Sequence[str], positions: Array, yaw_rad: Array) -> dict[str, Any]:
    """foxglove.FrameTransforms: ``map`` -> each child at the same instant (positions (n, 3) ENU m, yaw (n,) rad):
    one message for the whole fleet where a FrameTransform a vehicle would make n."""
    return {"transforms": [frame_transform(t_ns, c, p, float(y))
                           for c, p, y in zip(children, positions.tolist(), yaw_rad.tolist(), strict=True)]}


def location_fix(t_ns: int, lat_deg: float, lon_deg: float, alt_m: float, yaw_enu_rad: float,
                 velocity_enu_mps: ArrayLike) -> dict[str, Any]:
    """foxglove.LocationFix (WGS84 degrees, altitude m) with the heading clockwise from north."""
    return {"timestamp": time_of(t_ns), "frame_id": FRAME, "latitude": float(lat_deg), "longitude": float(lon_deg),
            "altitude": float(alt_m), "position_covariance": [0.0] * 9, "position_covariance_type": 0,
            "heading": float((math.pi / 2 - yaw_enu_rad) % (2 * math.pi)),
            "velocity": dict(zip("xyz", map(float, np.asarray(velocity_enu_mps, float)), strict=True)),
            "color": color(0.9, 0.2, 0.2), "metadata": []}
