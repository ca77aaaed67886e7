"""The site section of a mission file: the ENU frame's geodetic origin, the flight volume, the geofence, and the
ambient conditions."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal, Self

import shapely
from pydantic import BaseModel, Field, model_validator

from uavplan.aging import Environment

from .errortext import FieldErrors
from .fields import CONFIG, Coordinate, Finite, Name, Vec2, Vec3, fmt, ranged
from .yamlmap import Loc

# ---- site -----------------------------------------------------------------------------------------------------

class OriginSpec(BaseModel):
    """Geodetic origin of the site's local ENU frame (WGS 84)."""

    model_config = CONFIG
    latitude_deg: Finite = Field(ge=-90, le=90)
    """Latitude, degrees north, in [-90, 90]."""
    longitude_deg: Finite = Field(ge=-180, le=180)
    """Longitude, degrees east, in [-180, 180]."""
    altitude_amsl_m: Finite = Field(ge=-1000, le=10000)
    """Altitude of the frame origin above mean sea level, m, in [-1000, 10000] (the Dead Sea to above Everest)."""


class BoundsSpec(BaseModel):
    """The flight volume: an axis-aligned box in the site's ENU frame, m."""

    model_config = CONFIG
    min_enu_m: Vec3
    """Lower corner (east, north, up), m."""
    max_enu_m: Vec3
    """Upper corner (east, north, up), m; above min_enu_m on every axis."""

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        bad = [a for a, lo, hi in zip("xyz", self.min_enu_m, self.max_enu_m, strict=True) if not lo < hi]
        if bad:
            raise FieldErrors([(("max_enu_m",), f"must be above min_enu_m on every axis, got min_enu_m "
                                                f"{fmt(self.min_enu_m)} and max_enu_m {fmt(self.max_enu_m)} "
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

    model_config = CONFIG
    name: Name
    """Zone name, unique among the zones: ^[a-z][a-z0-9_-]*$."""
    polygon_enu_m: tuple[Vec2, ...] = Field(min_length=3)
    """Polygon vertices (east, north), m; at least 3, not self-intersecting; closing vertex optional."""
    z_min_m: Coordinate | None = None
    """Bottom of the zone (ENU up), m; null: unbounded below."""
    z_max_m: Coordinate | None = None
    """Top of the zone (ENU up), m; above z_min_m; null: unbounded above."""

    @model_validator(mode="after")
    def _valid(self) -> Self:
        errors = _polygon_errors(self.polygon_enu_m, ("polygon_enu_m",))
        if self.z_min_m is not None and self.z_max_m is not None and not self.z_min_m < self.z_max_m:
            errors.append((("z_max_m",), f"must be > z_min_m ({self.z_min_m:g} m), got {self.z_max_m:g}"))
        if errors:
            raise FieldErrors(errors)
        return self

    def contains(self, p: Sequence[float]) -> bool:
        """Whether point p (x, y, z m) lies strictly inside the zone."""
        lo = -math.inf if self.z_min_m is None else self.z_min_m
        hi = math.inf if self.z_max_m is None else self.z_max_m
        return bool(shapely.Polygon(self.polygon_enu_m).contains(shapely.Point(p[0], p[1])) and lo < p[2] < hi)


class GeofenceSpec(BaseModel):
    """Where the vehicles may fly: a vertical prism over a simple polygon in the ENU x-y plane (m), between an
    optional floor and ceiling, minus optional exclusion zones. The planner keeps each vehicle's safety sphere
    inside it, like an obstacle's clearance."""

    model_config = CONFIG
    polygon_enu_m: tuple[Vec2, ...] = Field(min_length=3)
    """Polygon vertices (east, north), m; at least 3, not self-intersecting; closing vertex optional."""
    floor_m: Coordinate | None = None
    """Lowest allowed altitude (ENU up), m; null: no floor beyond site.bounds."""
    ceiling_m: Coordinate | None = None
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
            if zone.contains(p):
                return f"lies inside site.geofence.exclusions[{i}] {zone.name!r}"
        return None


class SiteSpec(BaseModel):
    """Where the mission is flown: a name, the ENU frame's origin, the flight volume and an optional fence."""

    model_config = CONFIG
    name: Name
    """Site name, lower case: ^[a-z][a-z0-9_-]*$."""
    origin: OriginSpec
    """Geodetic origin of the local ENU frame."""
    bounds: BoundsSpec
    """Flight volume, m."""
    geofence: GeofenceSpec | None = None
    """Optional fence (polygon, floor, ceiling, exclusion zones) the planner keeps every safety sphere in."""


class EnvironmentSpec(BaseModel):
    """Ambient conditions for the energy and aging models."""

    model_config = CONFIG
    temperature_c: Finite = ranged(Environment, "temperature_c", 15.0, le=60)
    """Air temperature, degrees Celsius, in [-60, 60] (the aging model's range, capped at 60 for flight)."""
    relative_humidity_pct: Finite = ranged(Environment, "relative_humidity_pct", 50.0)
    """Relative humidity, %, in [0, 100]."""
    wind_mps: Finite = Field(default=0.0, ge=0, le=30)
    """Mean wind speed, m/s, in [0, 30]."""
    corrosivity: Literal["C1", "C2", "C3", "C4", "C5", "CX"] = "C2"
    """Atmospheric corrosivity category (ISO 9223): C1 very low ... C5 very high, CX extreme."""
