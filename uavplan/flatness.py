"""Differential flatness of a quadrotor: flat outputs (x, y, z, yaw and derivatives up to snap) to thrust,
attitude, body rates, body torques and the four rotors' thrust, speed, drag torque and power.

Frames: world ENU (z up), body FLU; the attitude is R = [x_B y_B z_B] (columns in world coordinates).
Every function broadcasts over leading axes, so one call covers a time grid of a whole swarm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .airframe import Airframe

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FlatOutputs:
    """Flat outputs at sample instants, leading shape ``S`` (for example ``(n_samples,)`` or
    ``(n_particles, n_samples)``).

    Attributes
    ----------
    pos, vel, acc, jerk, snap : (*S, 3) arrays
        Position (m) and its first four time derivatives (m/s, m/s^2, m/s^3, m/s^4), ENU.
    yaw, yaw_rate, yaw_acc : (*S,) arrays
        Yaw psi (rad, from +x_E towards +y_E), its rate (rad/s) and acceleration (rad/s^2).
    yaw_jerk : (*S,) array
        Third derivative of yaw (rad/s^3); only used by the harshness objective.
    """

    pos: Array
    vel: Array
    acc: Array
    jerk: Array
    snap: Array
    yaw: Array
    yaw_rate: Array
    yaw_acc: Array
    yaw_jerk: Array

    @classmethod
    def hover(cls, position_m: tuple[float, float, float], yaw_rad: float = 0.0, n: int = 1) -> FlatOutputs:
        """n samples of a vehicle hovering at ``position_m`` with yaw ``yaw_rad``."""
        z3, z1 = np.zeros((n, 3)), np.zeros(n)
        return cls(np.tile(np.asarray(position_m, float), (n, 1)), z3, z3, z3, z3, np.full(n, float(yaw_rad)),
                   z1, z1, z1)


@dataclass(frozen=True)
class VehicleState:
    """What the flat outputs imply for the vehicle, leading shape ``S`` as in :class:`FlatOutputs`.

    Attributes
    ----------
    thrust_n : (*S,)           collective thrust T.
    rotation : (*S, 3, 3)      attitude R, body to world.
    body_rates_rad_s : (*S, 3) angular velocity (p, q, r) in the body frame.
    body_acc_rad_s2 : (*S, 3)  angular acceleration in the body frame.
    body_torques_nm : (*S, 3)  body torques M = J alpha + w x J w.
    rotor_thrusts_n : (*S, 4)  rotor thrusts f = A^-1 [T, M].
    rotor_torques_nm : (*S, 4) rotor drag torques tau = (d / b) f (eq. 8 inverted).
    rotor_speeds_rad_s : (*S, 4) w = sqrt(f / b) (0 where f < 0, which is a torque violation anyway).
    rotor_power_w : (*S, 4)    shaft power tau w.
    """

    thrust_n: Array
    rotation: Array
    body_rates_rad_s: Array
    body_acc_rad_s2: Array
    body_torques_nm: Array
    rotor_thrusts_n: Array
    rotor_torques_nm: Array
    rotor_speeds_rad_s: Array
    rotor_power_w: Array


V3 = tuple[Array, Array, Array]


def _dot(a: V3, b: V3) -> Array:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: V3, b: V3) -> V3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _axpy(*terms: tuple[Array | float, V3]) -> V3:
    """sum_k c_k v_k for scalar-field coefficients c_k and vectors v_k."""
    out: list[Array | float] = [0.0, 0.0, 0.0]
    for c, v in terms:
        for i in range(3):
            out[i] = out[i] + c * v[i]
    return (out[0], out[1], out[2])  # type: ignore[return-value]


@dataclass(frozen=True)
class StateComponents:
    """What :func:`state_components` returns: every vector as its components, each of shape S."""

    thrust_n: Array
    x_b: V3
    y_b: V3
    z_b: V3
    rates: V3
    alpha: V3
    torques: V3
    rotor_thrusts_n: tuple[Array, Array, Array, Array]


def state_components(acc: V3, jerk: V3, snap: V3, psi: Array, dpsi: Array, ddpsi: Array,
                     airframe: Airframe) -> StateComponents:
    """Invert the quadrotor dynamics along the flat outputs (Mellinger & Kumar 2011, exact yaw rate), on
    component arrays (the hot path of the swarm: contiguous arrays, no stacking).

    Derivation, world frame: t = a + g e3, T = m |t|, z_B = t / |t|, y_B = z_B x x_C / |.|, x_B = y_B x z_B.
    z_B' = w x z_B = q x_B - p y_B = (m j - (m z_B.j) z_B) / T gives p and q; differentiating the yaw
    construction x_C . y_B = 0 gives r and r'. m s = T'' z_B + 2 T' (w x z_B) + T w x (w x z_B)
    + T alpha x z_B gives p' and q'. Singular only at free fall (|t| = 0) or x_B perpendicular to x_C.
    """
    m, g = airframe.mass_kg, airframe.gravity_mps2
    tz = acc[2] + g
    t_norm = np.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + tz * tz)
    thrust = m * t_norm
    inv_t = 1.0 / t_norm
    z_b = (acc[0] * inv_t, acc[1] * inv_t, tz * inv_t)

    cpsi, spsi = np.cos(psi), np.sin(psi)
    zero = np.zeros_like(psi)
    x_c, y_c = (cpsi, spsi, zero), (-spsi, cpsi, zero)
    yb = _cross(z_b, x_c)
    inv_n = 1.0 / np.sqrt(_dot(yb, yb))
    y_b = (yb[0] * inv_n, yb[1] * inv_n, yb[2] * inv_n)
    x_b = _cross(y_b, z_b)

    # body rates: h_w = z_B' = (j - (z_B.j) z_B) / |t|
    zj = _dot(z_b, jerk)
    h_w = _axpy((inv_t, jerk), (-zj * inv_t, z_b))
    p = -_dot(h_w, y_b)
    q = _dot(h_w, x_b)
    xc_xb, xc_yb, xc_zb = _dot(x_c, x_b), _dot(x_c, y_b), _dot(x_c, z_b)
    yc_xb, yc_yb, yc_zb = _dot(y_c, x_b), _dot(y_c, y_b), _dot(y_c, z_b)
    inv_xcxb = 1.0 / xc_xb
    r = (p * xc_zb + dpsi * yc_yb) * inv_xcxb

    # snap equation, divided by T: s/|t| = (T''/T) z_B + 2 (T'/T) (w x z_B) + w x (w x z_B) + alpha x z_B
    w_world = _axpy((p, x_b), (q, y_b), (r, z_b))
    w_x_z = _axpy((q, x_b), (-p, y_b))
    t_dot_rel = zj * inv_t  # T'/T
    t_ddot_rel = (_dot(w_x_z, jerk) + _dot(z_b, snap)) * inv_t  # T''/T
    wwz = _cross(w_world, w_x_z)
    h_a = _axpy((inv_t, snap), (-t_ddot_rel, z_b), (-2.0 * t_dot_rel, w_x_z), (-1.0, wwz))
    dp = -_dot(h_a, y_b)
    dq = _dot(h_a, x_b)

    # r' from the second derivative of x_C . y_B = 0 (dx_C = psi' y_C, dy_C = -psi' x_C,
    # dx_B = r y_B - q z_B, dy_B = p z_B - r x_B, dz_B = q x_B - p y_B)
    d_yc_yb = -dpsi * xc_yb + (p * yc_zb - r * yc_xb)
    d_xc_zb = dpsi * yc_zb + (q * xc_xb - p * xc_yb)
    d_xc_xb = dpsi * yc_xb + (r * xc_yb - q * xc_zb)
    dr = (ddpsi * yc_yb + dpsi * d_yc_yb + dp * xc_zb + p * d_xc_zb - r * d_xc_xb) * inv_xcxb

    ixx, iyy, izz = airframe.ixx_kg_m2, airframe.iyy_kg_m2, airframe.izz_kg_m2
    mx = ixx * dp + (izz - iyy) * q * r
    my = iyy * dq + (ixx - izz) * r * p
    mz = izz * dr + (iyy - ixx) * p * q
    a_inv = airframe.mixer_inverse
    f = tuple(a_inv[i, 0] * thrust + a_inv[i, 1] * mx + a_inv[i, 2] * my + a_inv[i, 3] * mz for i in range(4))
    return StateComponents(thrust, x_b, y_b, z_b, (p, q, r), (dp, dq, dr), (mx, my, mz),
                           f)  # type: ignore[arg-type]


def _split(v: Array) -> V3:
    return (v[..., 0], v[..., 1], v[..., 2])


def vehicle_state(flat: FlatOutputs, airframe: Airframe) -> VehicleState:
    """The vehicle state along ``flat`` (see :func:`state_components` for the derivation)."""
    c = state_components(_split(flat.acc), _split(flat.jerk), _split(flat.snap), flat.yaw, flat.yaw_rate,
                         flat.yaw_acc, airframe)
    rotor_thrusts = np.stack(c.rotor_thrusts_n, axis=-1)
    rotor_torques = rotor_thrusts * airframe.torque_ratio_m
    speeds = np.sqrt(np.maximum(rotor_thrusts, 0.0) / airframe.thrust_coef_ns2)
    rotation = np.stack((np.stack(c.x_b, -1), np.stack(c.y_b, -1), np.stack(c.z_b, -1)), axis=-1)
    return VehicleState(
        thrust_n=c.thrust_n,
        rotation=rotation,
        body_rates_rad_s=np.stack(c.rates, -1),
        body_acc_rad_s2=np.stack(c.alpha, -1),
        body_torques_nm=np.stack(c.torques, -1),
        rotor_thrusts_n=rotor_thrusts,
        rotor_torques_nm=rotor_torques,
        rotor_speeds_rad_s=speeds,
        rotor_power_w=rotor_torques * speeds,
    )


def rotor_torques(flat: FlatOutputs, airframe: Airframe) -> Array:
    """Rotor drag torques tau (N m), shape (*S, 4); see :func:`vehicle_state`."""
    return vehicle_state(flat, airframe).rotor_torques_nm
