"""Mission files: the YAML schema (pydantic, frozen, units in names), loading with line numbers, core conversions.

A mission names a site (local ENU frame, flight volume, geofence), airframes, obstacles and vehicles with their
start, goal and preferences, plus planner, deconfliction and output settings. ``load_mission`` reads a file and
raises one :class:`MissionFileError` whose message is a single ``file:line: field.path: what must hold, got
what`` line. Angles are degrees in the file and radians in the core objects the helpers build.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal, Self

import numpy as np
import shapely
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    Strict,
    ValidationError,
    ValidationInfo,
    WithJsonSchema,
    create_model,
    field_validator,
    model_validator,
)

from uavplan._validation import Interval
from uavplan.aging import AgingParameters, Environment
from uavplan.airframe import TABLE1, Airframe
from uavplan.errors import MissionError, ParameterError
from uavplan.geofence import ExclusionZone, Geofence
from uavplan.obstacles import Box, Obstacle, Sphere, VerticalCylinder
from uavplan.planner import PlannerSettings
from uavplan.problem import ViolationWeights, Weighting
from uavplan.pso import DecompositionPSO, MaxIterations

from .errortext import NAME_PATTERN, FieldErrors, describe, show
from .yamlmap import Loc, YamlDocument, YamlProblem, format_loc, parse_yaml

if TYPE_CHECKING:
    from .meshes import MeshArrays

FORMAT_VERSION = 1
MESH_SUFFIXES = (".stl", ".obj", ".ply", ".glb", ".gltf")
BUILTIN_AIRFRAME = "table1"

_CONFIG = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)

# Scalars are strict: a quoted "0.3" or a boolean where a number belongs is a mistake in a mission file, not
# something to coerce. Lists may still be given where tuples are declared (YAML has no tuples).
Finite = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Positive = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0)]
NonNegative = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0)]
AngleDeg = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-360, le=360)]
Name = Annotated[str, Field(strict=True, pattern=NAME_PATTERN, max_length=64)]
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Vec3 = tuple[Finite, Finite, Finite]
Vec2 = tuple[Finite, Finite]
SpeedMps = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=30)]
Serial = Annotated[str, Field(strict=True, pattern=r"^[A-Za-z0-9][A-Za-z0-9._/-]*$", max_length=128)]


def _triple(value: Any) -> Any:
    """A single scale factor means the same factor on every axis."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return (value, value, value)
    return value


_SCALE_SCHEMA = {"anyOf": [{"type": "number", "exclusiveMinimum": 0},
                           {"type": "array", "items": {"type": "number", "exclusiveMinimum": 0},
                            "minItems": 3, "maxItems": 3}]}
Scale = Annotated[tuple[Positive, Positive, Positive], BeforeValidator(_triple), WithJsonSchema(_SCALE_SCHEMA)]


def _fmt(values: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:g}" for v in values) + ")"


# ---- the file's error -------------------------------------------------------------------------------------------

class MissionFileError(MissionError):
    """A mission file that cannot be read or does not follow the schema.

    The message is one line, ``file:line: field.path: what must hold, got what was found``, for the first
    problem by line; ``errors`` holds every problem found as (line, path, text), sorted by line.
    """

    def __init__(self, text: str, *, source: str | None = None, line: int | None = None, path: str = "",
                 errors: Sequence[tuple[int | None, str, str]] | None = None) -> None:
        self.source, self.line, self.path, self.text = source, line, path, text
        self.errors: list[tuple[int | None, str, str]] = list(errors) if errors else [(line, path, text)]
        super().__init__(self._render())

    def _render(self) -> str:
        where = ""
        if self.source is not None:
            where = f"{self.source}:{self.line}: " if self.line is not None else f"{self.source}: "
        msg = where + (f"{self.path}: " if self.path else "") + self.text
        if len(self.errors) > 1:
            n = len(self.errors) - 1
            msg += f" (and {n} more error{'s' if n > 1 else ''})"
        # one line, printable on any terminal
        return " ".join(msg.split()).encode("utf-8", "backslashreplace").decode("utf-8")


# ---- site -----------------------------------------------------------------------------------------------------

class OriginSpec(BaseModel):
    """Geodetic origin of the site's local ENU frame (WGS 84)."""

    model_config = _CONFIG
    latitude_deg: Finite = Field(ge=-90, le=90)
    """Latitude, degrees north, in [-90, 90]."""
    longitude_deg: Finite = Field(ge=-180, le=180)
    """Longitude, degrees east, in [-180, 180]."""
    altitude_amsl_m: Finite
    """Altitude of the frame origin above mean sea level, m."""


class BoundsSpec(BaseModel):
    """The flight volume: an axis-aligned box in the site's ENU frame, m."""

    model_config = _CONFIG
    min_enu_m: Vec3
    """Lower corner (east, north, up), m."""
    max_enu_m: Vec3
    """Upper corner (east, north, up), m; above min_enu_m on every axis."""

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        bad = [a for a, lo, hi in zip("xyz", self.min_enu_m, self.max_enu_m, strict=True) if not lo < hi]
        if bad:
            raise FieldErrors([(("max_enu_m",), f"must be above min_enu_m on every axis, got min_enu_m "
                                                f"{_fmt(self.min_enu_m)} and max_enu_m {_fmt(self.max_enu_m)} "
                                                f"(axis {', '.join(bad)})")])
        return self

    def contains(self, p: Sequence[float]) -> bool:
        return all(lo <= v <= hi for v, lo, hi in zip(p, self.min_enu_m, self.max_enu_m, strict=True))


def _polygon_errors(vertices: Sequence[Sequence[float]], loc: Loc) -> list[tuple[Loc, str]]:
    poly = shapely.Polygon(vertices)
    if not poly.is_valid:
        return [(loc, f"must be a simple polygon, got one that is not ({shapely.is_valid_reason(poly)})")]
    if not poly.area > 0:
        return [(loc, "must enclose a positive area, got collinear vertices")]
    return []


class ExclusionSpec(BaseModel):
    """A no-fly zone inside the fence: a vertical prism over a simple polygon, between two altitudes."""

    model_config = _CONFIG
    name: Name
    """Zone name, unique among the zones: ^[a-z][a-z0-9_-]*$."""
    polygon_enu_m: tuple[Vec2, ...] = Field(min_length=3)
    """Polygon vertices (east, north), m; at least 3, not self-intersecting; closing vertex optional."""
    z_min_m: Finite | None = None
    """Bottom of the zone (ENU up), m; null: unbounded below."""
    z_max_m: Finite | None = None
    """Top of the zone (ENU up), m; above z_min_m; null: unbounded above."""

    @model_validator(mode="after")
    def _valid(self) -> Self:
        errors = _polygon_errors(self.polygon_enu_m, ("polygon_enu_m",))
        if self.z_min_m is not None and self.z_max_m is not None and not self.z_min_m < self.z_max_m:
            errors.append((("z_max_m",), f"must be > z_min_m ({self.z_min_m:g} m), got {self.z_max_m:g}"))
        if errors:
            raise FieldErrors(errors)
        return self

    def to_core(self) -> ExclusionZone:
        lo = -math.inf if self.z_min_m is None else self.z_min_m
        hi = math.inf if self.z_max_m is None else self.z_max_m
        return ExclusionZone(self.name, self.polygon_enu_m, lo, hi)


class GeofenceSpec(BaseModel):
    """Where the vehicles may fly: a vertical prism over a simple polygon in the ENU x-y plane (m), between an
    optional floor and ceiling, minus optional exclusion zones. The planner keeps each vehicle's safety sphere
    inside it, like an obstacle's clearance."""

    model_config = _CONFIG
    polygon_enu_m: tuple[Vec2, ...] = Field(min_length=3)
    """Polygon vertices (east, north), m; at least 3, not self-intersecting; closing vertex optional."""
    floor_m: Finite | None = None
    """Lowest allowed altitude (ENU up), m; null: no floor beyond site.bounds."""
    ceiling_m: Finite | None = None
    """Highest allowed altitude (ENU up), m; above floor_m; null: no ceiling beyond site.bounds."""
    exclusions: tuple[ExclusionSpec, ...] = ()
    """No-fly zones inside the fence; names unique."""

    @model_validator(mode="after")
    def _valid(self) -> Self:
        errors = _polygon_errors(self.polygon_enu_m, ("polygon_enu_m",))
        if self.floor_m is not None and self.ceiling_m is not None and not self.floor_m < self.ceiling_m:
            errors.append((("ceiling_m",), f"must be > floor_m ({self.floor_m:g} m), got {self.ceiling_m:g}"))
        first: dict[str, int] = {}
        for i, z in enumerate(self.exclusions):
            if z.name in first:
                errors.append((("exclusions", i, "name"), f"duplicate exclusion zone name {z.name!r} (first used by "
                                                          f"exclusions[{first[z.name]}])"))
            first.setdefault(z.name, i)
        if errors:
            raise FieldErrors(errors)
        return self

    def to_core(self) -> Geofence:
        """The core :class:`uavplan.geofence.Geofence`."""
        return Geofence(self.polygon_enu_m, -math.inf if self.floor_m is None else self.floor_m,
                        math.inf if self.ceiling_m is None else self.ceiling_m,
                        tuple(z.to_core() for z in self.exclusions))

    @property
    def polygon(self) -> shapely.Polygon:
        """The fence as a shapely polygon (m)."""
        return shapely.Polygon(self.polygon_enu_m)

    def violation(self, p: Sequence[float]) -> str | None:
        """Why point p (x, y, z m) is outside the fence, or None if it is inside (boundary included)."""
        if not self.polygon.covers(shapely.Point(p[0], p[1])):
            return f"lies outside site.geofence.polygon_enu_m (x, y = {p[0]:g}, {p[1]:g} m)"
        if self.floor_m is not None and p[2] < self.floor_m:
            return f"lies below site.geofence.floor_m {self.floor_m:g} m (z = {p[2]:g} m)"
        if self.ceiling_m is not None and p[2] > self.ceiling_m:
            return f"lies above site.geofence.ceiling_m {self.ceiling_m:g} m (z = {p[2]:g} m)"
        for i, zone in enumerate(self.exclusions):
            if zone.to_core().distance_xyz(*(np.asarray([v], float) for v in p))[0] < 0:
                return f"lies inside site.geofence.exclusions[{i}] {zone.name!r}"
        return None


class SiteSpec(BaseModel):
    """Where the mission is flown: a name, the ENU frame's origin, the flight volume and an optional fence."""

    model_config = _CONFIG
    name: Name
    """Site name, lower case: ^[a-z][a-z0-9_-]*$."""
    origin: OriginSpec
    """Geodetic origin of the local ENU frame."""
    bounds: BoundsSpec
    """Flight volume, m."""
    geofence: GeofenceSpec | None = None
    """Optional fence for start and goal (and via) points."""


class EnvironmentSpec(BaseModel):
    """Ambient conditions for the energy and aging models."""

    model_config = _CONFIG
    temperature_c: Finite = Field(default=15.0, ge=-60, le=60)
    """Air temperature, degrees Celsius, in [-60, 60]."""
    relative_humidity_pct: Finite = Field(default=50.0, ge=0, le=100)
    """Relative humidity, %, in [0, 100]."""
    wind_mps: Finite = Field(default=0.0, ge=0, le=30)
    """Mean wind speed, m/s, in [0, 30]."""
    corrosivity: Literal["C1", "C2", "C3", "C4", "C5", "CX"] = "C2"
    """Atmospheric corrosivity category (ISO 9223): C1 very low ... C5 very high, CX extreme."""

    def to_core(self) -> Environment:
        """The core :class:`uavplan.aging.Environment` of the aging model."""
        return Environment(self.temperature_c, self.relative_humidity_pct, self.corrosivity)


def _aging_spec() -> type[BaseModel]:
    """The ``airframes[].aging`` section, declared once by :class:`uavplan.aging.AgingParameters` (defaults,
    ranges, units and sources)."""
    import dataclasses

    defs: dict[str, Any] = {}
    for f in dataclasses.fields(AgingParameters):
        rng: Interval = f.metadata["range"]
        bounds: dict[str, float] = {}
        if rng.left is not None:
            bounds["ge" if rng.closed in ("both", "left") else "gt"] = rng.left
        if rng.right is not None:
            bounds["le" if rng.closed in ("both", "right") else "lt"] = rng.right
        kind = Annotated[float, Field(strict=True, allow_inf_nan=False, **bounds)]  # type: ignore[call-overload]
        defs[f.name] = (kind, Field(default=f.default, description=f"{f.metadata['doc']}; {f.metadata['unit']}"))
    return create_model("AgingSpec", __config__=ConfigDict(extra="forbid", frozen=True),
                        __doc__="Coefficients of the aging model; every one defaults to the Table 1 airframe's.",
                        **defs)


if TYPE_CHECKING:
    AgingSpec = BaseModel
else:
    AgingSpec = _aging_spec()


# ---- airframes --------------------------------------------------------------------------------------------------

class AirframeSpec(BaseModel):
    """A named airframe; every parameter defaults to the Table 1 airframe ('+' quadrotor, SI units)."""

    model_config = _CONFIG
    name: Name
    """Airframe name, unique; 'table1' is built in and may not be redefined."""
    mass_kg: Positive = TABLE1.mass_kg
    """Mass, kg."""
    ixx_kg_m2: Positive = TABLE1.ixx_kg_m2
    """Moment of inertia about body x, kg m^2."""
    iyy_kg_m2: Positive = TABLE1.iyy_kg_m2
    """Moment of inertia about body y, kg m^2."""
    izz_kg_m2: Positive = TABLE1.izz_kg_m2
    """Moment of inertia about body z, kg m^2."""
    gravity_mps2: Positive = TABLE1.gravity_mps2
    """Gravitational acceleration, m/s^2."""
    drag_coef_nms2: Positive = TABLE1.drag_coef_nms2
    """Rotor drag torque coefficient d (tau = d w^2), N m s^2."""
    thrust_coef_ns2: Positive = TABLE1.thrust_coef_ns2
    """Rotor thrust coefficient b (f = b w^2), N s^2."""
    arm_m: Positive = TABLE1.arm_m
    """Arm length from the centre of mass to each rotor axis, m."""
    tau_max_nm: Positive = TABLE1.tau_max_nm
    """Largest rotor drag torque, N m."""
    v_max_mps: tuple[SpeedMps, SpeedMps, SpeedMps] = (2.0, 2.0, 2.0)
    """Per-axis speed limits (x, y, z), m/s, each in (0, 30]."""
    serial: Serial | None = None
    """Identity of the physical vehicle for the aging ledger, when one vehicle flies this airframe; optional."""
    aging: AgingSpec = AgingSpec()
    """Coefficients of the aging model (arm fatigue, bearings, battery, exposure, derating)."""

    def aging_parameters(self) -> AgingParameters:
        return AgingParameters(**self.aging.model_dump())

    @model_validator(mode="after")
    def _can_hover(self) -> Self:
        try:
            self.to_core()
        except ParameterError as exc:
            raise FieldErrors([(("tau_max_nm",), str(exc))]) from None
        return self

    def to_core(self) -> Airframe:
        """The core :class:`uavplan.Airframe` (raises ParameterError if it cannot hover)."""
        params = self.model_dump(exclude={"name", "v_max_mps", "serial", "aging"})
        return Airframe(**params, name=self.name)


# ---- vehicles ---------------------------------------------------------------------------------------------------

class PoseSpec(BaseModel):
    """A position in the site's ENU frame and a heading."""

    model_config = _CONFIG
    position_m: Vec3
    """Position (east, north, up), m."""
    yaw_deg: AngleDeg = 0.0
    """Heading, degrees counter-clockwise from east (ENU), in [-360, 360]; an angle on the circle (180 and -180
    are the same heading)."""
    yaw_turn: Literal["shorter", "counterclockwise", "clockwise"] = "shorter"
    """How the vehicle turns to this heading from the previous pose's (not on start): the shorter way (a half
    turn goes counter-clockwise), or always counter-clockwise (yaw increasing) or clockwise, by less than a
    full turn."""

    def pose_rad(self) -> tuple[float, float, float, float]:
        """(x, y, z) in m and yaw in rad, as the core's MissionProblem takes them."""
        x, y, z = self.position_m
        return (float(x), float(y), float(z), math.radians(self.yaw_deg))


class PreferenceSpec(BaseModel):
    """Relative weights of the five objectives (normalised to sum 1 by the core)."""

    model_config = _CONFIG
    length: NonNegative = 1.0
    """Weight of f1, path length."""
    harshness: NonNegative = 1.0
    """Weight of f2, integral of |jerk|."""
    time: NonNegative = 1.0
    """Weight of f3, flight time."""
    energy: NonNegative = 1.0
    """Weight of f4, rotor-torque energy."""
    aging: NonNegative = 1.0
    """Weight of f5, aging (arm fatigue, bearings, battery, exposure)."""

    @model_validator(mode="after")
    def _positive_sum(self) -> Self:
        total = sum(self.as_tuple())
        if not (0.0 < total < math.inf):
            raise FieldErrors([((), f"the five weights must have a positive, finite sum, got {total:g}")])
        return self

    def as_tuple(self) -> tuple[float, float, float, float, float]:
        """(length, harshness, time, energy, aging), the core's objective order."""
        return (self.length, self.harshness, self.time, self.energy, self.aging)


class OmegaSpec(BaseModel):
    """Weights of the mean constraint violations in <v_t> (eq. 17, extended), each >= 0."""

    model_config = _CONFIG
    obstacle: NonNegative = 1.0
    """Obstacle penetration."""
    velocity_x: NonNegative = 1.0
    """Speed limit, x."""
    velocity_y: NonNegative = 1.0
    """Speed limit, y."""
    velocity_z: NonNegative = 1.0
    """Speed limit, z."""
    torque: NonNegative = 1.0
    """Rotor torque outside [0, tau_max]."""
    bounds: NonNegative = 1.0
    """Leaving the flight volume."""
    boundary: NonNegative = 1.0
    """Start and goal boundary error."""
    separation: NonNegative = 1.0
    """Shortfall of separation from other vehicles' plans."""
    energy_budget: NonNegative = 1.0
    """Shaft energy above the vehicle's energy_budget_j."""
    geofence: NonNegative = 1.0
    """Safety sphere outside the geofence (polygon, floor, ceiling, exclusion zones)."""


class WeightingSpec(BaseModel):
    """A vehicle's preference: lambda, the policy coefficient alpha, the relaxation beta and omega."""

    model_config = _CONFIG
    preference: PreferenceSpec = PreferenceSpec()
    """lambda over the five objectives; missing keys default to 1."""
    alpha: Finite = Field(default=0.5, ge=0, le=1)
    """Policy coefficient of eq. 19, in [0, 1]."""
    beta: NonNegative = 100.0
    """Relaxation multiplier: z1 = f1 (1 + beta <v_t>), >= 0."""
    omega: OmegaSpec = OmegaSpec()
    """Violation weights."""

    def to_core(self) -> Weighting:
        """The core :class:`uavplan.Weighting` (preference normalised to sum 1)."""
        return Weighting(preference=self.preference.as_tuple(), alpha=self.alpha, beta=self.beta,
                         omega=ViolationWeights(**self.omega.model_dump()))


class VehicleSpec(BaseModel):
    """One vehicle's task: an airframe, start, optional via points, goal, limits and preferences."""

    model_config = _CONFIG
    id: Name
    """Vehicle id, unique: ^[a-z][a-z0-9_-]*$."""
    airframe: Name = BUILTIN_AIRFRAME
    """Name of a defined airframe; default the built-in 'table1'."""
    serial: Serial | None = None
    """Identity of this physical vehicle in the aging ledger; default the airframe's serial, else
    '<site>/<vehicle id>'."""
    start: PoseSpec
    """Take-off pose (hover)."""
    goal: PoseSpec
    """Final pose (hover)."""
    via: tuple[PoseSpec, ...] = ()
    """Via points, in order: the vehicle passes through each (position and heading) without stopping; optional."""
    safety_radius_m: Positive = Field(default=0.3, le=10)
    """Radius of the sphere around the vehicle that must stay clear of obstacles, m, in (0, 10]."""
    t_max_s: Positive | None = None
    """Longest allowed flight time, s; null: 4 x the straight-line time plus 5 s."""
    energy_budget_j: Positive | None = None
    """Largest allowed energy use, J; null: no budget."""
    fixed_altitude: Bool = False
    """Fly at the start altitude throughout (start, via and goal at one z)."""
    priority: Int = 0
    """Planning order: higher plans first."""
    weighting: WeightingSpec = WeightingSpec()
    """Preference used to select this vehicle's plan."""

    @model_validator(mode="after")
    def _level(self) -> Self:
        errors: list[tuple[Loc, str]] = []
        if self.start.yaw_turn != "shorter":  # the default may stand (a dumped mission writes it back)
            errors.append((("start", "yaw_turn"), f"the start has no turn to it: give yaw_turn on via points and "
                                                  f"the goal, got {self.start.yaw_turn!r} on start"))
        if not self.fixed_altitude:
            if errors:
                raise FieldErrors(errors)
            return self
        z0 = self.start.position_m[2]
        for loc, pose in [(("goal",), self.goal)] + [(("via", i), p) for i, p in enumerate(self.via)]:
            if pose.position_m[2] != z0:
                errors.append((loc + ("position_m",), f"fixed_altitude needs every point at the start altitude "
                                                      f"z = {z0:g} m, got z = {pose.position_m[2]:g} m"))
        if errors:
            raise FieldErrors(errors)
        return self

    def start_pose_rad(self) -> tuple[float, float, float, float]:
        """Start as (x, y, z) m and yaw rad."""
        return self.start.pose_rad()

    def goal_pose_rad(self) -> tuple[float, float, float, float]:
        """Goal as (x, y, z) m and yaw rad."""
        return self.goal.pose_rad()

    def yaw_turns(self) -> tuple[str, ...]:
        """Per leg (to each via point, then to the goal): how yaw turns (``uavplan.problem.YAW_TURNS``)."""
        return tuple(p.yaw_turn for p in (*self.via, self.goal))

    def via_poses_rad(self) -> tuple[tuple[float, float, float, float], ...]:
        """Via points (passed through, not stopped at) as (x, y, z) m and yaw rad each."""
        return tuple(p.pose_rad() for p in self.via)

    def weighting_core(self) -> Weighting:
        """The core :class:`uavplan.Weighting` of this vehicle."""
        return self.weighting.to_core()


# ---- obstacles --------------------------------------------------------------------------------------------------

class MeshSpec(BaseModel):
    """A triangle mesh from a file, scaled, then rotated (roll, pitch, yaw), then placed (ENU, m)."""

    model_config = _CONFIG
    file: Annotated[str, Field(strict=True, min_length=1)]
    """Mesh file (STL, OBJ, PLY, GLB or GLTF), relative to the mission file's folder; mesh units are m."""
    position_m: Vec3 = (0.0, 0.0, 0.0)
    """Translation applied last, m."""
    rpy_deg: tuple[AngleDeg, AngleDeg, AngleDeg] = (0.0, 0.0, 0.0)
    """Roll about x, pitch about y, yaw about z, degrees; R = Rz(yaw) Ry(pitch) Rx(roll)."""
    scale: Scale = (1.0, 1.0, 1.0)
    """Scale factor applied first: one number > 0 or [sx, sy, sz]."""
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

    model_config = _CONFIG
    center_m: Vec3
    """Centre (east, north, up), m."""
    size_m: tuple[Positive, Positive, Positive]
    """Full edge lengths along its own x, y, z, m, each > 0."""
    yaw_deg: AngleDeg = 0.0
    """Rotation about +z, degrees."""

    def to_core(self, name: str) -> Box:
        return Box(name, self.center_m, self.size_m, math.radians(self.yaw_deg))


class SphereSpec(BaseModel):
    """A sphere."""

    model_config = _CONFIG
    center_m: Vec3
    """Centre (east, north, up), m."""
    radius_m: Positive
    """Radius, m, > 0."""

    def to_core(self, name: str) -> Sphere:
        return Sphere(name, self.center_m, self.radius_m)


class CylinderSpec(BaseModel):
    """A vertical cylinder; without z limits it is infinite in z (the paper's 2-D obstacles)."""

    model_config = _CONFIG
    center_xy_m: Vec2
    """Axis position (east, north), m."""
    radius_m: Positive
    """Radius, m, > 0."""
    z_min_m: Finite | None = None
    """Bottom (ENU up), m; null: unbounded below."""
    z_max_m: Finite | None = None
    """Top (ENU up), m; above z_min_m; null: unbounded above."""

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if self.z_min_m is not None and self.z_max_m is not None and not self.z_min_m < self.z_max_m:
            raise FieldErrors([(("z_max_m",), f"must be > z_min_m ({self.z_min_m:g} m), got {self.z_max_m:g}")])
        return self

    def to_core(self, name: str) -> VerticalCylinder:
        lo = -math.inf if self.z_min_m is None else self.z_min_m
        hi = math.inf if self.z_max_m is None else self.z_max_m
        return VerticalCylinder(name, self.center_xy_m, self.radius_m, lo, hi)


_KINDS = ("mesh", "box", "sphere", "cylinder")


def _is_file(path: Path) -> bool:
    try:
        return path.is_file()
    except (OSError, ValueError):  # a name too long for the file system, an embedded NUL, ...
        return False


class ObstacleSpec(BaseModel):
    """A named static obstacle of exactly one kind: mesh, box, sphere or cylinder."""

    model_config = _CONFIG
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

    def to_core(self) -> Obstacle:
        """The core primitive (:class:`uavplan.Box`, ``Sphere``, ``VerticalCylinder``); angles in rad.

        Meshes are not primitives: build them from :func:`uavplan.fleet.meshes.load_mesh`."""
        if self.box is not None:
            return self.box.to_core(self.name)
        if self.sphere is not None:
            return self.sphere.to_core(self.name)
        if self.cylinder is not None:
            return self.cylinder.to_core(self.name)
        raise MissionError(f"obstacle {self.name!r} is a mesh, not a primitive: load it with "
                           f"uavplan.fleet.meshes.load_mesh and build a collision object from the triangles")


# ---- planner, deconfliction, outputs ----------------------------------------------------------------------------

class PlannerSpec(BaseModel):
    """Swarm size, budget and trajectory model of the per-vehicle planner."""

    model_config = _CONFIG
    particles: Int = Field(default=48, ge=2, le=100000)
    """Swarm size, in [2, 100000]."""
    iterations: Int = Field(default=100, ge=1, le=100000)
    """PSO iterations, in [1, 100000]."""
    subproblems: Int = Field(default=8, ge=1, le=1000)
    """Decomposition subproblems m-bar, in [1, 1000] and at most particles."""
    seed: Int = Field(default=0, ge=0)
    """Random seed, >= 0."""
    method: Literal["svr", "bspline"] = "svr"
    """Trajectory model: 'svr' (the paper) or 'bspline' (the earlier method)."""
    time_law: Literal["cruise", "linear"] = "cruise"
    """'cruise': hover to hover; 'linear': paper-faithful SVR in time."""
    waypoints: Int = Field(default=3, ge=1, le=50)
    """Intermediate waypoints N, in [1, 50]."""

    @model_validator(mode="after")
    def _fits(self) -> Self:
        if self.subproblems > self.particles:
            raise FieldErrors([(("subproblems",), f"must be <= particles ({self.particles}), "
                                                  f"got {self.subproblems}")])
        return self

    def settings(self) -> PlannerSettings:
        return PlannerSettings(method=self.method, time_law=self.time_law, n_waypoints=self.waypoints)

    def algorithm(self) -> DecompositionPSO:
        return DecompositionPSO(n_particles=self.particles, n_subproblems=self.subproblems)

    def termination(self) -> MaxIterations:
        return MaxIterations(self.iterations)


class DeconflictionSpec(BaseModel):
    """How plans of several vehicles are kept apart."""

    model_config = _CONFIG
    separation_margin_m: NonNegative = 0.5
    """Extra distance between two vehicles' safety spheres, m, >= 0."""
    max_rounds: Int = Field(default=3, ge=1, le=20)
    """Replanning rounds before giving up, in [1, 20]."""


Endpoint = Annotated[str, Field(strict=True, pattern=r"^[a-z][a-z0-9-]*/\S+$")]


class ZenohSpec(BaseModel):
    """Zenoh session for publishing plans and setpoints."""

    model_config = _CONFIG
    mode: Literal["peer", "client", "router"] = "peer"
    """Session mode."""
    connect: tuple[Endpoint, ...] = ()
    """Endpoints to connect to, e.g. 'tcp/192.168.1.10:7447'."""
    listen: tuple[Endpoint, ...] = ()
    """Endpoints to listen on, e.g. 'tcp/127.0.0.1:0'."""


class OutputsSpec(BaseModel):
    """Where results go."""

    model_config = _CONFIG
    dir: Annotated[str, Field(strict=True, min_length=1)] = "out"
    """Output folder, relative to the current directory at run time."""
    setpoint_rate_hz: Positive = Field(default=50.0, le=1000)
    """Rate of the published setpoints, Hz, in (0, 1000]."""
    zenoh: ZenohSpec | None = None
    """Optional Zenoh publishing."""


# ---- the mission ------------------------------------------------------------------------------------------------

class Mission(BaseModel):
    """A mission file (format version 1): site, environment, airframes, obstacles, vehicles and settings.

    Positions are ENU metres in the site's local frame, angles degrees. Load files with :func:`load_mission`,
    which reports problems with their line; ``Mission.model_validate`` checks the same rules on a mapping.
    """

    model_config = _CONFIG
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
    def _consistent(self) -> Self:
        errors: list[tuple[Loc, str]] = []

        def unique(section: str, key: str, values: list[str], what: str) -> None:
            first: dict[str, int] = {}
            for i, v in enumerate(values):
                if v in first:
                    errors.append(((section, i, key), f"duplicate {what} {v!r} (first used by "
                                                      f"{section}[{first[v]}])"))
                else:
                    first[v] = i

        names = [a.name for a in self.airframes]
        for i, n in enumerate(names):
            if n == BUILTIN_AIRFRAME:
                errors.append((("airframes", i, "name"), f"{BUILTIN_AIRFRAME!r} is the built-in Table 1 airframe "
                                                         f"and may not be redefined; choose another name"))
        unique("airframes", "name", names, "airframe name")
        unique("vehicles", "id", [v.id for v in self.vehicles], "vehicle id")
        unique("obstacles", "name", [o.name for o in self.obstacles], "obstacle name")

        known = [BUILTIN_AIRFRAME, *names]
        users: dict[str, list[int]] = {}
        for i, v in enumerate(self.vehicles):
            users.setdefault(v.airframe, []).append(i)
        for a in self.airframes:
            shared = [i for i in users.get(a.name, []) if self.vehicles[i].serial is None]
            if a.serial is not None and len(shared) > 1:
                ids = ", ".join(self.vehicles[i].id for i in shared)
                errors.append((("vehicles", shared[1], "serial"), f"airframe {a.name!r} has serial {a.serial!r}, "
                               f"which names one physical vehicle, but vehicles {ids} would all fly it: give each "
                               f"vehicle its own serial"))
        bounds, fence = self.site.bounds, self.site.geofence
        for i, v in enumerate(self.vehicles):
            if v.airframe not in known:
                errors.append((("vehicles", i, "airframe"), f"unknown airframe {v.airframe!r} (defined: "
                                                            f"{', '.join(known)})"))
            points: list[tuple[str, Loc, PoseSpec]] = [("start", ("start",), v.start), ("goal", ("goal",), v.goal)]
            points += [(f"via[{j}]", ("via", j), p) for j, p in enumerate(v.via)]
            for label, loc, pose in points:
                here: Loc = ("vehicles", i, *loc, "position_m")
                p = pose.position_m
                if not bounds.contains(p):
                    axes = [f"{a} in [{lo:g}, {hi:g}]" for a, x, lo, hi in
                            zip("xyz", p, bounds.min_enu_m, bounds.max_enu_m, strict=True) if not lo <= x <= hi]
                    errors.append((here, f"{label} {_fmt(p)} m lies outside site.bounds: must have "
                                         f"{' and '.join(axes)} m"))
                elif fence is not None:
                    why = fence.violation(p)
                    if why is not None:
                        errors.append((here, f"{label} {_fmt(p)} m {why}"))
        if not errors:
            unique("vehicles", "serial", [self.identity(v.id) for v in self.vehicles], "serial")
        if errors:
            raise FieldErrors(errors)
        return self

    # ---- lookups and conversions --------------------------------------------------------------------------
    @property
    def airframe_names(self) -> tuple[str, ...]:
        return (BUILTIN_AIRFRAME, *(a.name for a in self.airframes))

    def _airframe_spec(self, name: str) -> AirframeSpec | None:
        if name == BUILTIN_AIRFRAME:
            return None
        for a in self.airframes:
            if a.name == name:
                return a
        raise MissionError(f"unknown airframe {name!r} (defined: {', '.join(self.airframe_names)})")

    def airframe(self, name: str) -> Airframe:
        """The core :class:`uavplan.Airframe` called ``name`` ('table1' is :data:`uavplan.airframe.TABLE1`)."""
        spec = self._airframe_spec(name)
        return TABLE1 if spec is None else spec.to_core()

    def v_max(self, name: str) -> tuple[float, float, float]:
        """Per-axis speed limits (x, y, z) of airframe ``name``, m/s."""
        spec = self._airframe_spec(name)
        return (2.0, 2.0, 2.0) if spec is None else spec.v_max_mps

    def aging_parameters(self, name: str) -> AgingParameters:
        """Aging coefficients of airframe ``name``."""
        spec = self._airframe_spec(name)
        return AgingParameters() if spec is None else spec.aging_parameters()

    def identity(self, vehicle_id: str) -> str:
        """The serial that identifies this vehicle's airframe in the aging ledger: the vehicle's own, else its
        airframe's, else '<site>/<vehicle id>'."""
        v = self.vehicle(vehicle_id)
        if v.serial is not None:
            return v.serial
        spec = self._airframe_spec(v.airframe)
        if spec is not None and spec.serial is not None:
            return spec.serial
        return f"{self.site.name}/{v.id}"

    def vehicle(self, vehicle_id: str) -> VehicleSpec:
        for v in self.vehicles:
            if v.id == vehicle_id:
                return v
        raise MissionError(f"unknown vehicle {vehicle_id!r} (defined: {', '.join(v.id for v in self.vehicles)})")

    def primitive_obstacles(self) -> tuple[Obstacle, ...]:
        """Core primitives of every non-mesh obstacle, in file order."""
        return tuple(o.to_core() for o in self.obstacles if o.mesh is None)

    def mesh_obstacles(self) -> tuple[ObstacleSpec, ...]:
        return tuple(o for o in self.obstacles if o.mesh is not None)

    def meshes(self) -> dict[str, MeshArrays]:
        """Triangles of every mesh obstacle, by name, in world coordinates (read-only arrays).

        A loaded mission has read and checked them already; otherwise they are read now."""
        if self._meshes is None:
            from .meshes import load_mesh

            self._meshes = {o.name: load_mesh(o, o.mesh.resolved_path) for o in self.obstacles
                            if o.mesh is not None}
        return dict(self._meshes)

    def mesh_warnings(self) -> list[str]:
        """One line per mesh obstacle whose mesh is not watertight, saying what the planner assumes."""
        from .meshes import watertight_warning

        arrays = self.meshes()
        out = []
        for o in self.mesh_obstacles():
            assert o.mesh is not None
            text = watertight_warning(o.name, o.mesh.file, arrays[o.name])
            if text is not None:
                out.append(f"{o.where}: {text}" if o.where else text)
        return out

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
        """sha256 (hex) of the mission file's bytes and every referenced mesh file's bytes, in file order.

        Each part is framed by its length (and mesh parts by the obstacle name) so that no two different
        inputs concatenate alike. A mission not loaded from a file hashes its canonical JSON instead."""
        if self._content_hash is None:
            text = json.dumps(self.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
            self._content_hash = _hash(text.encode(), self)
        return self._content_hash


def _hash(main: bytes, mission: Mission) -> str:
    h = hashlib.sha256()
    h.update(b"uavplan-mission\0%d\0" % len(main))
    h.update(main)
    for o in mission.obstacles:
        if o.mesh is not None:
            data = o.mesh.resolved_path.read_bytes()
            h.update(b"\0mesh\0%s\0%d\0" % (o.name.encode(), len(data)))
            h.update(data)
    return h.hexdigest()


# ---- loading ----------------------------------------------------------------------------------------------------

def _read(label: str) -> tuple[Path, bytes, str]:
    path = Path(label)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise MissionFileError(f"mission file not found (looked for {os.path.abspath(path)})",
                               source=label) from None
    except IsADirectoryError:
        raise MissionFileError("is a folder, not a mission file", source=label) from None
    except OSError as exc:
        raise MissionFileError(f"cannot read the mission file: {exc.strerror or exc}", source=label) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise MissionFileError(f"not UTF-8 text: byte 0x{raw[exc.start]:02x} at offset {exc.start} cannot be "
                               f"decoded", source=label, line=line) from None
    return path, raw, text


def load_mission(path: str | os.PathLike[str]) -> Mission:
    """Read, parse and validate a mission file, meshes included.

    Parameters
    ----------
    path : the file; relative paths are taken from the current directory and mesh files from the mission
        file's folder. Messages name the file as given here.

    Raises
    ------
    MissionFileError
        For every problem (missing or unreadable file, YAML syntax, schema, semantics, unusable mesh), with
        a one-line ``file:line: field.path: ...`` message; all schema problems are in ``errors``.
    """
    label = os.fspath(path)
    file, raw, text = _read(label)
    try:
        doc = parse_yaml(text)
    except YamlProblem as exc:
        raise MissionFileError(exc.text, source=label, line=exc.line) from None
    if not isinstance(doc.data, dict):
        raise MissionFileError(f"the top level must be a mapping with the keys version, site, vehicles, got "
                               f"{show(doc.data)}", source=label, line=doc.line_of(())) from None
    try:
        mission = Mission.model_validate(doc.data, context={"base_dir": file.parent, "source": label})
    except ValidationError as exc:
        found: list[tuple[int, int, str, str]] = []
        errs = exc.errors(include_url=False)
        # pydantic also reports a length error on a sequence whose items failed (it counts the valid ones):
        # that is a consequence, not a problem of its own, so drop it when an item below it has an error
        errs = [e for e in errs if e["type"] not in ("too_short", "too_long") or not any(
            len(o["loc"]) > len(e["loc"]) and tuple(o["loc"][: len(e["loc"])]) == tuple(e["loc"]) for o in errs)]
        for n, err in enumerate(errs):
            for loc, msg in describe(err, Mission):
                line, exact = doc.locate(loc)
                # on one line, a problem with a value written there comes before a key missing below it
                found.append((line, n if exact else n + 1_000_000, format_loc(loc), msg))
        found.sort(key=lambda e: (e[0], e[1]))
        line, _, where, msg = found[0]
        raise MissionFileError(msg, source=label, line=line, path=where,
                               errors=[(ln, p, m) for ln, _, p, m in found]) from None
    except RecursionError:
        raise MissionFileError("nesting is too deep to validate", source=label) from None
    mission._source_path, mission._source_text, mission._source_label = file, text, label
    mission._document = doc
    for i, o in enumerate(mission.obstacles):
        o._where = (label, doc.line_of(("obstacles", i)), f"obstacles[{i}]")
    mission.meshes()  # read and check every mesh now, so that a loaded mission is a usable one
    mission._content_hash = _hash(raw, mission)
    return mission


def validate_file(path: str | os.PathLike[str]) -> Mission:
    """Check a mission file completely (schema, semantics, meshes); the same as :func:`load_mission`."""
    return load_mission(path)


# ---- CLI hooks --------------------------------------------------------------------------------------------------

def _count(n: int, what: str) -> str:
    return f"{n} {what}" + ("" if n == 1 else "s")


def validate_command(path: str) -> int:
    """``uavplan-fleet validate FILE``: print an OK line and return 0, or the one-line error on stderr and 2."""
    try:
        mission = validate_file(path)
    except MissionFileError as exc:
        print(exc, file=sys.stderr)
        return 2
    for note in mission.mesh_warnings():
        print(f"warning: {note}", file=sys.stderr)
    print(f"OK: {path}: site {mission.site.name!r}, {_count(len(mission.vehicles), 'vehicle')}, "
          f"{_count(len(mission.obstacles), 'obstacle')}")
    return 0


def mission_json_schema() -> dict[str, Any]:
    """JSON Schema (2020-12) of the mission file format."""
    schema = Mission.model_json_schema()
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": "uavplan mission file",
            **{k: v for k, v in schema.items() if k != "title"}}


def schema_command() -> int:
    """``uavplan-fleet schema``: print the mission file's JSON Schema and return 0."""
    print(json.dumps(mission_json_schema(), indent=2))
    return 0
