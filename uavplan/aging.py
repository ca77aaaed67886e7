"""Aging (f5, eq. 9) behind a pluggable interface; the placeholder here is load-weighted exposure time."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._validation import Interval, check_params
from .airframe import Airframe

Array = NDArray[np.float64]


class AgingModel(ABC):
    """f5: fraction of the airframe's life one trajectory uses (dimensionless), per candidate."""

    name: str

    @abstractmethod
    def life_fraction(self, rotor_thrusts_n: Array, dt_weights_s: Array, airframe: Airframe) -> Array:
        """rotor_thrusts_n (4, B, M) thrust histories of the four rotors on the sample grid; dt_weights_s
        (B, M) quadrature weights in s (each row sums to t_f). Returns (B,) life fractions."""

    def settings(self) -> dict[str, Any]:
        return {"name": self.name}


@dataclass(frozen=True)
class ExposureAging(AgingModel):
    """Placeholder: life used = integral of (rotor shaft power / hover power) dt / rated life.

    At hover this is t_f / rated_life_s; aggressive flight ages faster in proportion to the power it draws.
    The aging issue replaces it with a physical model.

    Parameters
    ----------
    rated_life_s : float, default 1.8e6 (500 h of hover)
    """

    rated_life_s: float = 1.8e6
    name: str = "exposure"

    def __post_init__(self) -> None:
        check_params("ExposureAging", {"rated_life_s": self.rated_life_s},
                     {"rated_life_s": Interval(float, 0.0, None, closed="neither")})

    def life_fraction(self, rotor_thrusts_n: Array, dt_weights_s: Array, airframe: Airframe) -> Array:
        # shaft power tau w = (d / b) f sqrt(f / b), so P / P_hover = (f / f_hover)^1.5 per rotor
        rel = np.maximum(rotor_thrusts_n, 0.0) / airframe.hover_thrust_per_rotor_n
        load = 0.25 * np.sum(rel * np.sqrt(rel), axis=0)
        return np.sum(load * dt_weights_s, axis=-1) / self.rated_life_s

    def settings(self) -> dict[str, Any]:
        return {"name": self.name, "rated_life_s": self.rated_life_s}
