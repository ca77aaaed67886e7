"""Airframes and vehicles in a mission file: the physical parameters (defaults: the Table 1 airframe), the
aging coefficients, and each vehicle's start, via points, goal, limits and preferences."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Annotated, Any, Literal, Self

from pydantic import BaseModel, ConfigDict, Field, create_model, model_validator

from uavplan._validation import Interval
from uavplan.aging import AgingParameters
from uavplan.airframe import TABLE1, Airframe
from uavplan.constraints import BUILTIN
from uavplan.errors import ParameterError
from uavplan.problem import OBJECTIVE_SPECS, MissionProblem, ViolationWeights, Weighting

from .errortext import FieldErrors
from .fields import CONFIG, AngleDeg, Bool, Finite, Int, Name, Serial, SpeedMps, Vec3, Weight, in_range, ranged
from .yamlmap import Loc

BUILTIN_AIRFRAME = "table1"


def _aging_spec() -> type[BaseModel]:
    """The ``airframes[].aging`` section, declared once by :class:`uavplan.aging.AgingParameters` (defaults,
    ranges, units and sources)."""
    defs: dict[str, Any] = {}
    for f in dataclasses.fields(AgingParameters):
        rng: Interval = f.metadata["range"]
        defs[f.name] = (Finite, in_range(AgingParameters, f.name, rng, f.default,
                                         description=f"{f.metadata['doc']}; {f.metadata['unit']}"))
    return create_model("AgingSpec", __config__=ConfigDict(extra="forbid", frozen=True),
                        __doc__="Coefficients of the aging model; every one defaults to the Table 1 airframe's.",
                        **defs)


if TYPE_CHECKING:
    AgingSpec = BaseModel
else:
    AgingSpec = _aging_spec()


# ---- airframes --------------------------------------------------------------------------------------------------

class AirframeSpec(BaseModel):
    """A named airframe; every parameter defaults to the Table 1 airframe ('+' quadrotor, SI units)."""

    model_config = CONFIG
    name: Name
    """Airframe name, unique; 'table1' is built in and may not be redefined."""
    mass_kg: Finite = ranged(Airframe, "mass_kg", TABLE1.mass_kg)
    """Mass, kg."""
    ixx_kg_m2: Finite = ranged(Airframe, "ixx_kg_m2", TABLE1.ixx_kg_m2)
    """Moment of inertia about body x, kg m^2."""
    iyy_kg_m2: Finite = ranged(Airframe, "iyy_kg_m2", TABLE1.iyy_kg_m2)
    """Moment of inertia about body y, kg m^2."""
    izz_kg_m2: Finite = ranged(Airframe, "izz_kg_m2", TABLE1.izz_kg_m2)
    """Moment of inertia about body z, kg m^2."""
    gravity_mps2: Finite = ranged(Airframe, "gravity_mps2", TABLE1.gravity_mps2)
    """Gravitational acceleration, m/s^2."""
    drag_coef_nms2: Finite = ranged(Airframe, "drag_coef_nms2", TABLE1.drag_coef_nms2)
    """Rotor drag torque coefficient d (tau = d w^2), N m s^2."""
    thrust_coef_ns2: Finite = ranged(Airframe, "thrust_coef_ns2", TABLE1.thrust_coef_ns2)
    """Rotor thrust coefficient b (f = b w^2), N s^2."""
    arm_m: Finite = ranged(Airframe, "arm_m", TABLE1.arm_m)
    """Arm length from the centre of mass to each rotor axis, m."""
    tau_max_nm: Finite = ranged(Airframe, "tau_max_nm", TABLE1.tau_max_nm)
    """Largest rotor drag torque, N m."""
    v_max_mps: tuple[SpeedMps, SpeedMps, SpeedMps] = (2.0, 2.0, 2.0)
    """Per-axis speed limits (x, y, z), m/s, each in [0.1, 30]."""
    serial: Serial | None = None
    """Identity of the physical vehicle for the aging ledger, when one vehicle flies this airframe; optional."""
    aging: AgingSpec = AgingSpec()
    """Coefficients of the aging model (arm fatigue, bearings, battery, exposure, derating)."""

    def core(self) -> Airframe:
        """The core :class:`uavplan.Airframe` of this section (raises ParameterError if it cannot hover)."""
        params = self.model_dump(exclude={"name", "v_max_mps", "serial", "aging"})
        return Airframe(**params, name=self.name)

    @model_validator(mode="after")
    def _can_hover(self) -> Self:
        try:
            self.core()
        except ParameterError as exc:
            raise FieldErrors([(("tau_max_nm",), str(exc))]) from None
        return self


# ---- battery packs ---------------------------------------------------------------------------------------------

BatteryModel = Annotated[str, Field(strict=True, pattern=r"^(xu|blast:[A-Za-z0-9_]+)$")]


class PackSpec(BaseModel):
    """A battery pack with its own serial: its chemistry, battery model and where it rests between flights."""

    model_config = CONFIG
    serial: Serial
    """The pack's serial in the aging ledger (its own history, whichever airframe it flies in)."""
    chemistry: Literal["nmc", "lmo"] = "nmc"
    """Battery coefficients (``uavplan.aging.BATTERY_CHEMISTRIES``): 'nmc' (LiPo and NMC packs: Schmalstieg
    et al. 2014 in Xu et al.'s form) or 'lmo' (Xu et al. 2018's own fit)."""
    battery_model: BatteryModel = "xu"
    """'xu' (the closed form) or 'blast:<BLAST-Lite model>' for the ledger's and the certificate's figures
    (optional package blast-lite; the swarm always uses 'xu')."""
    storage_soc: Finite | None = Field(default=None, ge=0.0, le=1.0)
    """State of charge the pack rests at between flights, fraction in [0, 1]; null: its post-flight SoC."""
    storage_temperature_c: Finite = Field(default=25.0, ge=-40.0, le=60.0)
    """Temperature the pack rests at between flights, degC, in [-40, 60] (the cells' storage range)."""


# ---- vehicles ---------------------------------------------------------------------------------------------------

class PoseSpec(BaseModel):
    """A position in the site's ENU frame and a heading."""

    model_config = CONFIG
    position_m: Vec3
    """Position (east, north, up), m."""
    yaw_deg: AngleDeg = 0.0
    """Heading, degrees counter-clockwise from east (ENU), in [-360, 360]; an angle on the circle (180 and -180
    are the same heading)."""
    yaw_turn: Literal["shorter", "counterclockwise", "clockwise"] = "shorter"
    """How the vehicle turns to this heading from the previous pose's (not on start): the shorter way (a half
    turn goes counter-clockwise), or always counter-clockwise (yaw increasing) or clockwise, by less than a
    full turn."""


def _preference_spec() -> type[BaseModel]:
    """The ``weighting.preference`` section: one weight per objective of :data:`uavplan.problem.OBJECTIVE_SPECS`."""
    defs: dict[str, Any] = {o.name: (Weight, Field(1.0, description=f"Weight of {o.doc}, in [0, 1e6]."))
                            for o in OBJECTIVE_SPECS}

    def positive_sum(self: BaseModel) -> BaseModel:
        total = sum(getattr(self, o.name) for o in OBJECTIVE_SPECS)
        if not (0.0 < total < math.inf):
            raise FieldErrors([((), f"the {len(OBJECTIVE_SPECS)} weights must have a positive, finite sum, got "
                                    f"{total:g}")])
        return self

    return create_model("PreferenceSpec", __config__=CONFIG, __doc__=(
        "Relative weights of the objectives (normalised to sum 1 by the core); missing keys default to 1."),
        __validators__={"_positive_sum": model_validator(mode="after")(positive_sum)},  # type: ignore[dict-item]
        **defs)


def _omega_spec() -> type[BaseModel]:
    """The ``weighting.omega`` section: one weight per penalty column of the built-in constraints
    (:data:`uavplan.constraints.BUILTIN`), each in :meth:`uavplan.problem.ViolationWeights.range_of`."""
    defs: dict[str, Any] = {}
    for con in BUILTIN:
        for col, doc in zip(con.columns, con.docs, strict=True):
            defs[col] = (Finite, in_range(ViolationWeights, col, ViolationWeights.range_of(col), 1.0,
                                          description=doc))
    return create_model("OmegaSpec", __config__=CONFIG, __doc__=(
        "Weights of the mean constraint violations in <v_t> (eq. 17, extended), each >= 0."), **defs)


if TYPE_CHECKING:
    PreferenceSpec = BaseModel
    OmegaSpec = BaseModel
else:
    PreferenceSpec = _preference_spec()
    OmegaSpec = _omega_spec()



class WeightingSpec(BaseModel):
    """A vehicle's preference: lambda, the policy coefficient alpha, the relaxation beta and omega."""

    model_config = CONFIG
    preference: PreferenceSpec = PreferenceSpec()
    """lambda over the objectives; missing keys default to 1."""
    alpha: Finite = ranged(Weighting, "alpha", 0.5)
    """Policy coefficient of eq. 19, in [0, 1]."""
    beta: Finite = ranged(Weighting, "beta", 100.0)
    """Relaxation multiplier: z1 = f1 (1 + beta <v_t>), in [0, 1e6]."""
    omega: OmegaSpec = OmegaSpec()
    """Violation weights."""


class VehicleSpec(BaseModel):
    """One vehicle's task: an airframe, start, optional via points, goal, limits and preferences."""

    model_config = CONFIG
    id: Name
    """Vehicle id, unique: ^[a-z][a-z0-9_-]*$."""
    airframe: Name = BUILTIN_AIRFRAME
    """Name of a defined airframe; default the built-in 'table1'."""
    serial: Serial | None = None
    """Identity of this physical vehicle in the aging ledger; default the airframe's serial, else
    '<site>/<vehicle id>'."""
    pack: Serial | None = None
    """Serial of the battery pack this vehicle flies (settings from ``packs`` if listed there); null: the pack
    the ledger has in its airframe, else '<serial>/battery'."""
    start: PoseSpec
    """Take-off pose (hover)."""
    goal: PoseSpec
    """Final pose (hover)."""
    via: tuple[PoseSpec, ...] = ()
    """Via points, in order: the vehicle passes through each (position and heading) without stopping; optional."""
    safety_radius_m: Finite = ranged(MissionProblem, "safety_radius_m", 0.3, ge=0.02, le=10)
    """Radius of the sphere around the vehicle that must stay clear of obstacles, m, in [0.02, 10] (the file
    needs a vehicle of some size; the core also takes a point, 0)."""
    t_max_s: Finite | None = ranged(MissionProblem, "t_max_s", None, ge=0.1)
    """Longest allowed flight time, s, in [0.1, 86400]; null: 4 x the straight-line time plus 5 s."""
    energy_budget_j: Finite | None = ranged(MissionProblem, "energy_budget_j", None)
    """Largest allowed energy use, J, in [1, 1e9]; null: no budget."""
    fixed_altitude: Bool = False
    """Fly at the start altitude throughout (start, via and goal at one z)."""
    priority: Int = Field(default=0, ge=-10**6, le=10**6)
    """Planning order: higher plans first, in [-1000000, 1000000]."""
    weighting: WeightingSpec = WeightingSpec()
    """Preference used to select this vehicle's plan."""
    mavlink_system_id: Int | None = Field(default=None, ge=1, le=254)
    """MAVLink system id of this vehicle, the target of its setpoint stream, in [1, 254], unique; null: its
    position in the file (1, 2, ...), skipping ids other vehicles take, from 1 again after 254 (vehicles that share
    an id fly on different MAVLink networks)."""

    @model_validator(mode="after")
    def _level(self) -> Self:
        errors: list[tuple[Loc, str]] = []
        if self.start.yaw_turn != "shorter":  # the default may stand (a dumped mission writes it back)
            errors.append((("start", "yaw_turn"), f"the start has no turn to it: give yaw_turn on via points and "
                                                  f"the goal, got {self.start.yaw_turn!r} on start"))
        if not self.fixed_altitude:
            if errors:
                raise FieldErrors(errors)
            return self
        z0 = self.start.position_m[2]
        for loc, pose in [(("goal",), self.goal)] + [(("via", i), p) for i, p in enumerate(self.via)]:
            if pose.position_m[2] != z0:
                errors.append((loc + ("position_m",), f"fixed_altitude needs every point at the start altitude "
                                                      f"z = {z0:g} m, got z = {pose.position_m[2]:g} m"))
        if errors:
            raise FieldErrors(errors)
        return self


def check_packs(packs: Sequence[PackSpec], vehicles: Sequence[VehicleSpec]) -> None:
    """Raise :class:`FieldErrors` if two ``packs`` share a serial or two vehicles fly one pack (a pack is in one
    airframe at a time)."""
    errors: list[tuple[Loc, str]] = []
    first: dict[str, int] = {}
    for i, p in enumerate(packs):
        if p.serial in first:
            errors.append((("packs", i, "serial"), f"duplicate pack serial {p.serial!r} (first used by "
                                                   f"packs[{first[p.serial]}])"))
        first.setdefault(p.serial, i)
    flown: dict[str, int] = {}
    for i, v in enumerate(vehicles):
        if v.pack is None:
            continue
        if v.pack in flown:
            errors.append((("vehicles", i, "pack"), f"pack {v.pack!r} is already flown by vehicles[{flown[v.pack]}] "
                                                   f"in this mission: give each vehicle its own pack"))
        flown.setdefault(v.pack, i)
    if errors:
        raise FieldErrors(errors)
