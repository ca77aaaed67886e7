"""The site section of a mission file: the ENU frame's geodetic origin, the flight volume, the geofence, and the
ambient conditions."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, Self

import shapely
from pydantic import BaseModel, Field, model_validator

from uavplan.aging import Environment

from .errortext import FieldErrors
from .fields import CONFIG, Finite, Name, Vec2, Vec3, fmt, ranged
from .yamlmap import Loc

# ---- site -----------------------------------------------------------------------------------------------------

class OriginSpec(BaseModel):
    """Geodetic origin of the site's local ENU frame (WGS 84)."""

    model_config = CONFIG
    latitude_deg: Finite = Field(ge=-90, le=90)
    """Latitude, degrees north, in [-90, 90]."""
    longitude_deg: Finite = Field(ge=-180, le=180)
    """Longitude, degrees east, in [-180, 180]."""
    altitude_amsl_m: Finite
    """Altitude of the frame origin above mean sea level, m."""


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


class GeofenceSpec(BaseModel):
    """A vertical prism the vehicles must start and end in: a simple polygon in the ENU x-y plane, m."""

    model_config = CONFIG
    polygon_enu_m: tuple[Vec2, ...] = Field(min_length=3)
    """Polygon vertices (east, north), m; at least 3, not self-intersecting; closing vertex optional."""
    floor_m: Finite | None = None
    """Lowest allowed altitude (ENU up), m; null: no floor beyond site.bounds."""
    ceiling_m: Finite | None = None
    """Highest allowed altitude (ENU up), m; above floor_m; null: no ceiling beyond site.bounds."""

    @model_validator(mode="after")
    def _valid(self) -> Self:
        errors: list[tuple[Loc, str]] = []
        poly = shapely.Polygon(self.polygon_enu_m)
        if not poly.is_valid:
            errors.append((("polygon_enu_m",), f"must be a simple polygon, got one that is not "
                                               f"({shapely.is_valid_reason(poly)})"))
        elif not poly.area > 0:
            errors.append((("polygon_enu_m",), "must enclose a positive area, got collinear vertices"))
        if self.floor_m is not None and self.ceiling_m is not None and not self.floor_m < self.ceiling_m:
            errors.append((("ceiling_m",), f"must be > floor_m ({self.floor_m:g} m), got {self.ceiling_m:g}"))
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
    """Optional fence for start and goal (and via) points."""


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
