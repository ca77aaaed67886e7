"""Field types of mission files: strict scalars with units in their names, and ranges taken from the core.

A field that sets a core parameter takes its range from that parameter's declared constraint
(:func:`uavplan._validation.constraints_of`), so the range is written once; the file format may only narrow it
(e.g. a safety radius the core allows to be 0 must be > 0 in a file), and a test walks every such field to check
that a valid file never yields a value the core rejects.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Any

from pydantic import BeforeValidator, ConfigDict, Field, Strict, WithJsonSchema

from uavplan._validation import Interval, constraints_of

from .errortext import NAME_PATTERN

CONFIG = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)

# Scalars are strict: a quoted "0.3" or a boolean where a number belongs is a mistake in a mission file, not
# something to coerce. Lists may still be given where tuples are declared (YAML has no tuples).
Finite = Annotated[float, Field(strict=True, allow_inf_nan=False)]
AngleDeg = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-360, le=360)]
Name = Annotated[str, Field(strict=True, pattern=NAME_PATTERN, max_length=64)]
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Coordinate = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-1e5, le=1e5)]
"""An ENU coordinate, m: finite and within 100 km of the site origin (``limits.MAX_COORDINATE_M``)."""
Vec3 = tuple[Coordinate, Coordinate, Coordinate]
Vec2 = tuple[Coordinate, Coordinate]
SpeedMps = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0.1, le=30)]
"""A speed limit, m/s, in [0.1, 30]: below 10 cm/s a flight of a few metres outlasts any battery; no quadrotor of
ours flies faster than 30 m/s."""
LengthM = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=1e-3, le=2e5)]
"""A size of an obstacle, m, in [1 mm, 200 km] (the site is at most 100 km either side of its origin)."""
ScaleFactor = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=1e-6, le=1e6)]
"""A mesh's scale factor, in [1e-6, 1e6] (a model drawn in micrometres to one drawn in megametres)."""
Weight = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1e6)]
"""A relative weight, in [0, 1e6]."""
Serial = Annotated[str, Field(strict=True, pattern=r"^[A-Za-z0-9][A-Za-z0-9._/-]*$", max_length=128)]

_LOWER, _UPPER = ("ge", "gt"), ("le", "lt")


def _tighter(core: dict[str, float], narrow: dict[str, float]) -> dict[str, float]:
    """The intersection of two ranges given as comparison keywords (ge/gt/le/lt)."""
    out: dict[str, float] = {}
    for keys, pick in ((_LOWER, max), (_UPPER, min)):
        found = [(v, k) for k in keys for src in (core, narrow) if (v := src.get(k)) is not None]
        if not found:
            continue
        best = pick(v for v, _ in found)
        strict = any(v == best and k in ("gt", "lt") for v, k in found)
        out[keys[1] if strict else keys[0]] = best
    return out


def field_range(owner: type, name: str, **narrow: float) -> dict[str, float | int]:
    """The comparison keywords of the core's constraint on ``owner``'s parameter ``name``, narrowed by ``narrow``."""
    constraint = constraints_of(owner)[name]
    if not isinstance(constraint, Interval):
        raise TypeError(f"{owner.__name__}.{name} is not a numeric range")
    # whole numbers as ints, as a person would write them (and the JSON Schema shows them)
    return {k: int(v) if float(v).is_integer() else v for k, v in _tighter(constraint.as_bounds(), narrow).items()}


CORE_PARAMETER = "x-core-parameter"
"""JSON Schema key naming the core parameter (``Owner.name``) a field's range comes from."""


def ranged(owner: type, name: str, default: Any = ..., **narrow: float) -> Any:
    """A field (default ``default``; ``...`` for required) whose range is the core's declared constraint of
    ``owner``'s parameter ``name``, narrowed by ``narrow`` (ge, gt, le, lt)."""
    return _field(default, field_range(owner, name, **narrow), f"{owner.__name__}.{name}")


def in_range(owner: type, name: str, interval: Interval, default: Any = ..., *, description: str | None = None
             ) -> Any:
    """A field (default ``default``) whose range is ``interval``, the declared range of ``owner``'s ``name``."""
    return _field(default, interval.as_bounds(), f"{owner.__name__}.{name}", description=description)


def _field(default: Any, bounds: dict[str, float | int], core: str, description: str | None = None) -> Any:
    return Field(default, description=description, json_schema_extra={CORE_PARAMETER: core},
                 **bounds)  # type: ignore[call-overload]


def _triple(value: Any) -> Any:
    """A single scale factor means the same factor on every axis."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return (value, value, value)
    return value


_SCALE_SCHEMA = {"anyOf": [{"type": "number", "minimum": 1e-6, "maximum": 1e6},
                           {"type": "array", "items": {"type": "number", "minimum": 1e-6, "maximum": 1e6},
                            "minItems": 3, "maxItems": 3}]}
Scale = Annotated[tuple[ScaleFactor, ScaleFactor, ScaleFactor], BeforeValidator(_triple),
                  WithJsonSchema(_SCALE_SCHEMA)]


def fmt(values: Sequence[float]) -> str:
    """(1, 2.5, 3) as written in messages."""
    return "(" + ", ".join(f"{v:g}" for v in values) + ")"
