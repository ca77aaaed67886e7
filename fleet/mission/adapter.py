"""The one adapter from mission-file sections to core objects: airframes, aging models, weightings, poses,
primitive obstacles, planner settings. Angles are degrees in the file and radians in the core."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

from uavplan.aging import AgingParameters, Environment
from uavplan.airframe import TABLE1, Airframe
from uavplan.errors import MissionError
from uavplan.geofence import ExclusionZone, Geofence
from uavplan.obstacles import Box, Obstacle, Sphere, VerticalCylinder
from uavplan.planner import PlannerSettings
from uavplan.problem import OBJECTIVES, ViolationWeights, Weighting
from uavplan.pso import DecompositionPSO, MaxIterations
from uavplan.resolution import Resolution

from ..meshes import MeshSource

if TYPE_CHECKING:
    from .model import Mission
    from .obstacles import ObstacleSpec
    from .settings import PlannerSpec
    from .site import EnvironmentSpec, ExclusionSpec, GeofenceSpec
    from .vehicles import PoseSpec, VehicleSpec

Pose = tuple[float, float, float, float]
DEFAULT_V_MAX_MPS = (2.0, 2.0, 2.0)
"""Per-axis speed limits of the built-in airframe (the paper's v_max), m/s."""


def airframe(m: Mission, name: str) -> Airframe:
    """The airframe called ``name`` ('table1' is :data:`uavplan.airframe.TABLE1`)."""
    spec = m.airframe_spec(name)
    return TABLE1 if spec is None else spec.core()


def v_max(m: Mission, name: str) -> tuple[float, float, float]:
    """Per-axis speed limits (x, y, z) of airframe ``name``, m/s."""
    spec = m.airframe_spec(name)
    return DEFAULT_V_MAX_MPS if spec is None else spec.v_max_mps


def aging_parameters(m: Mission, name: str, vehicle_id: str | None = None) -> AgingParameters:
    """Aging coefficients of airframe ``name``; with ``vehicle_id``, the battery coefficients of the chemistry
    of the pack it flies (``packs[].chemistry``), under any battery coefficient the airframe section sets."""
    spec = m.airframe_spec(name)
    pack = m.pack_spec(vehicle_id) if vehicle_id is not None else None
    base = AgingParameters() if pack is None else AgingParameters.for_chemistry(pack.chemistry)
    if spec is None:
        return base
    return replace(base, **{k: getattr(spec.aging, k) for k in spec.aging.model_fields_set})


def pack_record(m: Mission, vehicle_id: str) -> dict[str, object]:
    """The ledger record's pack fields of a vehicle (:class:`uavplan.fleet.ledger.Record`): its pack, chemistry,
    battery model, storage and the flight's air temperature."""
    v, pack = m.vehicle(vehicle_id), m.pack_spec(vehicle_id)
    out: dict[str, object] = {"pack": v.pack or "", "temperature_c": m.environment.temperature_c,
                              "start_soc": aging_parameters(m, v.airframe, vehicle_id).start_soc}
    if pack is not None:
        out.update(chemistry=pack.chemistry, battery_model=pack.battery_model, rest_soc=pack.storage_soc,
                   rest_temperature_c=pack.storage_temperature_c)
    return out


def environment(spec: EnvironmentSpec) -> Environment:
    """The aging model's :class:`uavplan.aging.Environment` (wind is not part of it)."""
    return Environment(spec.temperature_c, spec.relative_humidity_pct, spec.corrosivity)


def pose(p: PoseSpec) -> Pose:
    """(x, y, z) in m and yaw in rad, as the core's MissionProblem takes them."""
    x, y, z = p.position_m
    return (float(x), float(y), float(z), math.radians(p.yaw_deg))


def via_poses(v: VehicleSpec) -> tuple[Pose, ...]:
    """Via points (passed through, not stopped at) as (x, y, z) m and yaw rad each."""
    return tuple(pose(p) for p in v.via)


def yaw_turns(v: VehicleSpec) -> tuple[str, ...]:
    """Per leg (to each via point, then to the goal): how yaw turns (``uavplan.angles.YAW_TURNS``)."""
    return tuple(p.yaw_turn for p in (*v.via, v.goal))


def geofence(spec: GeofenceSpec) -> Geofence:
    """The core :class:`uavplan.geofence.Geofence` of ``site.geofence`` (polygon, floor, ceiling, zones)."""
    return Geofence(spec.polygon_enu_m, -math.inf if spec.floor_m is None else spec.floor_m,
                    math.inf if spec.ceiling_m is None else spec.ceiling_m,
                    tuple(exclusion(z) for z in spec.exclusions))


def exclusion(spec: ExclusionSpec) -> ExclusionZone:
    """The core :class:`uavplan.geofence.ExclusionZone` of one ``site.geofence.exclusions[k]``."""
    return ExclusionZone(spec.name, spec.polygon_enu_m, -math.inf if spec.z_min_m is None else spec.z_min_m,
                         math.inf if spec.z_max_m is None else spec.z_max_m)


def weighting(v: VehicleSpec) -> Weighting:
    """The core :class:`uavplan.Weighting` of a vehicle (preference normalised to sum 1)."""
    w = v.weighting
    return Weighting(preference=tuple(float(getattr(w.preference, k)) for k in OBJECTIVES), alpha=w.alpha,
                     beta=w.beta, omega=ViolationWeights(w.omega.model_dump()))


def primitive(o: ObstacleSpec) -> Obstacle:
    """The core primitive (:class:`uavplan.Box`, ``Sphere``, ``VerticalCylinder``) of a non-mesh obstacle."""
    if o.box is not None:
        return Box(o.name, o.box.center_m, o.box.size_m, math.radians(o.box.yaw_deg))
    if o.sphere is not None:
        return Sphere(o.name, o.sphere.center_m, o.sphere.radius_m)
    if o.cylinder is not None:
        c = o.cylinder
        lo = -math.inf if c.z_min_m is None else c.z_min_m
        hi = math.inf if c.z_max_m is None else c.z_max_m
        return VerticalCylinder(o.name, c.center_xy_m, c.radius_m, lo, hi)
    raise MissionError(f"obstacle {o.name!r} is a mesh, not a primitive: its triangles come from "
                       f"uavplan.fleet.meshes.load_mesh")


def primitives(m: Mission) -> tuple[Obstacle, ...]:
    """Core primitives of every non-mesh obstacle, in file order."""
    return tuple(primitive(o) for o in m.obstacles if o.mesh is None)


def planner_settings(spec: PlannerSpec, resolution: Resolution | None = None) -> PlannerSettings:
    return PlannerSettings(method=spec.method, time_law=spec.time_law, n_waypoints=spec.waypoints,
                           resolution=Resolution() if resolution is None else resolution, retime=spec.retime)


def algorithm(spec: PlannerSpec) -> DecompositionPSO:
    return DecompositionPSO(n_particles=spec.particles, n_subproblems=spec.subproblems)


def termination(spec: PlannerSpec) -> MaxIterations:
    return MaxIterations(spec.iterations)


def mesh_source(o: ObstacleSpec) -> MeshSource:
    """Where a mesh obstacle's triangles come from and how they are placed (for
    :func:`uavplan.fleet.meshes.load_mesh`)."""
    if o.mesh is None:
        raise MissionError(f"obstacle {o.name!r} is a {o.kind}, not a mesh")
    where = o._where
    return MeshSource(o.mesh.file, o.mesh.resolved_path, o.mesh.position_m, o.mesh.rpy_rad, o.mesh.scale,
                      obstacle=o.name, where=where)
