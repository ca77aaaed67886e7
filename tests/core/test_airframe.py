"""Airframe: Table 1 defaults, derived hover figures, validation and immutability."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from uavplan import TABLE1, Airframe, FlatOutputs, ParameterError, vehicle_state

# Table 1 of the seed paper, typed in from the reference (not read back from the code).
M, IXX, IZZ, G = 0.65, 0.07582, 0.1457924, 9.806
D, B, L, TAU_MAX = 7.5e-7, 3.13e-5, 0.232, 0.05


def test_defaults_are_table1():
    af = Airframe()
    assert (af.mass_kg, af.ixx_kg_m2, af.iyy_kg_m2, af.izz_kg_m2) == (M, IXX, IXX, IZZ)
    assert (af.gravity_mps2, af.drag_coef_nms2, af.thrust_coef_ns2, af.arm_m, af.tau_max_nm) == (G, D, B, L, TAU_MAX)
    assert af == TABLE1


def test_hover_torque_from_formula():
    tau_h = M * G / 4.0 * D / B  # rotor drag torque at hover: tau = (d/b) f with f = m g / 4
    # exact same formula, different operation order: a few ulps
    np.testing.assert_allclose(TABLE1.hover_torque_nm, tau_h, rtol=1e-12)
    # the reference's rounded figures, 0.03818 N m and 76.4 % of tau_max (4 significant digits: rtol 1e-3)
    np.testing.assert_allclose(tau_h, 0.03818, rtol=1e-3)
    np.testing.assert_allclose(TABLE1.hover_torque_nm / TABLE1.tau_max_nm, 0.764, rtol=1e-3)


def test_hover_speed_and_power_from_formula():
    f = M * G / 4.0
    w_h = math.sqrt(f / B)
    np.testing.assert_allclose(TABLE1.hover_speed_rad_s, w_h, rtol=1e-12)  # same formula: round-off only
    np.testing.assert_allclose(w_h, 225.63, rtol=1e-4)  # reference figure given to 5 digits
    np.testing.assert_allclose(D * w_h**3, 8.62, rtol=1e-3)  # shaft power per rotor, 3 digits in the reference


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5])
def test_hover_flat_outputs_give_hover_rotors(yaw):
    state = vehicle_state(FlatOutputs.hover((1.0, -2.0, 3.0), yaw, n=3), TABLE1)
    tau_h = M * G / 4.0 * D / B
    # hover: every rotor carries m g / 4 and nothing else; only round-off of the 4x4 inverse differs
    np.testing.assert_allclose(state.rotor_torques_nm, tau_h, rtol=1e-12)
    np.testing.assert_allclose(state.rotor_thrusts_n, M * G / 4.0, rtol=1e-12)
    np.testing.assert_allclose(state.thrust_n, M * G, rtol=1e-12)
    np.testing.assert_allclose(state.body_rates_rad_s, 0.0, atol=1e-15)  # exactly zero inputs
    np.testing.assert_allclose(state.body_torques_nm, 0.0, atol=1e-15)
    c, s = math.cos(yaw), math.sin(yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # level attitude turned by the yaw
    np.testing.assert_allclose(state.rotation, np.broadcast_to(rz, (3, 3, 3)), atol=1e-15)
    np.testing.assert_allclose(state.rotor_power_w, D * (M * G / 4.0 / B) ** 1.5, rtol=1e-12)


def test_thrust_to_weight():
    f_max = TAU_MAX * B / D  # rotor thrust at tau_max
    np.testing.assert_allclose(TABLE1.max_rotor_thrust_n, f_max, rtol=1e-12)
    np.testing.assert_allclose(TABLE1.thrust_to_weight, 4 * f_max / (M * G), rtol=1e-12)
    np.testing.assert_allclose(TABLE1.thrust_to_weight, 1.31, rtol=5e-3)  # reference gives 3 digits: 1.3095


def test_mixer_layout():
    k = D / B
    expected = np.array([[1, 1, 1, 1], [0, L, 0, -L], [-L, 0, L, 0], [k, -k, k, -k]], float)
    np.testing.assert_allclose(TABLE1.mixer, expected, rtol=0, atol=0)
    np.testing.assert_allclose(TABLE1.mixer_inverse @ expected, np.eye(4), atol=1e-12)  # inverse to round-off


def _range_message(name: str, shown: str) -> str:
    rng = Airframe._constraints[name]  # the physical range declared beside the parameter
    assert rng.left is not None and rng.right is not None
    return "^" + re.escape(f"The '{name}' parameter of Airframe must be a float in the range "
                           f"[{float(rng.left)!r}, {float(rng.right)!r}]. Got {shown} instead.") + "$"


@pytest.mark.parametrize(("name", "value", "shown"), [
    ("mass_kg", -1.0, "-1.0"),
    ("arm_m", 0.0, "0.0"),
    ("ixx_kg_m2", float("nan"), "nan"),
    ("drag_coef_nms2", -7.5e-7, "-7.5e-07"),
])
def test_bad_parameter_is_named(name, value, shown):
    with pytest.raises(ParameterError, match=_range_message(name, shown)):
        Airframe(**{name: value})


@pytest.mark.parametrize("name", ["thrust_coef_ns2", "ixx_kg_m2", "tau_max_nm"])
def test_infinite_parameter_is_rejected(name):
    with pytest.raises(ParameterError, match=_range_message(name, "inf")):
        Airframe(**{name: float("inf")})


@pytest.mark.parametrize(("name", "value"), [("mass_kg", 1e-300), ("mass_kg", 1e300), ("arm_m", 1e-300),
                                             ("thrust_coef_ns2", 1e300), ("tau_max_nm", 1e-300)])
def test_values_beyond_a_multirotor_are_rejected(name, value):
    # finite and positive, but no airframe: the physical range keeps them out of the numerics
    with pytest.raises(ParameterError, match=f"'{name}' parameter of Airframe"):
        Airframe(**{name: value})


def test_non_number_rejected():
    with pytest.raises(ParameterError, match=r"The 'mass_kg' parameter of Airframe must be a float .* Got '1' "):
        Airframe(mass_kg="1")  # type: ignore[arg-type]


def test_airframe_that_cannot_hover():
    # hover torque 0.03818 N m: a motor limited to 0.03 N m cannot hold the vehicle up
    with pytest.raises(ParameterError, match=r"airframe 'weak' cannot hover: hover rotor torque 0\.03818 N m "
                                             r"reaches tau_max_nm 0\.03 N m"):
        Airframe(tau_max_nm=0.03, name="weak")


def test_heavier_airframe_cannot_hover():
    # thrust/weight 1.31: 1.4 x the mass is beyond the rotors
    with pytest.raises(ParameterError, match="cannot hover"):
        Airframe(mass_kg=1.4 * M)
    Airframe(mass_kg=1.3 * M)  # 1.3 < 1.31: still hovers


def test_frozen():
    af = Airframe()
    with pytest.raises(dataclasses.FrozenInstanceError):
        af.mass_kg = 1.0  # type: ignore[misc]


def test_int_parameters_become_floats():
    af = Airframe(mass_kg=1, tau_max_nm=1)  # integers are valid reals; stored as float for exact equality
    assert type(af.mass_kg) is float and type(af.tau_max_nm) is float
    assert af == Airframe(mass_kg=1.0, tau_max_nm=1.0)
