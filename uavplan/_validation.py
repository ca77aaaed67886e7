"""Parameter ranges declared as data and rendered into errors (scikit-learn style)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from numbers import Integral, Real
from typing import Any

from .errors import ParameterError


@dataclass(frozen=True)
class Interval:
    """A closed/open numeric range: ``Interval(float, 0, None, closed="neither")`` is (0, inf)."""

    kind: type
    left: float | None
    right: float | None
    closed: str = "both"  # "both" | "left" | "right" | "neither"

    def __contains__(self, value: object) -> bool:
        if self.kind is int:
            if isinstance(value, bool) or not isinstance(value, Integral):
                return False
        elif isinstance(value, bool) or not isinstance(value, Real):
            return False
        v = float(value)  # type: ignore[arg-type]
        if not math.isfinite(v):  # no parameter of ours is meaningful at nan or +-inf
            return False
        if self.left is not None and (v < self.left or (v == self.left and self.closed in ("right", "neither"))):
            return False
        return not (self.right is not None
                    and (v > self.right or (v == self.right and self.closed in ("left", "neither"))))

    def as_bounds(self) -> dict[str, float]:
        """The range as comparison keywords (``ge``, ``gt``, ``le``, ``lt``), e.g. for a schema's field."""
        out: dict[str, float] = {}
        if self.left is not None:
            out["ge" if self.closed in ("both", "left") else "gt"] = self.left
        if self.right is not None:
            out["le" if self.closed in ("both", "right") else "lt"] = self.right
        return out

    def __str__(self) -> str:
        lo = "-inf" if self.left is None else repr(float(self.left)) if self.kind is float else str(self.left)
        hi = "inf" if self.right is None else repr(float(self.right)) if self.kind is float else str(self.right)
        lb = "[" if self.closed in ("both", "left") and self.left is not None else "("
        rb = "]" if self.closed in ("both", "right") and self.right is not None else ")"
        name = "an int" if self.kind is int else "a float"
        return f"{name} in the range {lb}{lo}, {hi}{rb}"


@dataclass(frozen=True)
class Options:
    """One of a fixed set of values."""

    values: tuple[Any, ...]

    def __contains__(self, value: object) -> bool:
        return value in self.values

    def __str__(self) -> str:
        return "one of " + ", ".join(repr(v) for v in self.values)


def constraints_of(owner: type) -> Mapping[str, Interval | Options]:
    """The parameter constraints a class declares as data (its ``_constraints`` class attribute): the one
    declaration that validation, mission schemas and their tests all read."""
    declared = getattr(owner, "_constraints", None)
    if not isinstance(declared, Mapping):
        raise TypeError(f"{owner.__name__} declares no parameter constraints")
    return declared


def check_params(owner: str, values: Mapping[str, Any], constraints: Mapping[str, Interval | Options]) -> None:
    """Raise ParameterError naming the first parameter of ``owner`` outside its declared constraint."""
    for name, constraint in constraints.items():
        value = values[name]
        if value not in constraint:
            raise ParameterError(
                f"The {name!r} parameter of {owner} must be {constraint}. Got {value!r} instead."
            )
