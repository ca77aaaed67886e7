"""The site frame: a local ENU frame (x east, y north, z up, m) anchored at a geodetic origin, and the NED frame
MAVLink and PX4 use (x north, y east, z down)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Origin:
    """Geodetic origin of the local ENU frame (WGS84 degrees, altitude above mean sea level in m)."""

    latitude_deg: float
    longitude_deg: float
    altitude_amsl_m: float



def enu_to_ned(p_enu: Array) -> Array:
    """(..., 3) ENU -> NED: (north, east, down) = (y, x, -z)."""
    p = np.asarray(p_enu, float)
    return np.stack([p[..., 1], p[..., 0], -p[..., 2]], axis=-1)


def yaw_enu_to_ned(yaw_enu_rad: Array) -> Array:
    """Yaw from +x_E towards +y_N (ENU) to heading from north towards east (NED), wrapped to (-pi, pi]."""
    y = math.pi / 2 - np.asarray(yaw_enu_rad, float)
    return np.mod(y + math.pi, 2 * math.pi) - math.pi
