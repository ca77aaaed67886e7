"""Quadrotor airframe: mass, inertia and rotor constants of a '+' quadrotor, SI units, validated and frozen."""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from ._validation import Interval, check_params


@dataclass(frozen=True)
class Airframe:
    """A '+' quadrotor (rotor 1 on +x_B, 2 on +y_B, 3 on -x_B, 4 on -y_B; 1 and 3 spin so that their drag
    torque is +z_B). Defaults are the seed paper's Table 1 airframe.

    Parameters
    ----------
    mass_kg : float, default 0.65
    ixx_kg_m2, iyy_kg_m2, izz_kg_m2 : float, defaults 0.07582, 0.07582, 0.1457924
        Principal moments of inertia about the body axes.
    gravity_mps2 : float, default 9.806
    drag_coef_nms2 : float, default 7.5e-7
        Rotor drag (reaction) torque coefficient d: tau_i = d w_i^2, N m s^2.
    thrust_coef_ns2 : float, default 3.13e-5
        Rotor thrust coefficient b: f_i = b w_i^2, N s^2.
    arm_m : float, default 0.232
        Lever arm l from the centre of mass to each rotor axis.
    tau_max_nm : float, default 0.05
        Largest rotor drag torque the motor can hold; every rotor must stay in [0, tau_max_nm].
    name : str, default "table1"
    """

    mass_kg: float = 0.65
    ixx_kg_m2: float = 0.07582
    iyy_kg_m2: float = 0.07582
    izz_kg_m2: float = 0.1457924
    gravity_mps2: float = 9.806
    drag_coef_nms2: float = 7.5e-7
    thrust_coef_ns2: float = 3.13e-5
    arm_m: float = 0.232
    tau_max_nm: float = 0.05
    name: str = field(default="table1", compare=False)

    _constraints: ClassVar[dict[str, Interval]] = {  # physical ranges of a multirotor, from a 10 g micro to a 1 t
        "mass_kg": Interval(float, 0.01, 1000.0),
        "ixx_kg_m2": Interval(float, 1e-7, 1e4),
        "iyy_kg_m2": Interval(float, 1e-7, 1e4),
        "izz_kg_m2": Interval(float, 1e-7, 1e4),
        "gravity_mps2": Interval(float, 0.1, 30.0),  # a small moon to Jupiter
        "drag_coef_nms2": Interval(float, 1e-13, 1e-1),
        "thrust_coef_ns2": Interval(float, 1e-11, 10.0),
        "arm_m": Interval(float, 0.01, 10.0),
        "tau_max_nm": Interval(float, 1e-7, 1e4),
    }

    def __post_init__(self) -> None:
        check_params("Airframe", {k: getattr(self, k) for k in self._constraints}, self._constraints)
        for k in self._constraints:  # store plain floats so that equality and hashing are exact
            object.__setattr__(self, k, float(getattr(self, k)))
        self.check_hover()

    # ---- derived quantities -------------------------------------------------------------------------------
    @property
    def inertia_kg_m2(self) -> NDArray[np.float64]:
        """Diagonal of the inertia tensor, (3,)."""
        return np.array([self.ixx_kg_m2, self.iyy_kg_m2, self.izz_kg_m2])

    @property
    def torque_ratio_m(self) -> float:
        """k = d / b: rotor drag torque per newton of rotor thrust, m."""
        return self.drag_coef_nms2 / self.thrust_coef_ns2

    @property
    def weight_n(self) -> float:
        return self.mass_kg * self.gravity_mps2

    @property
    def hover_thrust_per_rotor_n(self) -> float:
        return self.weight_n / 4.0

    @property
    def hover_torque_nm(self) -> float:
        """Rotor drag torque at hover, N m (0.03818 for Table 1: 76.4 % of tau_max)."""
        return self.hover_thrust_per_rotor_n * self.torque_ratio_m

    @property
    def hover_speed_rad_s(self) -> float:
        return math.sqrt(self.hover_thrust_per_rotor_n / self.thrust_coef_ns2)

    @property
    def max_rotor_thrust_n(self) -> float:
        """Rotor thrust at tau_max, N."""
        return self.tau_max_nm / self.torque_ratio_m

    @property
    def thrust_to_weight(self) -> float:
        return 4.0 * self.max_rotor_thrust_n / self.weight_n

    @property
    def mixer(self) -> NDArray[np.float64]:
        """A with [T, Mx, My, Mz] = A f for rotor thrusts f, (4, 4)."""
        lv, k = self.arm_m, self.torque_ratio_m
        return np.array(
            [[1.0, 1.0, 1.0, 1.0], [0.0, lv, 0.0, -lv], [-lv, 0.0, lv, 0.0], [k, -k, k, -k]]
        )

    @functools.cached_property
    def mixer_inverse(self) -> NDArray[np.float64]:
        """A^-1: rotor thrusts from [T, Mx, My, Mz], (4, 4)."""
        return np.asarray(np.linalg.inv(self.mixer), dtype=np.float64)

    def check_hover(self) -> None:
        """Raise ParameterError if the airframe cannot hover within tau_max."""
        from .errors import ParameterError

        if self.hover_torque_nm >= self.tau_max_nm:
            raise ParameterError(
                f"airframe {self.name!r} cannot hover: hover rotor torque {self.hover_torque_nm:.4g} N m "
                f"reaches tau_max_nm {self.tau_max_nm:.4g} N m (thrust/weight {self.thrust_to_weight:.3f} <= 1)"
            )

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


TABLE1 = Airframe()
"""The seed paper's Table 1 airframe with tau_max = 0.05 N m."""
