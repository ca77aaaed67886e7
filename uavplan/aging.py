"""Aging (f5, eq. 9): the fraction of an airframe's life one mission uses, per component, by Palmgren-Miner.

Components (``COMPONENTS``), each a life fraction (damage; 1 = end of life):

- ``arm1`` .. ``arm4``: arm-root bending fatigue. Stress sigma_i = l f_i / Z from rotor i's thrust; the history,
  padded with zero at both ends for the ground-air-ground cycle, is rainflow-counted (ASTM E1049, the
  ``rainflow`` package) and summed on an S-N line without cut-off, D = sum_j n_j (dsigma_j / dsigma_C)^m / N_C.
- ``bearing1`` .. ``bearing4``: motor bearings, ISO 281 basic rating life L10 = (C / P)^3 10^6 revolutions with
  the rotor thrust as the load P: D = integral of (w_i / 2 pi) (f_i / C)^3 dt / 10^6.
- ``battery``: cycle aging from the mission's depth of discharge (electrical energy over pack energy), the
  mean state of charge and temperature, plus calendar aging over the flight (Xu et al. 2018); D = f_d / f_d at
  end of life (the linearised degradation at which the capacity loss reaches 1 - end_of_life_capacity).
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
        5.80e-8, "m^3", "elastic section modulus Z of the arm root; pi (D^4 - d^4) / (32 D) for a 10 x 8 mm tube")
    sn_detail_category_pa: float = _p(
        36e6, "Pa", "stress range dsigma_C at N_C cycles; 36 MPa is the lowest detail category of EN 1993-1-9 "
                    "(a conservative stand-in for a clamped arm root: fit it to the arm's own test data)")
    sn_cycles_at_category: float = _p(2e6, "cycles", "N_C, the cycle count of the detail category (EN 1993-1-9)")
    sn_slope: float = _p(3.0, "1", "S-N slope m, no cut-off (EN 1993-1-9, DNV-RP-C203 for m = 3)",
                         Interval(float, 1.0, 20.0))
    bearing_dynamic_load_n: float = _p(
        624.0, "N", "basic dynamic load rating C of a motor bearing (a 4 x 9 x 4 mm deep-groove ball bearing, "
                    "manufacturers' catalogues), ISO 281")
    bearing_life_exponent: float = _p(3.0, "1", "ISO 281 life exponent p (3 for ball bearings)",
                                      Interval(float, 1.0, 10.0))
    pack_energy_j: float = _p(87_912.0, "J", "battery pack energy: 11.1 V x 2.2 Ah x 3600 s/h (3S 2200 mAh)")
    drive_efficiency: float = _p(0.70, "1", "electrical-to-shaft efficiency of motor and ESC (0.6-0.8 typical for "
                                            "small BLDC drives)", Interval(float, 0.0, 1.0, closed="right"))
    avionics_power_w: float = _p(5.0, "W", "electrical power of flight controller, radio and sensors", _NONNEG)
    start_soc: float = _p(1.0, "1", "state of charge at take-off", Interval(float, 0.0, 1.0, closed="right"))
    battery_kd1: float = _p(1.40e5, "1", "cycle-depth stress k_d1 (Xu et al., IEEE TSG 2018, LMO cells)")
    battery_kd2: float = _p(-0.501, "1", "cycle-depth stress k_d2 (Xu et al.)", Interval(float, -5.0, 0.0, "neither"))
    battery_kd3: float = _p(-1.23e5, "1", "cycle-depth stress k_d3 (Xu et al.)", Interval(float, None, 0.0, "right"))
    battery_k_temperature: float = _p(0.0693, "1", "temperature stress k_T (Xu et al.)", _NONNEG)
    battery_reference_temperature_c: float = _p(25.0, "degC", "T_ref of the temperature stress (Xu et al.)",
                                                Interval(float, -60.0, 80.0))
    battery_k_soc: float = _p(1.04, "1", "state-of-charge stress k_sigma (Xu et al.)", _NONNEG)
    battery_reference_soc: float = _p(0.5, "1", "sigma_ref of the state-of-charge stress (Xu et al.)",
                                      Interval(float, 0.0, 1.0))
    battery_calendar_per_s: float = _p(4.14e-10, "1/s", "calendar aging k_t (Xu et al.)", _NONNEG)
    battery_alpha_sei: float = _p(5.75e-2, "1", "SEI film share alpha_sei of the capacity loss (Xu et al.)",
                                  Interval(float, 0.0, 1.0, closed="left"))
    battery_beta_sei: float = _p(121.0, "1", "SEI film rate beta_sei (Xu et al.)")
    battery_end_of_life_capacity: float = _p(0.8, "1", "remaining capacity at end of life (industry convention)",
                                             Interval(float, 0.0, 1.0, closed="neither"))
    rated_exposure_life_s: float = _p(3.6e6, "s", "airframe exposure life at standard conditions, 1000 flight "
                                                  "hours (an assumed manufacturer rating; no public source)")
    activation_energy_ev: float = _p(0.7, "eV", "Arrhenius activation energy (JEDEC JEP122 typical 0.7 eV)")
    peck_exponent: float = _p(3.0, "1", "Peck humidity exponent n (Peck 1986: about 3)", _NONNEG)
    reference_temperature_c: float = _p(25.0, "degC", "reference temperature of the Arrhenius factor",
                                        Interval(float, -60.0, 80.0))
    reference_humidity_pct: float = _p(50.0, "%", "reference relative humidity of the Peck factor",
                                       Interval(float, 0.0, 100.0, closed="right"))
    corrosivity_c1: float = _p(0.8, "1", "factor for ISO 9223 category C1 (very low); the factors are an "
                                         "engineering judgement, C2 = 1 is the reference")
    corrosivity_c2: float = _p(1.0, "1", "factor for C2 (low)")
    corrosivity_c3: float = _p(1.3, "1", "factor for C3 (medium)")
    corrosivity_c4: float = _p(1.7, "1", "factor for C4 (high)")
    corrosivity_c5: float = _p(2.2, "1", "factor for C5 (very high)")
    corrosivity_cx: float = _p(3.0, "1", "factor for CX (extreme: offshore, salt spray)")
    reference_hover_s: float = _p(60.0, "s", "duration of the reference hover mission that normalises f5")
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

    def corrosivity_factor(self, category: str) -> float:
        return float(getattr(self, f"corrosivity_{category.lower()}"))

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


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
    tb_ref = p.battery_reference_temperature_c + CELSIUS_K
    battery_t = math.exp(p.battery_k_temperature * (t_k - tb_ref) * tb_ref / t_k)
    return {"arrhenius": arrhenius, "peck": peck, "corrosivity": p.corrosivity_factor(env.corrosivity),
            "battery_temperature": battery_t}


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
        scale = self.factors["corrosivity"] / (2.0 * math.pi * p.bearing_dynamic_load_n ** p.bearing_life_exponent
                                               * 1e6)
        bearing = np.sum(brg * dt, axis=-1) * scale
        shaft = np.sum(fw, axis=0) * af.torque_ratio_m
        energy = np.sum((shaft * (1.0 / p.drive_efficiency) + p.avionics_power_w) * dt, axis=-1)
        return np.asarray(bearing), np.asarray(energy)

    def _battery(self, energy_j: Array, t_f: Array) -> tuple[Array, Array]:
        """(damage, depth of discharge) from the mission's electrical energy and flight time."""
        p = self.parameters
        dod = np.asarray(energy_j, float) / p.pack_energy_j
        d = np.clip(dod, 1e-12, 1.0)
        s_dod = 1.0 / (p.battery_kd1 * d ** p.battery_kd2 + p.battery_kd3)
        s_dod = s_dod * np.maximum(dod / d, 1.0)  # beyond a full cycle: proportional (infeasible candidates only)
        soc = np.clip(p.start_soc - 0.5 * dod, 0.0, 1.0)
        s_soc = np.exp(p.battery_k_soc * (soc - p.battery_reference_soc))
        s_t = self.factors["battery_temperature"]
        f_d = (s_dod + p.battery_calendar_per_s * np.asarray(t_f, float)) * s_soc * s_t
        return f_d / _battery_end_of_life(p), dod

    def _exposure(self, t_f: Array) -> Array:
        fac = self.factors
        return np.asarray(t_f, float) * fac["arrhenius"] * fac["peck"] * fac["corrosivity"] \
            / self.parameters.rated_exposure_life_s

    # ---- normalisation -------------------------------------------------------------------------------------
    def references(self, af: Airframe) -> dict[str, float]:
        """Damage per group of the reference mission: a new airframe hovering reference_hover_s in the standard
        environment (one ground-air-ground cycle per arm)."""
        key = (self.parameters, af)
        if key not in _REF_CACHE:
            _REF_CACHE[key] = _references(replace(self, environment=STANDARD_ENVIRONMENT, wear=Damage()), af)
        return _REF_CACHE[key]

    def _f5(self, arm: Array, bearing: Array, battery: Array, exposure: Array, af: Airframe) -> Array:
        """arm, bearing (4, ...) and battery, exposure (...) damages -> normalised f5 (...)."""
        ref, w = self.references(af), self.wear.group_weights()
        wa = w["arm"].reshape((4,) + (1,) * (np.ndim(arm) - 1))
        wb = w["bearing"].reshape((4,) + (1,) * (np.ndim(bearing) - 1))
        return np.asarray(0.25 * (np.max(wa * arm, axis=0) / ref["arm"] + np.max(wb * bearing, axis=0) / ref["bearing"]
                                  + w["battery"] * battery / ref["battery"]
                                  + w["exposure"] * exposure / ref["exposure"]))

    # ---- the AgingModel interface --------------------------------------------------------------------------
    def objective(self, rotor_thrusts_n: Array, dt_weights_s: Array, airframe: Airframe) -> Array:
        f = np.asarray(rotor_thrusts_n, float)
        dt = np.asarray(dt_weights_s, float)
        t_f = dt.sum(axis=-1)
        m = self.parameters.sn_slope
        arm = _fatigue_surrogate(f, m) * self._stress_scale(airframe)
        bearing, energy = self._bearing_and_energy(f, dt, airframe)
        battery, _ = self._battery(energy, t_f)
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
            counted = rainflow.count_cycles(series)
            arm.append(scale * sum(n * r**p.sn_slope for r, n in counted))
            cycles.append(float(sum(n for _, n in counted)))
            max_range = max(max_range, max((r for r, _ in counted), default=0.0) * stress_per_n)
        bearing, energy_a = self._bearing_and_energy(f, dt, airframe)
        energy = float(energy_a)
        battery, dod = self._battery(np.asarray(energy), np.asarray(t_f))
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
                               factors=environment_factors(self.environment, p))

    def settings(self) -> dict[str, Any]:
        return {"name": self.name, "environment": asdict(self.environment), "wear": self.wear.to_dict(),
                "parameters": self.parameters.to_dict()}


def _trapezoid_weights(t: Array) -> Array:
    w = np.zeros_like(t)
    h = np.diff(t)
    w[:-1] += 0.5 * h
    w[1:] += 0.5 * h
    return w


_EOL_CACHE: dict[tuple[float, float, float], float] = {}


def _battery_end_of_life(p: AgingParameters) -> float:
    """f_d at which Xu's capacity loss 1 - a e^(-b f_d) - (1 - a) e^(-f_d) reaches 1 - end_of_life_capacity."""
    key = (p.battery_alpha_sei, p.battery_beta_sei, p.battery_end_of_life_capacity)
    if key not in _EOL_CACHE:
        from scipy.optimize import brentq

        a, b, loss = key[0], key[1], 1.0 - key[2]
        _EOL_CACHE[key] = float(brentq(lambda x: 1.0 - a * math.exp(-b * x) - (1.0 - a) * math.exp(-x) - loss,
                                       0.0, 50.0, xtol=1e-14))
    return _EOL_CACHE[key]


_REF_CACHE: dict[tuple[Any, ...], dict[str, float]] = {}


def _references(model: PhysicalAging, af: Airframe) -> dict[str, float]:
    """Group damages of ``model`` (standard environment, no wear) for a hover of reference_hover_s."""
    p = model.parameters
    n = 64
    f = np.full((4, n), af.hover_thrust_per_rotor_n)
    dt = np.full(n, p.reference_hover_s / n)
    bearing, energy = model._bearing_and_energy(f, dt, af)
    battery, _ = model._battery(energy, np.asarray(p.reference_hover_s))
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
