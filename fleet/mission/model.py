"""The mission file's top level: format version, site, environment, airframes, obstacles, vehicles, settings."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Self

from pydantic import BaseModel, Field, PrivateAttr, field_validator, model_validator

from uavplan.errors import MissionError

from .fields import CONFIG, Int
from .identity import mission_hash, serial_of, system_ids
from .obstacles import ObstacleSpec
from .rules import check_mission
from .settings import DeconflictionSpec, OutputsSpec, PlannerSpec
from .site import EnvironmentSpec, SiteSpec
from .vehicles import BUILTIN_AIRFRAME, AirframeSpec, PackSpec, VehicleSpec, check_packs
from .yamlmap import YamlDocument, format_loc

if TYPE_CHECKING:
    from uavplan.fleet.meshes import MeshArrays

FORMAT_VERSION = 1


class Mission(BaseModel):
    """A mission file (format version 1): site, environment, airframes, obstacles, vehicles and settings.

    Positions are ENU metres in the site's local frame, angles degrees. Load files with
    :func:`uavplan.fleet.mission.load_mission`, which reports problems with their line;
    ``Mission.model_validate`` checks the same rules on a mapping. Core objects are built from it by
    :mod:`uavplan.fleet.mission.adapter`.
    """

    model_config = CONFIG
    version: Int = Field(json_schema_extra={"const": FORMAT_VERSION})
    """Format version; must be 1."""
    site: SiteSpec
    """The site and its local frame."""
    environment: EnvironmentSpec = EnvironmentSpec()
    """Ambient conditions."""
    airframes: tuple[AirframeSpec, ...] = ()
    """Airframes besides the built-in 'table1'."""
    obstacles: tuple[ObstacleSpec, ...] = ()
    """Static obstacles."""
    packs: tuple[PackSpec, ...] = ()
    """Battery packs with their own serials (chemistry, battery model, storage); optional."""
    vehicles: tuple[VehicleSpec, ...] = Field(min_length=1)
    """The vehicles, at least one."""
    planner: PlannerSpec = PlannerSpec()
    """Planner settings."""
    deconfliction: DeconflictionSpec = DeconflictionSpec()
    """Multi-vehicle deconfliction settings."""
    outputs: OutputsSpec = OutputsSpec()
    """Output settings."""

    _source_path: Path | None = PrivateAttr(default=None)
    _source_label: str | None = PrivateAttr(default=None)
    _source_text: str | None = PrivateAttr(default=None)
    _content_hash: str | None = PrivateAttr(default=None)
    _document: YamlDocument | None = PrivateAttr(default=None)
    _meshes: dict[str, MeshArrays] | None = PrivateAttr(default=None)

    def __eq__(self, other: object) -> bool:
        """Missions are equal when their contents are: where they were read from does not matter."""
        if not isinstance(other, Mission):
            return NotImplemented
        return self.__dict__ == other.__dict__

    @field_validator("version")
    @classmethod
    def _known_version(cls, v: int) -> int:
        if v != FORMAT_VERSION:
            raise ValueError(f"must be {FORMAT_VERSION} (the only mission format so far), got {v}")
        return v

    @model_validator(mode="after")
    def _packs(self) -> Self:
        check_packs(self.packs, self.vehicles)
        return self

    @model_validator(mode="after")
    def _consistent(self) -> Self:
        check_mission(site=self.site, airframes=self.airframes, vehicles=self.vehicles, obstacles=self.obstacles)
        return self

    # ---- lookups ------------------------------------------------------------------------------------------
    @property
    def airframe_names(self) -> tuple[str, ...]:
        return (BUILTIN_AIRFRAME, *(a.name for a in self.airframes))

    def airframe_spec(self, name: str) -> AirframeSpec | None:
        """The airframe section called ``name``; None for the built-in 'table1'."""
        if name == BUILTIN_AIRFRAME:
            return None
        for a in self.airframes:
            if a.name == name:
                return a
        raise MissionError(f"unknown airframe {name!r} (defined: {', '.join(self.airframe_names)})")

    def pack_spec(self, vehicle_id: str) -> PackSpec | None:
        """The ``packs`` entry of the pack this vehicle flies, or None."""
        serial = self.vehicle(vehicle_id).pack
        return next((p for p in self.packs if p.serial == serial), None)

    def vehicle(self, vehicle_id: str) -> VehicleSpec:
        for v in self.vehicles:
            if v.id == vehicle_id:
                return v
        raise MissionError(f"unknown vehicle {vehicle_id!r} (defined: {', '.join(v.id for v in self.vehicles)})")

    def system_ids(self) -> dict[str, int]:
        """Each vehicle's MAVLink system id (:func:`uavplan.fleet.mission.identity.system_ids`)."""
        return system_ids(self.vehicles)

    def identity(self, vehicle_id: str) -> str:
        """The ledger serial of this vehicle's airframe (:func:`uavplan.fleet.mission.identity.serial_of`)."""
        v = self.vehicle(vehicle_id)
        return serial_of(self.site.name, v, self.airframe_spec(v.airframe))

    def mesh_obstacles(self) -> tuple[ObstacleSpec, ...]:
        return tuple(o for o in self.obstacles if o.mesh is not None)

    @property
    def source_path(self) -> Path | None:
        """The file this mission was loaded from, or None."""
        return self._source_path

    @property
    def source_text(self) -> str | None:
        """The file's text as loaded, or None."""
        return self._source_text

    def location(self, *loc: int | str) -> str:
        """'file:line: path' of a value of the loaded file, e.g. ``location("vehicles", 2, "start")``."""
        path = format_loc(loc)
        if self._document is None or self._source_label is None:
            return path
        head = f"{self._source_label}:{self._document.line_of(loc)}:"
        return f"{head} {path}" if path else head

    def content_hash(self) -> str:
        """sha256 of the mission file's bytes and its meshes' (:func:`uavplan.fleet.mission.identity.mission_hash`);
        a mission not loaded from a file hashes its canonical JSON instead."""
        if self._content_hash is None:
            canonical = json.dumps(self.model_dump(mode="json"), sort_keys=True, separators=(",", ":")).encode()
            self._content_hash = mission_hash(canonical, self.obstacles)
        return self._content_hash
