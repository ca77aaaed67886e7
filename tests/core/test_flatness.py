"""Differential flatness against independent numerics: finite differences of the attitude and body rates, the
forward rigid-body dynamics, the mixer built by hand, and the rotor laws."""

from __future__ import annotations

import numpy as np
import pytest

from uavplan import TABLE1, Airframe, FlatOutputs, vehicle_state

# x = A sin(w t), y = B cos(w t), z = Z0 + C sin(2 w t), yaw = P sin(w t): a smooth loop whose rotor thrusts
# stay positive (accelerations well under g) and whose attitude is far from the yaw singularity.
A, B, C, Z0, P, W = 1.0, 0.8, 0.3, 2.0, 0.3, 1.2


def _harmonic(amp: float, w: float, phase: float, t: np.ndarray, k: int) -> np.ndarray:
    """k-th derivative of amp sin(w t + phase): amp w^k sin(w t + phase + k pi/2)."""
    return amp * w**k * np.sin(w * t + phase + k * np.pi / 2)


def analytic_flat(t: np.ndarray) -> FlatOutputs:
    t = np.asarray(t, float)
    d = []
    for k in range(5):
        x = _harmonic(A, W, 0.0, t, k)
        y = _harmonic(B, W, np.pi / 2, t, k)  # cos = sin(. + pi/2)
        z = _harmonic(C, 2 * W, 0.0, t, k) + (Z0 if k == 0 else 0.0)
        d.append(np.stack([x, y, z], axis=-1))
    yaw = [_harmonic(P, W, 0.0, t, k) for k in range(4)]
    return FlatOutputs(d[0], d[1], d[2], d[3], d[4], yaw[0], yaw[1], yaw[2], yaw[3])


def hat(w: np.ndarray) -> np.ndarray:
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


T_GRID = np.linspace(0.0, 2 * np.pi / W, 41)
H = 1e-4  # central-difference step (s): truncation ~ H^2 |f'''| ~ 1e-8, round-off ~ 1e-16 / H ~ 1e-12


def state(t: np.ndarray, af: Airframe = TABLE1):
    return vehicle_state(analytic_flat(t), af)


def central(fn, t: np.ndarray) -> np.ndarray:
    return (fn(t + H) - fn(t - H)) / (2 * H)


def test_thrusts_stay_positive_on_the_test_loop():
    # guards the premise of the tests below (speeds and powers are only meaningful for positive thrust)
    assert np.all(state(T_GRID).rotor_thrusts_n > 0.1)


def test_rotation_is_proper_and_thrust_along_z_body():
    fo, st = analytic_flat(T_GRID), state(T_GRID)
    r = st.rotation
    np.testing.assert_allclose(np.swapaxes(r, -1, -2) @ r, np.broadcast_to(np.eye(3), r.shape), atol=1e-13)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-13)  # orthonormal to round-off
    t_vec = fo.acc + np.array([0.0, 0.0, TABLE1.gravity_mps2])
    np.testing.assert_allclose(r[..., :, 2], t_vec / np.linalg.norm(t_vec, axis=-1, keepdims=True), atol=1e-13)
    np.testing.assert_allclose(st.thrust_n, TABLE1.mass_kg * np.linalg.norm(t_vec, axis=-1), rtol=1e-13)


def test_yaw_identity():
    """The construction y_B = z_B x x_C / |.| makes y_B perpendicular to the heading x_C = (cos psi, sin psi, 0)
    (ZXY Euler angles); x_B itself is tilted out of the plane and still points forward."""
    fo, st = analytic_flat(T_GRID), state(T_GRID)
    x_c = np.stack([np.cos(fo.yaw), np.sin(fo.yaw), np.zeros_like(fo.yaw)], axis=-1)
    y_b, x_b = st.rotation[..., :, 1], st.rotation[..., :, 0]
    np.testing.assert_allclose(np.sum(y_b * x_c, axis=-1), 0.0, atol=1e-14)  # exact by construction
    assert np.all(np.sum(x_b * x_c, axis=-1) > 0.9)  # tilts here are < 25 deg


def test_body_rates_match_attitude_derivative():
    """R^T dR/dt = hat(omega_B), dR/dt by central differences of the attitude itself."""
    r = state(T_GRID).rotation
    dr = central(lambda t: state(t).rotation, T_GRID)
    omega_hat = np.swapaxes(r, -1, -2) @ dr
    # step H: truncation H^2 |R'''| / 6 ~ 1e-8 (rates ~ 1 rad/s); 1e-6 leaves margin, far below the rates
    np.testing.assert_allclose(omega_hat, hat(state(T_GRID).body_rates_rad_s), atol=1e-6)
    assert np.abs(state(T_GRID).body_rates_rad_s).max() > 0.1  # the rates are not trivially zero


def test_body_acceleration_matches_rate_derivative():
    alpha_fd = central(lambda t: state(t).body_rates_rad_s, T_GRID)
    alpha = state(T_GRID).body_acc_rad_s2
    assert np.abs(alpha).max() > 0.1
    np.testing.assert_allclose(alpha, alpha_fd, atol=1e-6)  # central difference, truncation ~ 1e-8


# Table 1 has Ixx = Iyy, which hides the (Iyy - Ixx) p q gyroscopic term: check an asymmetric airframe as well
ASYMMETRIC = Airframe(ixx_kg_m2=0.05, iyy_kg_m2=0.09, izz_kg_m2=0.12, name="asymmetric")


@pytest.mark.parametrize("af", [TABLE1, ASYMMETRIC], ids=["table1", "asymmetric"])
def test_forward_dynamics_reproduce_the_flat_outputs(af):
    """Feed the rotor thrusts back through rigid-body dynamics written here: translational m a = R e3 sum f
    - m g e3, rotational J w' + w x J w = M with w' from finite differences, and the hand-built mixer."""
    fo, st = analytic_flat(T_GRID), state(T_GRID, af)
    f = st.rotor_thrusts_n
    l_arm, k = af.arm_m, af.drag_coef_nms2 / af.thrust_coef_ns2
    total = f.sum(axis=-1)
    moments = np.stack([l_arm * (f[..., 1] - f[..., 3]), l_arm * (f[..., 2] - f[..., 0]),
                        k * (f[..., 0] - f[..., 1] + f[..., 2] - f[..., 3])], axis=-1)
    np.testing.assert_allclose(total, st.thrust_n, rtol=1e-12)  # linear algebra round-off
    np.testing.assert_allclose(moments, st.body_torques_nm, atol=1e-13)

    acc = (st.rotation[..., :, 2] * total[..., None] - np.array([0, 0, af.weight_n])) / af.mass_kg
    np.testing.assert_allclose(acc, fo.acc, atol=1e-12)  # algebraic identity: round-off only

    w = st.body_rates_rad_s
    w_dot = central(lambda t: state(t, af).body_rates_rad_s, T_GRID)
    j = np.array([af.ixx_kg_m2, af.iyy_kg_m2, af.izz_kg_m2])
    torque = j * w_dot + np.cross(w, j * w)
    # J (~0.1 kg m^2) times the 1e-6 finite-difference error of w'
    np.testing.assert_allclose(torque, moments, atol=2e-7)
    assert np.abs(moments).max() > 1e-3  # the loop does need body torques


def test_rotor_laws():
    af, st = TABLE1, state(T_GRID)
    np.testing.assert_allclose(st.rotor_torques_nm, af.drag_coef_nms2 / af.thrust_coef_ns2 * st.rotor_thrusts_n,
                               rtol=1e-14)
    w = np.sqrt(st.rotor_thrusts_n / af.thrust_coef_ns2)  # f = b w^2
    np.testing.assert_allclose(st.rotor_speeds_rad_s, w, rtol=1e-14)
    np.testing.assert_allclose(st.rotor_power_w, af.drag_coef_nms2 * w**3, rtol=1e-12)  # P = tau w = d w^3


def test_negative_thrust_gives_zero_speed_and_power():
    # hover with a yaw acceleration of 5 rad/s^2: Mz = Izz psi'' = 0.73 N m needs +-Mz / (4 k) = 7.6 N of
    # differential thrust, more than the 1.6 N hover share, so rotors 2 and 4 would have to pull down
    n = 2
    z3 = np.zeros((n, 3))
    fo = FlatOutputs(np.tile([0.0, 0.0, 1.0], (n, 1)), z3, z3, z3, z3, np.zeros(n), np.zeros(n), np.full(n, 5.0),
                     np.zeros(n))
    st = vehicle_state(fo, TABLE1)
    k = TABLE1.drag_coef_nms2 / TABLE1.thrust_coef_ns2
    mz = TABLE1.izz_kg_m2 * 5.0
    expected = TABLE1.weight_n / 4 + np.array([1, -1, 1, -1]) * mz / (4 * k)
    np.testing.assert_allclose(st.rotor_thrusts_n, np.tile(expected, (n, 1)), rtol=1e-12)  # round-off
    neg = st.rotor_thrusts_n < 0
    assert neg[:, [1, 3]].all() and not neg[:, [0, 2]].any()
    assert np.all(st.rotor_speeds_rad_s[neg] == 0.0) and np.all(st.rotor_power_w[neg] == 0.0)


def test_broadcast_over_a_swarm_equals_a_loop():
    t = np.linspace(0.0, 3.0, 7)
    shifts = np.array([0.0, 0.4, 1.1])
    flats = [analytic_flat(t + s) for s in shifts]
    fields = FlatOutputs.__dataclass_fields__
    batch = FlatOutputs(**{k: np.stack([getattr(f, k) for f in flats]) for k in fields})  # (3, 7, ...)
    st = vehicle_state(batch, TABLE1)
    assert st.rotation.shape == (3, 7, 3, 3) and st.rotor_torques_nm.shape == (3, 7, 4)
    for i, f in enumerate(flats):
        one = vehicle_state(f, TABLE1)
        for name in ("thrust_n", "rotation", "body_rates_rad_s", "body_acc_rad_s2", "body_torques_nm",
                     "rotor_thrusts_n", "rotor_torques_nm", "rotor_power_w"):
            # elementwise arithmetic: the same numbers up to a possible fused-multiply-add difference
            np.testing.assert_allclose(getattr(st, name)[i], getattr(one, name), rtol=1e-14, atol=1e-15)


@pytest.mark.parametrize("yaw_rate", [0.0, 0.8])
def test_level_turn_body_rate_is_yaw_rate(yaw_rate):
    """Hovering while turning: the only body rate is r = psi', the rotors differ only by the yaw torque."""
    n = 5
    t = np.linspace(0.0, 1.0, n)
    z3 = np.zeros((n, 3))
    fo = FlatOutputs(np.tile([0.0, 0.0, 1.0], (n, 1)), z3, z3, z3, z3, yaw_rate * t, np.full(n, yaw_rate),
                     np.zeros(n), np.zeros(n))
    st = vehicle_state(fo, TABLE1)
    np.testing.assert_allclose(st.body_rates_rad_s, np.tile([0.0, 0.0, yaw_rate], (n, 1)), atol=1e-15)
    # constant rate about a principal axis: no torque needed, every rotor carries m g / 4
    np.testing.assert_allclose(st.rotor_thrusts_n, TABLE1.weight_n / 4, rtol=1e-12)
