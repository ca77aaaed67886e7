"""Headings as angles on the circle: wrapping, and the turn from one heading to another (rad)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError

Array = NDArray[np.float64]
YAW_TURNS = ("shorter", "counterclockwise", "clockwise")
"""How a leg turns from one pose's yaw to the next: the shorter way round (a half turn goes counter-clockwise),
or always counter-clockwise (yaw increasing, a left turn seen from above) or clockwise, by less than a full turn."""


def wrap_angle(a_rad: ArrayLike) -> Array:
    """Angles (rad) wrapped to (-pi, pi]: the same heading, as exported (a half turn is +pi)."""
    a = np.asarray(a_rad, float)
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def turn_angle(from_rad: float, to_rad: float, turn: str = "shorter") -> float:
    """The signed turn (rad) from heading ``from_rad`` to heading ``to_rad`` the way ``turn`` says (YAW_TURNS):
    in (-pi, pi] for "shorter", [0, 2 pi) counter-clockwise, (-2 pi, 0] clockwise."""
    d = float(wrap_angle(to_rad - from_rad))
    if turn == "counterclockwise":
        return d + 2.0 * np.pi if d < 0 else d
    if turn == "clockwise":
        return d - 2.0 * np.pi if d > 0 else d
    if turn != "shorter":
        raise ParameterError(f"turn must be one of {YAW_TURNS}, got {turn!r}")
    return d
