"""Obstacles in a mission file: triangle meshes from files (posed and scaled) and primitives (box, sphere,
vertical cylinder)."""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Annotated, Self

from pydantic import BaseModel, Field, PrivateAttr, ValidationInfo, field_validator, model_validator

from .errortext import FieldErrors, show
from .fields import CONFIG, AngleDeg, Coordinate, LengthM, Name, Scale, Vec2, Vec3

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".glb", ".gltf")


class MeshSpec(BaseModel):
    """A triangle mesh from a file, scaled, then rotated (roll, pitch, yaw), then placed (ENU, m)."""

    model_config = CONFIG
    file: Annotated[str, Field(strict=True, min_length=1)]
    """Mesh file (STL, OBJ, PLY, GLB or GLTF), relative to the mission file's folder; mesh units are m."""
    position_m: Vec3 = (0.0, 0.0, 0.0)
    """Translation applied last, m."""
    rpy_deg: tuple[AngleDeg, AngleDeg, AngleDeg] = (0.0, 0.0, 0.0)
    """Roll about x, pitch about y, yaw about z, degrees; R = Rz(yaw) Ry(pitch) Rx(roll)."""
    scale: Scale = (1.0, 1.0, 1.0)
    """Scale factor applied first: one number or [sx, sy, sz], each in [1e-6, 1e6]."""
    _resolved_path: Path | None = PrivateAttr(default=None)

    @field_validator("file")
    @classmethod
    def _suffix(cls, v: str) -> str:
        if not v.lower().endswith(MESH_SUFFIXES):
            kinds = [s[1:].upper() for s in MESH_SUFFIXES]
            raise ValueError(f"must name an {', '.join(kinds[:-1])} or {kinds[-1]} file, got {show(v)}")
        return v

    @property
    def resolved_path(self) -> Path:
        """Absolute path of the mesh file (resolved against the mission file's folder when loaded)."""
        return self._resolved_path if self._resolved_path is not None else Path(os.path.abspath(self.file))

    @property
    def rpy_rad(self) -> tuple[float, float, float]:
        r, p, y = self.rpy_deg
        return (math.radians(r), math.radians(p), math.radians(y))


class BoxSpec(BaseModel):
    """A box: centre, full edge lengths and a yaw about +z."""

    model_config = CONFIG
    center_m: Vec3
    """Centre (east, north, up), m."""
    size_m: tuple[LengthM, LengthM, LengthM]
    """Full edge lengths along its own x, y, z, m, each in [0.001, 200000]."""
    yaw_deg: AngleDeg = 0.0
    """Rotation about +z, degrees."""


class SphereSpec(BaseModel):
    """A sphere."""

    model_config = CONFIG
    center_m: Vec3
    """Centre (east, north, up), m."""
    radius_m: LengthM
    """Radius, m, in [0.001, 200000]."""


class CylinderSpec(BaseModel):
    """A vertical cylinder; without z limits it is infinite in z (the paper's 2-D obstacles)."""

    model_config = CONFIG
    center_xy_m: Vec2
    """Axis position (east, north), m."""
    radius_m: LengthM
    """Radius, m, in [0.001, 200000]."""
    z_min_m: Coordinate | None = None
    """Bottom (ENU up), m; null: unbounded below."""
    z_max_m: Coordinate | None = None
    """Top (ENU up), m; above z_min_m; null: unbounded above."""

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if self.z_min_m is not None and self.z_max_m is not None and not self.z_min_m < self.z_max_m:
            raise FieldErrors([(("z_max_m",), f"must be > z_min_m ({self.z_min_m:g} m), got {self.z_max_m:g}")])
        return self


_KINDS = ("mesh", "box", "sphere", "cylinder")


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except (OSError, ValueError):  # a name too long for the file system, an embedded NUL, ...
        return False


def confined_file(folder: Path, name: str) -> Path | None:
    """The real path of the regular file ``name`` names inside ``folder``, or None when ``name`` is absolute,
    leaves ``folder`` (by ``..`` or a symbolic link, resolved) or names no regular file there."""
    try:
        if not name or "\0" in name or "\\" in name or Path(name).is_absolute():
            return None
        root = Path(os.path.realpath(folder))
        path = Path(os.path.realpath(root / name))
        if not path.is_relative_to(root) or not path.is_file():
            return None
        return path
    except (OSError, ValueError):
        return None


class ObstacleSpec(BaseModel):
    """A named static obstacle of exactly one kind: mesh, box, sphere or cylinder."""

    model_config = CONFIG
    name: Name
    """Obstacle name, unique: ^[a-z][a-z0-9_-]*$."""
    mesh: MeshSpec | None = None
    """A triangle mesh from a file."""
    box: BoxSpec | None = None
    """A yawed box."""
    sphere: SphereSpec | None = None
    """A sphere."""
    cylinder: CylinderSpec | None = None
    """A vertical cylinder."""
    _where: tuple[str | None, int | None, str] | None = PrivateAttr(default=None)

    @model_validator(mode="after")
    def _one_kind(self, info: ValidationInfo) -> Self:
        given = [k for k in _KINDS if getattr(self, k) is not None]
        if len(given) != 1:
            found = f"got {' and '.join(given)}" if given else "got none"
            raise FieldErrors([((), f"obstacle {self.name!r} needs exactly one of {', '.join(_KINDS)}, {found}")])
        if self.mesh is not None:
            ctx = info.context if isinstance(info.context, dict) else {}
            base = Path(ctx.get("base_dir", "."))
            source = ctx.get("source")
            if ctx.get("confine"):
                path = confined_file(base, self.mesh.file)
                if path is None:  # the same words for a missing file and a forbidden one: nothing leaks
                    raise FieldErrors([(("mesh", "file"), f"obstacle {self.name!r}: mesh file {self.mesh.file} is "
                                                          f"not a file in the service's missions folder (give a "
                                                          f"path relative to it, without leaving it)")])
            else:
                path = Path(os.path.abspath(base / self.mesh.file))
                if not _is_file(path):
                    rel = f"relative to {source}" if source else "relative to the current directory"
                    raise FieldErrors([(("mesh", "file"), f"obstacle {self.name!r}: mesh file {self.mesh.file} "
                                                          f"not found ({rel})")])
            self.mesh._resolved_path = path
        return self

    def __eq__(self, other: object) -> bool:
        """Equal contents; the line the obstacle was read from does not matter."""
        if not isinstance(other, ObstacleSpec):
            return NotImplemented
        return self.__dict__ == other.__dict__

    @property
    def kind(self) -> str:
        """'mesh', 'box', 'sphere' or 'cylinder'."""
        return next(k for k in _KINDS if getattr(self, k) is not None)

    @property
    def resolved_path(self) -> Path | None:
        """The mesh file's absolute path, or None for a primitive."""
        return None if self.mesh is None else self.mesh.resolved_path

    @property
    def where(self) -> str:
        """'file:line: obstacles[i]' where the obstacle was read, or '' for one not read from a file."""
        if self._where is None:
            return ""
        source, line, path = self._where
        head = f"{source}:{line}: " if source is not None and line is not None else ""
        return f"{head}{path}"
