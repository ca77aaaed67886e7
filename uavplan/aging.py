"""Aging (f5, eq. 9): the fraction of an airframe's life one mission uses, per component, by Palmgren-Miner.

Components (``COMPONENTS``), each a life fraction (damage; 1 = end of life):

- ``arm1`` .. ``arm4``: arm-root bending fatigue. Stress sigma_i = l f_i / Z from rotor i's thrust; the history,
  padded with zero at both ends for the ground-air-ground cycle, is rainflow-counted (ASTM E1049, the
  ``rainflow`` package) and summed on an S-N line without cut-off, D = sum_j n_j (dsigma_j / dsigma_C)^m / N_C.
- ``bearing1`` .. ``bearing4``: motor bearings, ISO 281 basic rating life L10 = (C / P)^3 10^6 revolutions with
  the rotor thrust as the load P: D = integral of (w_i / 2 pi) (f_i / C)^3 dt / 10^6.
- ``battery``: Xu et al. 2018's degradation model (IEEE Trans. Smart Grid 9(2), 1131-1140). A mission adds the
  linearised degradation f_d = S_delta(delta) S_sigma(sigma_mean) S_T(T) + k_t t_f S_sigma S_T (one cycle of
  depth delta = electrical energy / pack energy at the mean state of charge, plus calendar aging over the
  flight); rest between missions adds k_t t_rest S_sigma(sigma_rest) S_T(T_rest) (``calendar_degradation``, the
  ledger's recorded times). f_d is additive; the capacity fade is Xu's non-linear curve of the sum,
  L = 1 - alpha_sei e^(-beta_sei f_d) - (1 - alpha_sei) e^(-f_d) (``capacity_fade``), the state of health 1 - L.
  The mission's damage is the fade it adds from the pack's f0, L(f0 + f_d) - L(f0), over the fade at end of life
  (1 - end_of_life_capacity). Coefficients per chemistry (``BATTERY_CHEMISTRIES``): NMC (default; Schmalstieg
  et al. 2014 re-expressed in Xu's form) or Xu's own LMO fit. BLAST-Lite (``uavplan.blast``) may replace it in
  ``assess`` and in the ledger, never in the swarm.
- ``exposure``: airframe exposure (electronics, adhesives, finish): flight time over a rated exposure life.

Environment, multiplicative: Arrhenius on temperature and Peck on humidity (above the reference humidity)
scale ``exposure``; the ISO 9223 corrosivity category scales ``exposure``, the arms (corrosion fatigue) and the
bearings (contamination); the battery has its own temperature stress (Xu et al.).

In the swarm (``objective``) every particle is scored at once. The rainflow count is replaced there by a
vectorised surrogate that is exact for one ground-air-ground cycle plus any number of simple excursions (see
``_fatigue_surrogate``); the exported figure (``assess``) is the exact count on the dense certification grid.
f5 itself is normalised: each component group's damage is divided by its damage in a reference mission (hover
for ``reference_hover_s`` in the standard environment), weighted by 1 / (1 - accumulated damage) so that worn
parts count for more, and the four groups (arms, bearings, battery, exposure) are averaged. A 60 s hover on a
new airframe in the standard environment scores 1.

Every coefficient is a field of :class:`AgingParameters` with its unit and source in ``FIELD_DOCS``.
"""

from __future__ import annotations

import functools
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import kernels
from ._validation import Interval, Options, check_params
from .airframe import Airframe
from .errors import MissionError

Array = NDArray[np.float64]

BOLTZMANN_EV_K = 8.617333262e-5
CELSIUS_K = 273.15
CORROSIVITY = ("C1", "C2", "C3", "C4", "C5", "CX")
COMPONENTS = ("arm1", "arm2", "arm3", "arm4", "bearing1", "bearing2", "bearing3", "bearing4", "battery",
              "exposure")
GROUPS = ("arm", "bearing", "battery", "exposure")
WEAR_STEP = 0.01
"""Wear feeds back into planning in steps of 1 % of life: between steps the same mission and seed give the
same plan, so accumulated wear changes plans when it matters, not at every recorded mission."""
_POS = Interval(float, 0.0, None, closed="neither")
_NONNEG = Interval(float, 0.0, None, closed="left")


def _p(default: float, unit: str, doc: str, rng: Interval = _POS) -> Any:
    return field(default=default, metadata={"unit": unit, "doc": doc, "range": rng})


@dataclass(frozen=True)
class AgingParameters:
    """Coefficients of the aging model; defaults are for the Table 1 airframe (0.65 kg, 0.232 m arms) with a
    10 x 8 mm CFRP tube arm, 4 x 9 x 4 mm motor bearings and a 3S 2200 mAh LiPo pack. See ``FIELD_DOCS``."""

    arm_section_modulus_m3: float = _p(
        5.80e-8, "m^3", "elastic section modulus Z of the arm root; pi (D^4 - d^4) / (32 D) for a 10 x 8 mm tube",
        Interval(float, 1e-11, 1e-3))
    sn_detail_category_pa: float = _p(
        36e6, "Pa", "stress range dsigma_C at N_C cycles; 36 MPa is the lowest detail category of EN 1993-1-9 "
                    "(a conservative stand-in for a clamped arm root: fit it to the arm's own test data)",
        Interval(float, 1e6, 1e10))
    sn_cycles_at_category: float = _p(2e6, "cycles", "N_C, the cycle count of the detail category (EN 1993-1-9)",
        Interval(float, 1e3, 1e10))
    sn_slope: float = _p(3.0, "1", "S-N slope m, no cut-off (EN 1993-1-9, DNV-RP-C203 for m = 3)",
                         Interval(float, 1.0, 20.0))
    bearing_dynamic_load_n: float = _p(
        624.0, "N", "basic dynamic load rating C of a motor bearing (a 4 x 9 x 4 mm deep-groove ball bearing, "
                    "manufacturers' catalogues), ISO 281",
        Interval(float, 1.0, 1e7))
    bearing_life_exponent: float = _p(3.0, "1", "ISO 281 life exponent p (3 for ball bearings)",
                                      Interval(float, 1.0, 10.0))
    pack_energy_j: float = _p(87_912.0, "J", "battery pack energy: 11.1 V x 2.2 Ah x 3600 s/h (3S 2200 mAh)",
        Interval(float, 10.0, 1e9))
    drive_efficiency: float = _p(0.70, "1", "electrical-to-shaft efficiency of motor and ESC (0.6-0.8 typical for "
                                            "small BLDC drives)",
        Interval(float, 0.05, 1.0))
    avionics_power_w: float = _p(5.0, "W", "electrical power of flight controller, radio and sensors",
        Interval(float, 0.0, 1e4))
    start_soc: float = _p(1.0, "1", "state of charge at take-off",
        Interval(float, 0.01, 1.0))
    battery_kd1: float = _p(1.5637e4, "1", "cycle-depth stress k_d1 of Xu's S_delta = 1 / (k_d1 delta^k_d2 + k_d3); "
                                       "NMC: fitted to Schmalstieg et al. 2014 (see BATTERY_CHEMISTRIES)",
        Interval(float, 1e-3, 1e9))
    battery_kd2: float = _p(-1.905, "1", "cycle-depth stress k_d2 (NMC fit; Xu et al. 2018: -0.501 for LMO)",
                            Interval(float, -5.0, 0.0, "neither"))
    battery_kd3: float = _p(-8.156e3, "1", "cycle-depth stress k_d3 (NMC fit; Xu et al.: -1.23e5 for LMO)",
        Interval(float, -1e9, 0.0))
    battery_k_temperature: float = _p(0.07848, "1/K", "temperature stress k_T of S_T = exp(k_T (T - T_ref) T_ref / T) "
                                                      "= Arrhenius with E_a / R = k_T T_ref^2; NMC: E_a / R = 6976 K "
                                                      "(Schmalstieg et al. 2014), Xu et al.: 0.0693 for LMO",
        Interval(float, 0.0, 10.0))
    battery_reference_temperature_c: float = _p(25.0, "degC", "T_ref of the temperature stress (Xu et al.)",
                                                Interval(float, -60.0, 80.0))
    battery_k_soc: float = _p(1.153, "1", "state-of-charge stress k_sigma of S_sigma = exp(k_sigma (sigma - "
                                          "sigma_ref)); NMC: fitted to Schmalstieg et al.'s calendar rate, linear in "
                                          "the open-circuit voltage, over SoC 0.1-1; Xu et al.: 1.04 for LMO",
        Interval(float, 0.0, 100.0))
    battery_reference_soc: float = _p(0.5, "1", "sigma_ref of the state-of-charge stress (Xu et al.)",
                                      Interval(float, 0.0, 1.0))
    battery_calendar_per_s: float = _p(1.328e-10, "1/s", "calendar aging k_t of S_t = k_t t; NMC: fitted to "
                                                         "Schmalstieg et al.; Xu et al.: 4.14e-10 for LMO",
        Interval(float, 0.0, 1e-5))
    battery_alpha_sei: float = _p(0.1144, "1", "SEI film share alpha_sei of the capacity loss, Xu et al.'s L = 1 - "
                                               "alpha e^(-beta f_d) - (1 - alpha) e^(-f_d); NMC fit; Xu et al.: "
                                               "5.75e-2 for LMO", Interval(float, 0.0, 1.0, closed="left"))
    battery_beta_sei: float = _p(43.40, "1", "SEI film rate beta_sei (NMC fit; Xu et al.: 121 for LMO)",
        Interval(float, 1e-3, 1e4))
    battery_end_of_life_capacity: float = _p(0.8, "1", "remaining capacity at end of life (industry convention)",
                                             Interval(float, 0.0, 1.0, closed="neither"))
    rated_exposure_life_s: float = _p(3.6e6, "s", "airframe exposure life at standard conditions, 1000 flight "
                                                  "hours (an assumed manufacturer rating; no public source)",
        Interval(float, 1.0, 1e10))
    activation_energy_ev: float = _p(0.7, "eV", "Arrhenius activation energy (JEDEC JEP122 typical 0.7 eV)",
        Interval(float, 0.01, 5.0))
    peck_exponent: float = _p(3.0, "1", "Peck humidity exponent n (Peck 1986: about 3)",
        Interval(float, 0.0, 20.0))
    reference_temperature_c: float = _p(25.0, "degC", "reference temperature of the Arrhenius factor",
                                        Interval(float, -60.0, 80.0))
    reference_humidity_pct: float = _p(50.0, "%", "reference relative humidity of the Peck factor",
                                       Interval(float, 1.0, 100.0))
    corrosivity_c1: float = _p(0.8, "1", "factor for ISO 9223 category C1 (very low); the factors are an "
                                         "engineering judgement, C2 = 1 is the reference",
        Interval(float, 0.01, 100.0))
    corrosivity_c2: float = _p(1.0, "1", "factor for C2 (low)",
        Interval(float, 0.01, 100.0))
    corrosivity_c3: float = _p(1.3, "1", "factor for C3 (medium)",
        Interval(float, 0.01, 100.0))
    corrosivity_c4: float = _p(1.7, "1", "factor for C4 (high)",
        Interval(float, 0.01, 100.0))
    corrosivity_c5: float = _p(2.2, "1", "factor for C5 (very high)",
        Interval(float, 0.01, 100.0))
    corrosivity_cx: float = _p(3.0, "1", "factor for CX (extreme: offshore, salt spray)",
        Interval(float, 0.01, 100.0))
    reference_hover_s: float = _p(60.0, "s", "duration of the reference hover mission that normalises f5",
        Interval(float, 1.0, 86400.0))
    derate_headroom_per_damage: float = _p(
        0.5, "1", "share of the torque headroom above hover (tau_max - tau_hover) withdrawn per unit of the worst "
                  "arm or bearing damage (a uavplan rule, not a standard)", Interval(float, 0.0, 1.0))
    retire_damage: float = _p(1.0, "1", "damage at which a component is worn out and the airframe refused",
                              Interval(float, 0.0, 1.0, closed="right"))

    def __post_init__(self) -> None:
        check_params("AgingParameters", asdict(self), {f.name: f.metadata["range"] for f in fields(self)})
        for f in fields(self):  # plain floats, so that equality and hashing are exact
            object.__setattr__(self, f.name, float(getattr(self, f.name)))
        if self.battery_kd1 + self.battery_kd3 <= 0:
            raise MissionError("AgingParameters: battery_kd1 + battery_kd3 must be > 0 so that a full cycle has a "
                               f"finite positive stress; got {self.battery_kd1 + self.battery_kd3:g}")

    @classmethod
    def for_chemistry(cls, chemistry: str, **overrides: float) -> AgingParameters:
        """The defaults with the battery coefficients of ``chemistry`` (``CHEMISTRIES``), then ``overrides``."""
        if chemistry not in BATTERY_CHEMISTRIES:
            raise MissionError(f"battery chemistry must be one of {', '.join(CHEMISTRIES)}, got {chemistry!r}")
        return cls(**{**BATTERY_CHEMISTRIES[chemistry], **overrides})

    def with_chemistry(self, chemistry: str) -> AgingParameters:
        """These parameters with the battery coefficients of ``chemistry``."""
        if chemistry not in BATTERY_CHEMISTRIES:
            raise MissionError(f"battery chemistry must be one of {', '.join(CHEMISTRIES)}, got {chemistry!r}")
        return replace(self, **BATTERY_CHEMISTRIES[chemistry])

    def corrosivity_factor(self, category: str) -> float:
        return float(getattr(self, f"corrosivity_{category.lower()}"))

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


BATTERY_FIELDS = ("battery_kd1", "battery_kd2", "battery_kd3", "battery_k_temperature",
                  "battery_reference_temperature_c", "battery_k_soc", "battery_reference_soc", "battery_calendar_per_s",
                  "battery_alpha_sei", "battery_beta_sei")
BATTERY_CHEMISTRIES: dict[str, dict[str, float]] = {
    # Schmalstieg, Kaebitz, Ecker, Sauer, "A holistic aging model for Li(NiMnCo)O2 based 18650 lithium-ion
    # batteries", J. Power Sources 257 (2014) 325-334, doi:10.1016/j.jpowsour.2014.02.012 (Sanyo UR18650E,
    # NMC111 / graphite): calendar loss alpha(V, T) t^0.75 with alpha = (7.543 V - 23.75) 1e6 exp(-6976 K / T) per
    # day^0.75; cycle loss beta sqrt(Q) with beta = 7.348e-3 (V_rms - 3.667)^2 + 7.6e-4 + 4.081e-3 DoD per sqrt(Ah)
    # at 35 degC (2.15 Ah cell). Re-expressed in Xu et al.'s form by least squares (tools/bench/aging.py prints
    # the fit): alpha_sei, beta_sei, k_t on the calendar curve at 25 degC, 50 % SoC over two years together with
    # the cycle curves at depths 5-100 % (window centred on 50 % SoC) up to 35 % loss (RMS 0.37 %, largest
    # 1.5 % of capacity); S_delta fitted to the per-cycle rates over those depths (within 16 %); k_T from the
    # activation energy E_a / R = 6976 K; k_sigma from alpha's open-circuit voltage dependence (within 11 % over
    # SoC 0.1-1). LiPo drone packs are LCO / NMC cathodes on graphite: no public fit of LiPo packs in Xu's form
    # exists that we know of, so this is the default.
    "nmc": {"battery_kd1": 1.5637e4, "battery_kd2": -1.905, "battery_kd3": -8.156e3, "battery_k_temperature": 0.07848,
            "battery_reference_temperature_c": 25.0, "battery_k_soc": 1.153, "battery_reference_soc": 0.5,
            "battery_calendar_per_s": 1.328e-10, "battery_alpha_sei": 0.1144, "battery_beta_sei": 43.40},
    # Xu, Oudalov, Ulbig, Andersson, Kirschen, "Modeling of lithium-ion battery degradation for cell life
    # assessment", IEEE Trans. Smart Grid 9(2) (2018) 1131-1140, doi:10.1109/TSG.2016.2578950: their fit to LMO
    # cells (uavplan's battery model before issue 25)
    "lmo": {"battery_kd1": 1.40e5, "battery_kd2": -0.501, "battery_kd3": -1.23e5, "battery_k_temperature": 0.0693,
            "battery_reference_temperature_c": 25.0, "battery_k_soc": 1.04, "battery_reference_soc": 0.5,
            "battery_calendar_per_s": 4.14e-10, "battery_alpha_sei": 5.75e-2, "battery_beta_sei": 121.0},
}
"""Battery coefficients per chemistry, for :meth:`AgingParameters.for_chemistry`; the defaults are ``nmc``."""
CHEMISTRIES = tuple(BATTERY_CHEMISTRIES)


FIELD_DOCS: dict[str, tuple[str, str]] = {f.name: (f.metadata["unit"], f.metadata["doc"])
                                          for f in fields(AgingParameters)}
"""(unit, description and source) of every AgingParameters field."""


@dataclass(frozen=True)
class Environment:
    """Ambient conditions of a mission: air temperature (degC), relative humidity (%), ISO 9223 corrosivity."""

    temperature_c: float = 25.0
    relative_humidity_pct: float = 50.0
    corrosivity: str = "C2"

    _constraints: ClassVar[dict[str, Interval | Options]] = {
        "temperature_c": Interval(float, -60.0, 80.0), "relative_humidity_pct": Interval(float, 0.0, 100.0),
        "corrosivity": Options(CORROSIVITY)}

    def __post_init__(self) -> None:
        check_params("Environment", asdict(self), self._constraints)


STANDARD_ENVIRONMENT = Environment()
"""25 degC, 50 % relative humidity, C2: every environment factor is 1 here with the default parameters."""


def environment_factors(env: Environment, p: AgingParameters) -> dict[str, float]:
    """Multiplicative acceleration factors of ``env`` relative to the reference conditions (1 = reference)."""
    t_k, t_ref = env.temperature_c + CELSIUS_K, p.reference_temperature_c + CELSIUS_K
    arrhenius = math.exp(p.activation_energy_ev / BOLTZMANN_EV_K * (1.0 / t_ref - 1.0 / t_k))
    peck = max(env.relative_humidity_pct / p.reference_humidity_pct, 1.0) ** p.peck_exponent
    battery_t = float(battery_temperature_stress(env.temperature_c, p))
    return {"arrhenius": arrhenius, "peck": peck, "corrosivity": p.corrosivity_factor(env.corrosivity),
            "battery_temperature": battery_t}


# ---- the battery: Xu et al. 2018's degradation and fade, in closed form -------------------------------------------
def battery_temperature_stress(temperature_c: ArrayLike, p: AgingParameters) -> Array:
    """Xu et al.'s S_T = exp(k_T (T - T_ref) T_ref / T) (T in K): 1 at T_ref."""
    t_k, t_ref = np.asarray(temperature_c, float) + CELSIUS_K, p.battery_reference_temperature_c + CELSIUS_K
    return np.asarray(np.exp(p.battery_k_temperature * (t_k - t_ref) * t_ref / t_k))


def soc_stress(soc: ArrayLike, p: AgingParameters) -> Array:
    """Xu et al.'s S_sigma = exp(k_sigma (sigma - sigma_ref)): 1 at sigma_ref."""
    return np.asarray(np.exp(p.battery_k_soc * (np.asarray(soc, float) - p.battery_reference_soc)))


def cycle_degradation(dod: ArrayLike, mean_soc: ArrayLike, temperature_c: ArrayLike, p: AgingParameters) -> Array:
    """Linearised degradation f_d of one cycle (a discharge of depth ``dod`` and the charge back), Xu et al.:
    S_delta(delta) S_sigma(mean SoC) S_T(T) with S_delta = 1 / (k_d1 delta^k_d2 + k_d3); beyond a full cycle
    (infeasible candidates only) proportional to the depth."""
    dod = np.asarray(dod, float)
    d = np.clip(dod, 1e-12, 1.0)
    s_dod = 1.0 / (p.battery_kd1 * d ** p.battery_kd2 + p.battery_kd3) * np.maximum(dod / d, 1.0)
    return np.asarray(s_dod * soc_stress(mean_soc, p) * battery_temperature_stress(temperature_c, p))


def calendar_degradation(duration_s: ArrayLike, soc: ArrayLike, temperature_c: ArrayLike,
                         p: AgingParameters) -> Array:
    """Linearised calendar degradation over ``duration_s`` at state of charge ``soc`` and ``temperature_c``,
    Xu et al.: k_t t S_sigma(soc) S_T(T)."""
    return np.asarray(p.battery_calendar_per_s * np.asarray(duration_s, float) * soc_stress(soc, p)
                      * battery_temperature_stress(temperature_c, p))


def capacity_fade(f_d: ArrayLike, p: AgingParameters) -> Array:
    """Xu et al.'s capacity fade of a pack with linearised degradation f_d (additive over cycles and time):
    L = 1 - alpha_sei e^(-beta_sei f_d) - (1 - alpha_sei) e^(-f_d) (fraction of the rated capacity). The SEI term
    is the fast early fade."""
    f = np.asarray(f_d, float)
    a, b = p.battery_alpha_sei, p.battery_beta_sei
    return np.asarray(-a * np.expm1(-b * f) - (1.0 - a) * np.expm1(-f))


def fade_increment(f0: ArrayLike, df: ArrayLike, p: AgingParameters) -> Array:
    """L(f0 + df) - L(f0) without cancellation: alpha e^(-beta f0) (1 - e^(-beta df)) + (1 - alpha) e^(-f0)
    (1 - e^(-df))."""
    f0, df = np.asarray(f0, float), np.asarray(df, float)
    a, b = p.battery_alpha_sei, p.battery_beta_sei
    return np.asarray(-a * np.exp(-b * f0) * np.expm1(-b * df) - (1.0 - a) * np.exp(-f0) * np.expm1(-df))


def degradation_at_fade(fade: float, p: AgingParameters) -> float:
    """The f_d at which :func:`capacity_fade` reaches ``fade`` (its inverse; fade in [0, 1))."""
    if not 0.0 <= fade < 1.0:
        raise MissionError(f"capacity fade must be in [0, 1), got {fade!r}")
    from scipy.optimize import brentq

    if fade == 0.0:
        return 0.0
    return float(brentq(lambda x: float(capacity_fade(x, p)) - fade, 0.0, 60.0, xtol=1e-15, rtol=1e-13))


def state_of_health(f_d: ArrayLike, p: AgingParameters) -> Array:
    """Capacity left, fraction of rated: 1 - L(f_d)."""
    return np.asarray(1.0 - capacity_fade(f_d, p))


@dataclass(frozen=True)
class DutyCycle:
    """A pack's day: ``flights_per_day`` flights of depth ``dod`` lasting ``flight_time_s`` from ``start_soc``,
    each charged back at ``charge_c_rate`` (1/h) just before the next flight, the pack resting in between at
    ``rest_soc`` (None: at its post-flight SoC, start_soc - dod) and ``temperature_c`` throughout."""

    dod: float
    flight_time_s: float
    flights_per_day: float = 6.0
    temperature_c: float = 25.0
    rest_soc: float | None = None
    start_soc: float = 1.0
    charge_c_rate: float = 1.0

    _constraints: ClassVar[dict[str, Interval | Options]] = {
        "dod": Interval(float, 0.0, 1.0), "flight_time_s": _NONNEG, "flights_per_day": _NONNEG,
        "temperature_c": Interval(float, -60.0, 80.0), "start_soc": Interval(float, 0.0, 1.0),
        "charge_c_rate": _POS}

    def __post_init__(self) -> None:
        check_params("DutyCycle", asdict(self), self._constraints)
        if self.rest_soc is not None and self.rest_soc not in Interval(float, 0.0, 1.0):
            raise MissionError(f"DutyCycle: rest_soc must be in [0, 1], got {self.rest_soc!r}")
        busy = self.flights_per_day * (self.flight_time_s + self.dod / self.charge_c_rate * 3600.0)
        if busy > 86400.0:
            raise MissionError(f"DutyCycle: {self.flights_per_day:g} flights of {self.flight_time_s:g} s and their "
                               f"charges take {busy / 3600:.1f} h, more than a day")

    def daily_degradation(self, p: AgingParameters) -> float:
        """f_d per day: each flight's cycle (mean SoC start - dod / 2) and calendar aging over the flight and its
        charge, plus calendar aging at rest for the rest of the day."""
        n, t = self.flights_per_day, self.temperature_c
        mean = self.start_soc - 0.5 * self.dod
        busy = self.flight_time_s + self.dod / self.charge_c_rate * 3600.0
        rest = self.start_soc - self.dod if self.rest_soc is None else self.rest_soc
        return float(n * (cycle_degradation(self.dod, mean, t, p) + calendar_degradation(busy, mean, t, p))
                     + calendar_degradation(86400.0 - n * busy, rest, t, p))


def forecast_fade(days: ArrayLike, duty: DutyCycle, p: AgingParameters, f0: float = 0.0) -> Array:
    """Capacity fade after ``days`` of ``duty`` (fraction), from a pack at degradation ``f0``: L(f0 + days f_day)."""
    return capacity_fade(f0 + np.asarray(days, float) * duty.daily_degradation(p), p)


# ---- accumulated damage ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Damage:
    """Life fraction per component (``COMPONENTS``; 1 = end of life). Adds with ``+`` (Palmgren-Miner)."""

    arm: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    bearing: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    battery: float = 0.0
    exposure: float = 0.0

    def __add__(self, other: Damage) -> Damage:
        return Damage.from_dict({k: a + b for (k, a), b in zip(self.to_dict().items(), other.to_dict().values(),
                                                               strict=True)})

    def to_dict(self) -> dict[str, float]:
        return {**{f"arm{i + 1}": float(v) for i, v in enumerate(self.arm)},
                **{f"bearing{i + 1}": float(v) for i, v in enumerate(self.bearing)},
                "battery": float(self.battery), "exposure": float(self.exposure)}

    @classmethod
    def from_dict(cls, d: Mapping[str, float]) -> Damage:
        return cls(arm=tuple(float(d[f"arm{i}"]) for i in range(1, 5)),  # type: ignore[arg-type]
                   bearing=tuple(float(d[f"bearing{i}"]) for i in range(1, 5)),  # type: ignore[arg-type]
                   battery=float(d["battery"]), exposure=float(d["exposure"]))

    def quantised(self, step: float) -> Damage:
        """Every component rounded down to a multiple of ``step`` (what planning uses: see ``WEAR_STEP``)."""
        return Damage.from_dict({k: math.floor(v / step + 1e-9) * step for k, v in self.to_dict().items()})

    @property
    def structural(self) -> float:
        """Worst arm or bearing damage: what derates the airframe."""
        return max(*self.arm, *self.bearing)

    @property
    def worst(self) -> tuple[str, float]:
        """(component, damage) of the most worn component."""
        d = self.to_dict()
        k = max(d, key=d.__getitem__)
        return k, d[k]

    def group_weights(self) -> dict[str, Array]:
        """1 / (1 - damage) per component: what a unit of new damage costs relative to the remaining life."""
        def w(x: Any) -> Array:
            return np.asarray(1.0 / (1.0 - np.minimum(np.asarray(x, float), 0.999)))
        return {"arm": w(self.arm), "bearing": w(self.bearing), "battery": w(self.battery),
                "exposure": w(self.exposure)}


# ---- the models --------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class AgingAssessment:
    """The exact aging figures of one trajectory (dense grid, rainflow counting)."""

    damage: Damage
    f5: float
    """Normalised objective (see the module docstring); the swarm's surrogate approximates this."""
    flight_time_s: float
    arm_cycles: tuple[float, float, float, float]
    """Rainflow cycle count of each arm's stress history (half cycles count 0.5), ground-air-ground included."""
    max_stress_range_pa: float
    electrical_energy_j: float
    depth_of_discharge: float
    bearing_revolutions: tuple[float, float, float, float]
    factors: dict[str, float]
    battery_degradation: float = 0.0
    """Xu et al.'s linearised degradation f_d of this mission (additive: a pack's fade is L of the sum)."""
    battery_fade: float = 0.0
    """Capacity fade of this mission, fraction of rated: L(f0 + f_d) - L(f0) from the pack's f0 (Xu), or the
    BLAST-Lite model's fade over the flight."""
    pack_state: dict[str, Any] | None = None
    """The BLAST-Lite pack state after the flight (``battery_model`` 'blast:...'), else None."""

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["damage"] = self.damage.to_dict()
        return out


class AgingModel(ABC):
    """f5 of candidate trajectories from their rotor thrust histories."""

    name: str

    @abstractmethod
    def objective(self, rotor_thrusts_n: Array, dt_weights_s: Array, airframe: Airframe) -> Array:
        """rotor_thrusts_n (4, B, M) on the sample grid; dt_weights_s (B, M) quadrature weights in s (each row
        sums to t_f). Returns f5 (B,), the swarm's figure."""

    @abstractmethod
    def assess(self, rotor_thrusts_n: ArrayLike, t_s: ArrayLike, airframe: Airframe) -> AgingAssessment:
        """The exact figures of one trajectory: rotor_thrusts_n (4, n) at times t_s (n,), increasing."""

    def settings(self) -> dict[str, Any]:
        return {"name": self.name}


@dataclass(frozen=True)
class PhysicalAging(AgingModel):
    """Arm fatigue, bearing wear, battery and exposure aging (module docstring), in ``environment``, on an
    airframe that has already accumulated ``wear``."""

    parameters: AgingParameters = field(default_factory=AgingParameters)
    environment: Environment = STANDARD_ENVIRONMENT
    wear: Damage = field(default_factory=Damage)
    name: str = "physical"
    pack_degradation: float = 0.0
    """Xu's f_d the flying pack has accumulated (0: new); its fade increments start from there."""
    battery_model: str = "xu"
    """'xu' (the closed form, also in the swarm) or 'blast:<BLAST-Lite model>' for ``assess`` only."""
    pack_state: str | None = None
    """JSON of the pack's BLAST-Lite state (:meth:`uavplan.blast.BlastPack.state`) for ``assess``; None: new."""

    # ---- component damage, vectorised over leading axes ----------------------------------------------------
    @functools.cached_property
    def factors(self) -> dict[str, float]:
        """Environment factors of this model's environment (see :func:`environment_factors`)."""
        return environment_factors(self.environment, self.parameters)

    def _stress_scale(self, af: Airframe) -> float:
        """(stress per newton of thrust / dsigma_C)^m / N_C, times the corrosivity factor: damage per N^m."""
        p = self.parameters
        return (af.arm_m / p.arm_section_modulus_m3 / p.sn_detail_category_pa) ** p.sn_slope \
            / p.sn_cycles_at_category * self.factors["corrosivity"]

    def _bearing_scale(self) -> float:
        """Bearing damage per unit of integral of w f^p dt: the corrosivity factor over 2 pi C^p 10^6."""
        p = self.parameters
        return float(self.factors["corrosivity"] / (2.0 * math.pi * p.bearing_dynamic_load_n ** p.bearing_life_exponent
                                                    * 1e6))

    def _bearing_and_energy(self, f: Array, dt: Array, af: Airframe) -> tuple[Array, Array]:
        """f (4, ..., M), dt (..., M) -> bearing damage (4, ...) and electrical energy J (...).

        Bearing: (w / 2 pi) (f / C)^p / 10^6 revolutions-weighted; shaft power tau w = k f w over the drive
        efficiency plus avionics. The rotor speed w = sqrt(f / b) is shared by both."""
        p = self.parameters
        fp = np.maximum(f, 0.0)
        w = np.sqrt(fp * (1.0 / af.thrust_coef_ns2))
        fw = fp * w
        if p.bearing_life_exponent == 3.0:
            brg = fw * fp * fp
        else:
            brg = w * fp**p.bearing_life_exponent
        bearing = np.sum(brg * dt, axis=-1) * self._bearing_scale()
        shaft = np.sum(fw, axis=0) * af.torque_ratio_m
        energy = np.sum((shaft * (1.0 / p.drive_efficiency) + p.avionics_power_w) * dt, axis=-1)
        return np.asarray(bearing), np.asarray(energy)

    def _battery(self, energy_j: Array, t_f: Array) -> tuple[Array, Array, Array]:
        """(damage, depth of discharge, f_d) from the mission's electrical energy and flight time: Xu's f_d of one
        cycle of that depth at the flight's mean SoC plus calendar aging over the flight, then the damage as the
        capacity fade it adds to the pack, L(f0 + f_d) - L(f0), over the fade at end of life."""
        p = self.parameters
        dod = np.asarray(energy_j, float) / p.pack_energy_j
        soc = np.clip(p.start_soc - 0.5 * dod, 0.0, 1.0)
        s_t = self.factors["battery_temperature"]  # the battery at air temperature
        f_d = (cycle_degradation(dod, soc, p.battery_reference_temperature_c, p)
               + calendar_degradation(t_f, soc, p.battery_reference_temperature_c, p)) * s_t
        fade = fade_increment(self.pack_degradation, f_d, p)
        return fade / (1.0 - p.battery_end_of_life_capacity), dod, np.asarray(f_d)

    def _exposure(self, t_f: Array) -> Array:
        fac = self.factors
        return np.asarray(t_f, float) * fac["arrhenius"] * fac["peck"] * fac["corrosivity"] \
            / self.parameters.rated_exposure_life_s

    # ---- normalisation -------------------------------------------------------------------------------------
    def references(self, af: Airframe) -> dict[str, float]:
        """Damage per group of the reference mission: a new airframe hovering reference_hover_s in the standard
        environment (one ground-air-ground cycle per arm)."""
        last = self.__dict__.get("_last_references")  # the swarm asks for one airframe's, batch after batch
        if last is not None and last[0] is af:
            return last[1]  # type: ignore[no-any-return]
        key = (self.parameters, af)
        if key not in _REF_CACHE:
            _REF_CACHE[key] = _references(replace(self, environment=STANDARD_ENVIRONMENT, wear=Damage(),
                                                  pack_degradation=0.0, battery_model="xu", pack_state=None), af)
        self.__dict__["_last_references"] = (af, _REF_CACHE[key])  # frozen: the instance's dict, as cached_property
        return _REF_CACHE[key]

    @functools.cached_property
    def _group_weights(self) -> dict[str, Array]:
        return self.wear.group_weights()

    def _f5(self, arm: Array, bearing: Array, battery: Array, exposure: Array, af: Airframe) -> Array:
        """arm, bearing (4, ...) and battery, exposure (...) damages -> normalised f5 (...)."""
        ref, w = self.references(af), self._group_weights
        wa = w["arm"].reshape((4,) + (1,) * (np.ndim(arm) - 1))
        wb = w["bearing"].reshape((4,) + (1,) * (np.ndim(bearing) - 1))
        return np.asarray(0.25 * (np.max(wa * arm, axis=0) / ref["arm"] + np.max(wb * bearing, axis=0) / ref["bearing"]
                                  + w["battery"] * battery / ref["battery"]
                                  + w["exposure"] * exposure / ref["exposure"]))

    # ---- the AgingModel interface --------------------------------------------------------------------------
    def objective(self, rotor_thrusts_n: Array, dt_weights_s: Array, airframe: Airframe) -> Array:
        return self._objective(rotor_thrusts_n, dt_weights_s, airframe, compiled=False)

    def compiled_objective(self, rotor_thrusts_n: Array, dt_weights_s: Array, airframe: Airframe) -> Array:
        """:meth:`objective` with the surrogate and the bearing and energy integrals by the compiled kernels
        (:func:`uavplan.kernels.fatigue_surrogate`, :func:`uavplan.kernels.bearing_and_energy`): the same figures
        to round-off (the swarm's, when the evaluator runs compiled)."""
        return self._objective(rotor_thrusts_n, dt_weights_s, airframe, compiled=True)

    def _objective(self, rotor_thrusts_n: Array, dt_weights_s: Array, airframe: Airframe, compiled: bool) -> Array:
        f = np.asarray(rotor_thrusts_n, float)
        dt = np.asarray(dt_weights_s, float)
        t_f = dt.sum(axis=-1)
        m = self.parameters.sn_slope
        if compiled and kernels.AVAILABLE and f.ndim == 3:
            p, af = self.parameters, airframe
            fc, dtc = np.ascontiguousarray(f), np.ascontiguousarray(dt)
            arm = kernels.fatigue_surrogate(fc.reshape(-1, f.shape[-1]), m).reshape(f.shape[:-1]) \
                * self._stress_scale(af)
            brg, energy = kernels.bearing_and_energy(fc, dtc, 1.0 / af.thrust_coef_ns2, p.bearing_life_exponent,
                                                     af.torque_ratio_m, 1.0 / p.drive_efficiency, p.avionics_power_w)
            bearing = brg * self._bearing_scale()
        else:
            arm = _fatigue_surrogate(f, m) * self._stress_scale(airframe)
            bearing, energy = self._bearing_and_energy(f, dt, airframe)
        battery, _, _ = self._battery(energy, t_f)
        return self._f5(arm, bearing, battery, self._exposure(t_f), airframe)

    def assess(self, rotor_thrusts_n: ArrayLike, t_s: ArrayLike, airframe: Airframe) -> AgingAssessment:
        import rainflow

        f = np.asarray(rotor_thrusts_n, float)
        t = np.asarray(t_s, float)
        if f.ndim != 2 or f.shape[0] != 4 or t.shape != f.shape[1:] or t.size < 2 or np.any(np.diff(t) <= 0):
            raise MissionError(f"assess needs rotor thrusts (4, n) and increasing times (n,), n >= 2; got "
                               f"{f.shape} and {t.shape}")
        dt = _trapezoid_weights(t)
        p, t_f = self.parameters, float(t[-1] - t[0])
        scale = self._stress_scale(airframe)
        stress_per_n = airframe.arm_m / p.arm_section_modulus_m3
        arm, cycles, max_range = [], [], 0.0
        for i in range(4):
            series = np.concatenate(([0.0], f[i], [0.0]))
            if kernels.AVAILABLE:  # the package's count, compiled (the same figures bit for bit: a test)
                total, n_cycles, top = kernels.rainflow(series, float(p.sn_slope))
            else:
                counted = rainflow.count_cycles(series)
                total = sum(n * r**p.sn_slope for r, n in counted)
                n_cycles = float(sum(n for _, n in counted))
                top = max((r for r, _ in counted), default=0.0)
            arm.append(scale * total)
            cycles.append(float(n_cycles))
            max_range = max(max_range, top * stress_per_n)
        bearing, energy_a = self._bearing_and_energy(f, dt, airframe)
        energy = float(energy_a)
        battery, dod, f_d = self._battery(np.asarray(energy), np.asarray(t_f))
        fade, pack_state = float(battery) * (1.0 - p.battery_end_of_life_capacity), None
        if self.battery_model != "xu":
            fade, pack_state = self._blast_flight(f, t, airframe)
            battery = np.asarray(fade / (1.0 - p.battery_end_of_life_capacity))
        exposure = float(self._exposure(np.asarray(t_f)))
        arm_a = np.asarray(arm)
        f5 = float(self._f5(arm_a, bearing, battery, np.asarray(exposure), airframe))
        damage = Damage(arm=tuple(float(a) for a in arm), bearing=tuple(float(b) for b in bearing),  # type: ignore
                        battery=float(battery), exposure=exposure)
        revs = np.sum(np.sqrt(np.maximum(f, 0.0) / airframe.thrust_coef_ns2) / (2 * math.pi) * dt, axis=-1)
        return AgingAssessment(damage=damage, f5=f5, flight_time_s=t_f,
                               arm_cycles=tuple(cycles),  # type: ignore[arg-type]
                               max_stress_range_pa=float(max_range), electrical_energy_j=energy,
                               depth_of_discharge=float(dod),
                               bearing_revolutions=tuple(float(r) for r in revs),  # type: ignore[arg-type]
                               factors=environment_factors(self.environment, p), battery_degradation=float(f_d),
                               battery_fade=fade, pack_state=pack_state)

    def _blast_flight(self, f: Array, t: Array, af: Airframe) -> tuple[float, dict[str, Any]]:
        """The flight's capacity fade by the BLAST-Lite model ``battery_model`` from the pack's state: SoC from
        start_soc down by the electrical energy drawn (trapezoidal), at the air temperature."""
        import json

        from .blast import BlastPack

        p = self.parameters
        fp = np.maximum(f, 0.0)
        power = np.sum(fp * np.sqrt(fp / af.thrust_coef_ns2), axis=0) * af.torque_ratio_m / p.drive_efficiency \
            + p.avionics_power_w
        drawn = np.concatenate(([0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(t))))
        pack = BlastPack.from_state(json.loads(self.pack_state)) if self.pack_state else BlastPack.new(
            self.battery_model)
        before = pack.fade
        pack.advance(t, p.start_soc - drawn / p.pack_energy_j, self.environment.temperature_c)
        return pack.fade - before, pack.state()

    def settings(self) -> dict[str, Any]:
        return {"name": self.name, "environment": asdict(self.environment), "wear": self.wear.to_dict(),
                "parameters": self.parameters.to_dict(), "pack_degradation": self.pack_degradation,
                "battery_model": self.battery_model}


def _trapezoid_weights(t: Array) -> Array:
    w = np.zeros_like(t)
    h = np.diff(t)
    w[:-1] += 0.5 * h
    w[1:] += 0.5 * h
    return w


def battery_end_of_life(p: AgingParameters) -> float:
    """f_d at which Xu's capacity fade reaches 1 - end_of_life_capacity."""
    return degradation_at_fade(1.0 - p.battery_end_of_life_capacity, p)


_REF_CACHE: dict[tuple[Any, ...], dict[str, float]] = {}


def _references(model: PhysicalAging, af: Airframe) -> dict[str, float]:
    """Group damages of ``model`` (standard environment, no wear) for a hover of reference_hover_s."""
    p = model.parameters
    n = 64
    f = np.full((4, n), af.hover_thrust_per_rotor_n)
    dt = np.full(n, p.reference_hover_s / n)
    bearing, energy = model._bearing_and_energy(f, dt, af)
    battery, _, _ = model._battery(energy, np.asarray(p.reference_hover_s))
    return {"arm": float(af.hover_thrust_per_rotor_n ** p.sn_slope * model._stress_scale(af)),
            "bearing": float(bearing[0]), "battery": float(battery),
            "exposure": float(model._exposure(np.asarray(p.reference_hover_s)))}


def _fatigue_surrogate(f: Array, m: float) -> Array:
    """sum_j n_j range_j^m of each zero-padded history along the last axis, without a stack (vectorised).

    The padded history starts and ends at its minimum (thrust >= 0), so rainflow always closes one cycle from
    that minimum to the global maximum: the ground-air-ground cycle, counted exactly here. The rest is split at
    the maximum into a rising and a falling part; each run against the trend (a dip on the way up, a rise on
    the way down) is counted as a full cycle of its own range. That is rainflow exactly when the excursions are
    not nested (hover, sinusoids, single over- and undershoots); nested excursions are undercounted.
    """
    lead = f.shape[:-1]
    x = f.reshape(-1, f.shape[-1])
    h, n = x.shape
    xp = np.zeros((h, n + 2))
    xp[:, 1:-1] = x
    d = np.diff(xp, axis=1)  # (h, n + 1); step k arrives at xp[:, k + 1]
    s = np.sign(d)
    if not s.all():  # a flat step continues the run before it (exact zeros: constant stretches only)
        idx = np.where(s != 0, np.arange(n + 1), 0)
        np.maximum.accumulate(idx, axis=1, out=idx)
        s = np.take_along_axis(s, idx, axis=1)
    top = np.argmax(x, axis=1)  # steps 0..top rise to the maximum, the rest fall from it
    start = np.empty((h, n + 1), dtype=bool)  # first step of each run
    start[:, 0] = True
    np.not_equal(s[:, 1:], s[:, :-1], out=start[:, 1:])
    start[np.arange(h), top + 1] = True
    first = np.flatnonzero(start)
    run = np.add.reduceat(d.ravel(), first)  # each run's total change
    row, col = np.divmod(first, n + 1)
    against = np.where(col <= top[row], run < 0, run > 0)
    a = np.where(against, np.abs(run), 0.0)
    a3 = a * a * a if m == 3.0 else a**m
    excursions = np.add.reduceat(a3, np.flatnonzero(col == 0))
    peak = x.max(axis=1) - np.minimum(x.min(axis=1), 0.0)
    total = excursions + (peak * peak * peak if m == 3.0 else peak**m)
    return np.asarray(total.reshape(lead))


# ---- wear feeds back into planning -------------------------------------------------------------------------------
class AirframeWornError(MissionError):
    """An airframe with a component at or past its life limit is refused."""

    def __init__(self, serial: str, component: str, damage: float, limit: float) -> None:
        super().__init__(f"airframe {serial!r} is worn out: {component} has used {damage:.1%} of its life (limit "
                         f"{limit:.0%}); replace the part and reset it in the ledger, or retire the airframe")


def derate(airframe: Airframe, wear: Damage, parameters: AgingParameters, *, serial: str = "") -> Airframe:
    """The airframe as its wear allows it to fly: a worn arm or bearing is not driven as hard, so the rotor
    torque headroom above hover shrinks, tau_max' = tau_h + (tau_max - tau_h) (1 - k D) with D the worst arm or
    bearing damage and k = derate_headroom_per_damage (hover always stays possible). Raises AirframeWornError
    when any component has reached retire_damage."""
    check_serviceable(wear, parameters, serial or airframe.name)
    keep = 1.0 - parameters.derate_headroom_per_damage * wear.structural
    if keep == 1.0:
        return airframe
    tau_h = airframe.hover_torque_nm
    return replace(airframe, tau_max_nm=tau_h + (airframe.tau_max_nm - tau_h) * keep)


def check_serviceable(wear: Damage, parameters: AgingParameters, serial: str) -> None:
    """Raise AirframeWornError if any component has reached retire_damage."""
    comp, worst = wear.worst
    if worst >= parameters.retire_damage:
        raise AirframeWornError(serial, comp, worst, parameters.retire_damage)


def worn_preference(preference: tuple[float, ...], wear: Damage) -> tuple[float, ...]:
    """The aging weight scaled by 1 / (1 - worst damage), the others unchanged (the core renormalises)."""
    _, worst = wear.worst
    lam = list(preference)
    lam[4] = lam[4] / (1.0 - min(worst, 0.999))
    return tuple(lam)


# ---- assignment by wear ------------------------------------------------------------------------------------------
def assign_by_wear(loss_after: ArrayLike) -> NDArray[np.intp]:
    """Which unit (airframe or pack) flies which mission so that the most worn one ages least.

    ``loss_after`` (M, U), M <= U: the state-of-health loss unit u would have after flying mission m (its loss so
    far plus what the mission adds). Returns the unit of each mission (M,), distinct, minimising first the largest
    loss after the day (a bottleneck assignment: bisection over the candidate thresholds, each a feasibility test
    by scipy's ``linear_sum_assignment`` on the 0/1 matrix of entries above it), then, among those, the sum.
    """
    from scipy.optimize import linear_sum_assignment

    c = np.asarray(loss_after, float)
    if c.ndim != 2 or c.shape[0] > c.shape[1] or not np.all(np.isfinite(c)):
        raise MissionError(f"assign_by_wear needs a finite (missions, units) matrix with missions <= units, got "
                           f"shape {c.shape}")
    if c.size == 0:
        return np.zeros(0, dtype=np.intp)
    levels = np.unique(c)
    lo, hi = 0, levels.size - 1  # the largest entry is always feasible

    def feasible(level: float) -> bool:
        over = (c > level).astype(float)
        r, k = linear_sum_assignment(over)
        return bool(over[r, k].sum() == 0.0)

    while lo < hi:
        mid = (lo + hi) // 2
        if feasible(levels[mid]):
            hi = mid
        else:
            lo = mid + 1
    # the sum among the bottleneck-optimal assignments: entries above the bottleneck are forbidden
    big = (np.abs(c).sum() + 1.0) * c.shape[0]
    rows, cols = linear_sum_assignment(np.where(c > levels[lo], big, c))
    out = np.empty(c.shape[0], dtype=np.intp)
    out[rows] = cols
    return out
