"""Mission files: the schema (pydantic, frozen, units in names), rules across sections, loading with line
numbers, and the adapter to core objects. One module per job:

- ``fields``: strict scalar types; ranges taken from the core's declared constraints
- ``site``, ``vehicles``, ``obstacles``, ``settings``: the sections; ``model``: the top level (:class:`Mission`)
- ``rules``: rules across sections; ``identity``: content hash and ledger serials
- ``loading``: :func:`load_mission` and its one-line errors; ``errortext``, ``yamlmap``: how they are worded and
  located
- ``adapter``: core objects (airframes, aging models, weightings, poses, primitives, planner settings)
"""

from __future__ import annotations

from ..errors import MissionFileError
from .loading import load_mission, load_mission_bytes, mesh_warnings, mission_json_schema, mission_meshes, validate_file
from .model import FORMAT_VERSION, Mission
from .obstacles import BoxSpec, CylinderSpec, MeshSpec, ObstacleSpec, SphereSpec
from .settings import DeconflictionSpec, OutputsSpec, PlannerSpec, Ros2Spec, ZenohSpec
from .site import BoundsSpec, EnvironmentSpec, GeofenceSpec, OriginSpec, SiteSpec
from .vehicles import BUILTIN_AIRFRAME, AirframeSpec, PoseSpec, PreferenceSpec, VehicleSpec, WeightingSpec

__all__ = [
    "BUILTIN_AIRFRAME", "FORMAT_VERSION", "AirframeSpec", "BoundsSpec", "BoxSpec", "CylinderSpec",
    "DeconflictionSpec", "EnvironmentSpec", "GeofenceSpec", "MeshSpec", "Mission", "MissionFileError",
    "ObstacleSpec", "OriginSpec", "OutputsSpec", "PlannerSpec", "PoseSpec", "PreferenceSpec", "Ros2Spec", "SiteSpec",
    "SphereSpec", "VehicleSpec", "WeightingSpec", "ZenohSpec", "load_mission", "load_mission_bytes",
    "mission_json_schema", "mesh_warnings", "mission_meshes", "validate_file",
]
