"""The aging model (f5) against hand computations: hover, a sinusoidal thrust history, environment factors, its
trend with aggressiveness and exposure, and the swarm's surrogate against the exact rainflow figure."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import rainflow

from tests.core.test_objectives import evaluator, line_problem, on_line
from uavplan import TABLE1, DecompositionPSO, MaxIterations, MissionError, ParameterError, minimize
from uavplan.aging import (
    COMPONENTS,
    AgingParameters,
    AirframeWornError,
    Damage,
    Environment,
    PhysicalAging,
    _fatigue_surrogate,
    derate,
    environment_factors,
    worn_preference,
)
from uavplan.scenarios import paper_problem

P = AgingParameters()
F_H = TABLE1.hover_thrust_per_rotor_n
W_H = math.sqrt(F_H / TABLE1.thrust_coef_ns2)
K_B = 8.617333262e-5  # Boltzmann constant, eV/K
SIGMA_PER_N = TABLE1.arm_m / P.arm_section_modulus_m3  # arm-root bending stress per newton of thrust, Pa


# Xu et al.'s coefficients written out: (k_d1, k_d2, k_d3, k_T, k_sigma, k_t, alpha_sei, beta_sei)
NMC = (1.5637e4, -1.905, -8.156e3, 0.07848, 1.153, 1.328e-10, 0.1144, 43.40)
LMO = (1.40e5, -0.501, -1.23e5, 0.0693, 1.04, 4.14e-10, 0.0575, 121.0)


def xu_battery_damage(energy_j: float, t_f: float, temperature_c: float = 25.0, coef: tuple[float, ...] = NMC,
                      f0: float = 0.0) -> float:
    """Xu et al. 2018 written out: cycle stress of depth delta, SoC stress at the mean SoC, temperature stress,
    calendar term; the capacity fade it adds on the non-linear curve, over the 20 % fade of end of life."""
    kd1, kd2, kd3, kt_, ks, kcal, a, b = coef
    delta = energy_j / P.pack_energy_j
    s_delta = 1.0 / (kd1 * delta**kd2 + kd3)
    s_soc = math.exp(ks * ((1.0 - delta / 2) - 0.5))
    t, tr = temperature_c + 273.15, 298.15
    s_t = math.exp(kt_ * (t - tr) * tr / t)
    f_d = (s_delta + kcal * t_f) * s_soc * s_t

    def fade(f: float) -> float:
        return 1 - a * math.exp(-b * f) - (1 - a) * math.exp(-f)

    return (fade(f0 + f_d) - fade(f0)) / 0.2


def hover_electrical_energy(t_f: float) -> float:
    shaft = 4 * TABLE1.torque_ratio_m * F_H * W_H  # tau_h w_h per rotor
    return (shaft / P.drive_efficiency + P.avionics_power_w) * t_f


# ---- hand-computed cases -----------------------------------------------------------------------------------------
def test_constant_hover_is_one_ground_air_ground_cycle_and_time_terms():
    t_f = 30.0
    t = np.linspace(0.0, t_f, 3001)
    a = PhysicalAging().assess(np.full((4, t.size), F_H), t, TABLE1)
    gag = (SIGMA_PER_N * F_H / 36e6) ** 3 / 2e6  # one cycle 0 -> hover -> 0 on the S-N line
    np.testing.assert_allclose(a.damage.arm, gag, rtol=1e-12)
    assert a.arm_cycles == (1.0, 1.0, 1.0, 1.0)  # no stress cycle in flight: only ground-air-ground
    bearing = W_H / (2 * math.pi) * (F_H / 624.0) ** 3 * t_f / 1e6  # ISO 281: revolutions x (P / C)^3 / 10^6
    np.testing.assert_allclose(a.damage.bearing, bearing, rtol=1e-12)
    np.testing.assert_allclose(a.electrical_energy_j, hover_electrical_energy(t_f), rtol=1e-12)
    np.testing.assert_allclose(a.damage.battery, xu_battery_damage(hover_electrical_energy(t_f), t_f), rtol=1e-9)
    np.testing.assert_allclose(a.damage.exposure, t_f / 3.6e6, rtol=1e-12)
    np.testing.assert_allclose(a.bearing_revolutions, W_H / (2 * math.pi) * t_f, rtol=1e-12)
    # the normalised f5 of a hover of reference_hover_s is 1 by construction; a 30 s hover is one GAG cycle
    # (1 reference cycle) plus half the reference's time terms, battery by Xu's sqrt-like depth law
    bat_ref = xu_battery_damage(hover_electrical_energy(60.0), 60.0)
    np.testing.assert_allclose(a.f5, 0.25 * (1 + 0.5 + a.damage.battery / bat_ref + 0.5), rtol=1e-9)
    a60 = PhysicalAging().assess(np.full((4, 601), F_H), np.linspace(0, 60.0, 601), TABLE1)
    np.testing.assert_allclose(a60.f5, 1.0, rtol=1e-12)


@pytest.mark.parametrize("periods", [1, 3, 10])
def test_sinusoidal_thrust_cycle_count_and_damage_match_the_closed_form(periods):
    """f = f0 - A cos(2 pi t / T) from a valley, k periods: zero-padded, rainflow closes k - 1 cycles of range
    2A between the peaks and one ground-air-ground cycle of range f0 + A."""
    f0, amp, period = 1.6, 0.3, 0.8
    t = np.linspace(0.0, periods * period, periods * 400 + 1)
    f = f0 - amp * np.cos(2 * math.pi * t / period)
    a = PhysicalAging().assess(np.tile(f, (4, 1)), t, TABLE1)
    expected = ((periods - 1) * (SIGMA_PER_N * 2 * amp) ** 3 + (SIGMA_PER_N * (f0 + amp)) ** 3) / 36e6**3 / 2e6
    np.testing.assert_allclose(a.damage.arm, expected, rtol=1e-9)
    assert a.arm_cycles == (float(periods),) * 4
    np.testing.assert_allclose(a.max_stress_range_pa, SIGMA_PER_N * (f0 + amp), rtol=1e-9)
    # the surrogate is exact on this history too
    np.testing.assert_allclose(_fatigue_surrogate(f[None], 3.0)[0], ((periods - 1) * (2 * amp) ** 3 + (f0 + amp) ** 3),
                               rtol=1e-9)


def test_surrogate_equals_rainflow_on_unnested_histories_and_stays_close_on_random_ones(rng):
    def exact(x: np.ndarray) -> float:
        return sum(n * r**3 for r, n in rainflow.count_cycles(np.concatenate(([0.0], x, [0.0]))))

    for x in ([1.6] * 5, [10, 5, 8], [5, 3, 10], [1.6, 1.9, 1.3, 1.6], [2.0, 1.0, 2.0, 1.0, 2.0]):
        x = np.asarray(x, float)
        np.testing.assert_allclose(_fatigue_surrogate(x[None], 3.0)[0], exact(x), rtol=1e-12)
    # nested excursions (4 -> 2 -> 3 -> 1 -> 10) are undercounted: a known, bounded error
    nested = np.array([4.0, 2, 3, 1, 10])
    assert _fatigue_surrogate(nested[None], 3.0)[0] < exact(nested)
    walks = 1.6 + np.cumsum(rng.normal(0.0, 0.02, (40, 300)), axis=1)  # rough thrust histories
    sur = _fatigue_surrogate(walks, 3.0)
    ex = np.array([exact(w) for w in walks])
    assert np.max(np.abs(sur / ex - 1)) < 0.10, np.max(np.abs(sur / ex - 1))


def test_environment_factors_against_hand_formulas():
    assert environment_factors(Environment(), P) == {"arrhenius": 1.0, "peck": 1.0, "corrosivity": 1.0,
                                                     "battery_temperature": 1.0}
    hot = environment_factors(Environment(temperature_c=45.0, relative_humidity_pct=90.0, corrosivity="CX"), P)
    np.testing.assert_allclose(hot["arrhenius"], math.exp(0.7 / K_B * (1 / 298.15 - 1 / 318.15)), rtol=1e-12)
    assert 5.5 < hot["arrhenius"] < 5.6  # 0.7 eV doubles the rate about every 9 degC near room temperature
    np.testing.assert_allclose(hot["peck"], 1.8**3, rtol=1e-12)
    assert hot["corrosivity"] == 3.0
    # NMC: Arrhenius with E_a / R = 6976 K (Schmalstieg et al. 2014)
    np.testing.assert_allclose(hot["battery_temperature"], math.exp(6976 * (1 / 298.15 - 1 / 318.15)), rtol=2e-4)
    dry_cold = environment_factors(Environment(temperature_c=-10.0, relative_humidity_pct=20.0, corrosivity="C1"),
                                   P)
    assert dry_cold["arrhenius"] < 1 and dry_cold["peck"] == 1.0 and dry_cold["corrosivity"] == 0.8
    # exposure and arms scale by exactly those factors
    t = np.linspace(0.0, 10.0, 101)
    f = np.full((4, t.size), F_H)
    base = PhysicalAging().assess(f, t, TABLE1)
    env = Environment(temperature_c=45.0, relative_humidity_pct=90.0, corrosivity="CX")
    worse = PhysicalAging(environment=env).assess(f, t, TABLE1)
    np.testing.assert_allclose(worse.damage.exposure / base.damage.exposure,
                               hot["arrhenius"] * hot["peck"] * hot["corrosivity"], rtol=1e-12)
    np.testing.assert_allclose(np.divide(worse.damage.arm, base.damage.arm), 3.0, rtol=1e-12)
    np.testing.assert_allclose(worse.damage.battery,
                               xu_battery_damage(hover_electrical_energy(10.0), 10.0, temperature_c=45.0), rtol=1e-9)
    assert worse.f5 > base.f5


# ---- trends in the swarm -----------------------------------------------------------------------------------------
def test_f5_grows_with_aggressiveness_and_with_exposure():
    """Same straight 5 m path: flying it faster than about 10 s raises f5 (peak rotor thrusts drive the arm
    fatigue, the w^7 bearing law and the battery's depth); flying it ever slower raises it too (exposure,
    calendar and bearing revolutions grow with time); harsher weather raises it at any speed."""
    ev = evaluator(line_problem(), n_samples=400)
    f5 = {t: ev.evaluate(on_line(ev, t)).objectives[0, 4] for t in (4.0, 5.0, 6.0, 8.0, 20.0, 60.0, 200.0)}
    assert f5[4.0] > f5[5.0] > f5[6.0] > f5[8.0]
    assert f5[20.0] < f5[60.0] < f5[200.0]
    np.testing.assert_allclose(f5[60.0], 1.0, rtol=1e-4)  # the reference hover, nearly
    harsh = evaluator(line_problem(aging=PhysicalAging(environment=Environment(35.0, 95.0, "C5"))), n_samples=400)
    for t, v in f5.items():
        assert harsh.evaluate(on_line(harsh, t)).objectives[0, 4] > v


def test_surrogate_agrees_with_the_exact_f5_on_the_selected_plan():
    """The swarm scores f5 on its sample grid with the vectorised count; the certificate recounts the dense
    (1 ms) history with the rainflow package. On the paper mission they agree within 1 %."""
    for seed in range(3):
        r = minimize(paper_problem(), DecompositionPSO(n_particles=24, n_subproblems=4), MaxIterations(30), seed=seed)
        s = r.selected
        assert s is not None and s.certificate is not None and s.certificate.aging is not None
        exact = s.certificate.aging.f5
        assert abs(s.objectives["aging"] / exact - 1) < 0.01, (seed, s.objectives["aging"], exact)
        assert s.summary()["aging"] == exact  # the exported figure is the exact one


# ---- wear ------------------------------------------------------------------------------------------------------------
def test_damage_adds_and_round_trips():
    a = Damage(arm=(0.1, 0.2, 0.3, 0.4), bearing=(0.0, 0.0, 0.0, 0.5), battery=0.25, exposure=0.01)
    assert list(a.to_dict()) == list(COMPONENTS)
    assert Damage.from_dict(a.to_dict()) == a
    b = a + a
    assert b.arm == (0.2, 0.4, 0.6, 0.8) and b.battery == 0.5
    assert a.structural == 0.5 and a.worst == ("bearing4", 0.5)


def test_derating_rule_and_refusal():
    wear = Damage(arm=(0.5, 0.0, 0.0, 0.0))
    worn = derate(TABLE1, wear, P)
    tau_h = TABLE1.hover_torque_nm  # 0.03818 N m: the headroom 0.0118 N m loses a quarter at D = 0.5
    np.testing.assert_allclose(worn.tau_max_nm, tau_h + (0.05 - tau_h) * (1 - 0.5 * 0.5), rtol=1e-14)
    assert derate(TABLE1, Damage(bearing=(0.0, 0.0, 0.999, 0.0)), P).tau_max_nm > tau_h  # still hovers
    assert derate(TABLE1, Damage(), P) is TABLE1
    lam = worn_preference((0.2,) * 5, Damage(battery=0.75))
    np.testing.assert_allclose(lam, (0.2, 0.2, 0.2, 0.2, 0.8))
    with pytest.raises(AirframeWornError, match=r"airframe 'HV-1' is worn out: battery has used 100.0% of its life"):
        derate(TABLE1, Damage(battery=1.0), P, serial="HV-1")
    assert issubclass(AirframeWornError, MissionError)


def test_parameters_are_validated_with_their_range():
    with pytest.raises(ParameterError, match=r"The 'pack_energy_j' parameter of AgingParameters must be a float in "
                                             r"the range \[10.0, 1000000000.0\]. Got -1.0 instead."):
        AgingParameters(pack_energy_j=-1.0)
    # finite and positive, yet no arm and no battery: the values issue 23 found ending in an overflow
    for name, value in (("arm_section_modulus_m3", 1e-300), ("sn_detail_category_pa", 1e-300),
                        ("battery_calendar_per_s", 1e308)):
        with pytest.raises(ParameterError, match=name):
            AgingParameters(**{name: value})
    with pytest.raises(ParameterError, match="corrosivity"):
        Environment(corrosivity="C9")


# ---- the battery's own physics (issue 25) ------------------------------------------------------------------------
def test_capacity_fade_is_xus_curve_and_its_inverse():
    from uavplan.aging import capacity_fade, degradation_at_fade, fade_increment

    f = np.array([0.0, 1e-6, 1e-3, 0.02, 0.1, 0.5])
    a, b = 0.1144, 43.40
    np.testing.assert_allclose(capacity_fade(f, P), 1 - a * np.exp(-b * f) - (1 - a) * np.exp(-f), rtol=1e-12,
                               atol=1e-16)
    for fade in (1e-4, 0.05, 0.2, 0.6):
        np.testing.assert_allclose(capacity_fade(degradation_at_fade(fade, P), P), fade, rtol=1e-10)
    # the increment from f0 is the difference of the curve, computed without cancellation
    np.testing.assert_allclose(fade_increment(0.05, 1e-7, P), capacity_fade(0.05 + 1e-7, P) - capacity_fade(0.05, P),
                               rtol=1e-6)
    # concave: the same degradation fades a worn pack less (the SEI film has formed)
    assert fade_increment(0.1, 1e-3, P) < fade_increment(0.0, 1e-3, P)


def test_lmo_preset_is_xus_fit_and_a_worn_pack_starts_from_its_degradation():
    lmo = AgingParameters.for_chemistry("lmo")
    t = np.linspace(0.0, 30.0, 301)
    e = hover_electrical_energy(30.0)
    a = PhysicalAging(parameters=lmo).assess(np.full((4, t.size), F_H), t, TABLE1)
    np.testing.assert_allclose(a.damage.battery, xu_battery_damage(e, 30.0, coef=LMO), rtol=1e-9)
    worn = PhysicalAging(pack_degradation=0.05).assess(np.full((4, t.size), F_H), t, TABLE1)
    # the written-out difference L(f0 + f) - L(f0) loses some 9 digits to cancellation
    np.testing.assert_allclose(worn.damage.battery, xu_battery_damage(e, 30.0, f0=0.05), rtol=1e-7)
    np.testing.assert_allclose(worn.battery_fade, 0.2 * worn.damage.battery, rtol=1e-12)
    with pytest.raises(MissionError, match="battery chemistry must be one of nmc, lmo, got 'lipo'"):
        AgingParameters.for_chemistry("lipo")


def test_forecast_is_the_closed_form_of_a_day_of_flights_and_rest():
    from uavplan.aging import DutyCycle, forecast_fade

    kd1, kd2, kd3, kt_, ks, kcal, a, b = NMC
    duty = DutyCycle(dod=0.05, flight_time_s=80.0, flights_per_day=6, temperature_c=35.0)
    s_t = math.exp(kt_ * 10 * 298.15 / 308.15)
    busy = 80.0 + 0.05 * 3600  # the flight and its 1C charge, at the mean SoC 0.975
    f_day = 6 * s_t * (math.exp(ks * 0.475) * (1 / (kd1 * 0.05**kd2 + kd3) + kcal * busy)
                       + kcal * (14400 - busy) * math.exp(ks * 0.45))  # rest at the post-flight SoC 0.95
    days = np.array([30.0, 365.0])
    np.testing.assert_allclose(forecast_fade(days, duty, P), 1 - a * np.exp(-b * days * f_day)
                               - (1 - a) * np.exp(-days * f_day), rtol=1e-9)
    # stored at 50 % instead, the same pack fades less
    assert forecast_fade(365.0, replace(duty, rest_soc=0.5), P) < forecast_fade(365.0, duty, P)
    with pytest.raises(MissionError, match="more than a day"):
        DutyCycle(dod=0.8, flight_time_s=3000.0, flights_per_day=20)


def test_assess_with_blast_lite_is_the_models_own_update_over_the_flights_soc():
    blast = pytest.importorskip("uavplan.blast")
    if not blast.available():
        pytest.skip("BLAST-Lite is not installed")
    import json

    t = np.linspace(0.0, 120.0, 241)
    f = np.full((4, t.size), F_H)
    model = "blast:Nmc811_GrSi_LGMJ1_4Ah_Battery"
    first = PhysicalAging(battery_model=model).assess(f, t, TABLE1)
    # independently: the hover's electrical power (constant) drains the SoC linearly from start_soc
    soc = 1.0 - hover_electrical_energy(t) / P.pack_energy_j
    cell = blast.model_class(model)()
    cell.update_battery_state(t, soc, np.full(t.size, 25.0))
    np.testing.assert_allclose(first.battery_fade, 1 - cell.outputs["q"][-1], rtol=1e-6)
    np.testing.assert_allclose(first.damage.battery, first.battery_fade / 0.2, rtol=1e-12)
    # from the stored state, a second flight continues the same model object's history
    second = PhysicalAging(battery_model=model, pack_state=json.dumps(first.pack_state)).assess(f, t, TABLE1)
    cell.update_battery_state(t, soc, np.full(t.size, 25.0))
    np.testing.assert_allclose(second.pack_state["outputs"]["q"], cell.outputs["q"][-1], rtol=1e-12)
    assert 0 < second.battery_fade < first.battery_fade  # a power law in time: the second flight fades less
    # the swarm never calls it: the objective is the closed form's whatever the battery model
    swarm = PhysicalAging(battery_model=model)
    np.testing.assert_allclose(swarm.objective(f[:, None, :], np.full((1, t.size), 0.5) * np.r_[1, [2] * 239, 1],
                                               TABLE1), PhysicalAging().objective(
        f[:, None, :], np.full((1, t.size), 0.5) * np.r_[1, [2] * 239, 1], TABLE1), rtol=1e-12)
