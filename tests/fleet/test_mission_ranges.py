"""Every mission-file field whose range comes from a core parameter (scikit-learn's check_param_validation,
for a schema): the file accepts only what the core accepts, rejects just outside its bounds with the one message
format, and names the parameter its range comes from."""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Iterator
from typing import Annotated, Any

import pytest
from pydantic import BaseModel, TypeAdapter, ValidationError
from pydantic.fields import FieldInfo

import uavplan.aging
import uavplan.airframe
import uavplan.autopilot
import uavplan.planner
import uavplan.problem
import uavplan.pso
from uavplan._validation import Interval, constraints_of
from uavplan.fleet.mission import Mission
from uavplan.fleet.mission.errortext import describe
from uavplan.fleet.mission.fields import CORE_PARAMETER

OWNERS = {cls.__name__: cls for cls in (uavplan.airframe.Airframe, uavplan.problem.MissionProblem,
                                         uavplan.problem.Weighting, uavplan.problem.ViolationWeights,
                                         uavplan.planner.PlannerSettings, uavplan.pso.DecompositionPSO,
                                         uavplan.pso.MaxIterations, uavplan.aging.Environment,
                                         uavplan.autopilot.AutopilotModel)}


def _models(root: type[BaseModel]) -> Iterator[type[BaseModel]]:
    seen: set[type] = set()
    stack: list[Any] = [root]
    while stack:
        tp = stack.pop()
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            if tp in seen:
                continue
            seen.add(tp)
            yield tp
            stack.extend(f.annotation for f in tp.model_fields.values())
        else:
            stack.extend(typing.get_args(tp))


def core_interval(core: str) -> Interval:
    owner, name = core.split(".")
    if owner == "AgingParameters":
        field = next(f for f in dataclasses.fields(uavplan.aging.AgingParameters) if f.name == name)
        return field.metadata["range"]  # type: ignore[no-any-return]
    c = constraints_of(OWNERS[owner])[name]
    assert isinstance(c, Interval)
    return c


CASES = [(m, name, f) for m in _models(Mission) for name, f in m.model_fields.items()
         if isinstance(f.json_schema_extra, dict) and CORE_PARAMETER in f.json_schema_extra]


def test_the_walk_finds_the_ranged_fields() -> None:
    found = {f"{m.__name__}.{n}" for m, n, _ in CASES}
    # a sample of each section: airframe, vehicle, weighting, omega, planner, environment, aging coefficients
    assert {"AirframeSpec.tau_max_nm", "VehicleSpec.safety_radius_m", "VehicleSpec.t_max_s", "WeightingSpec.alpha",
            "OmegaSpec.separation", "PlannerSpec.particles", "PlannerSpec.waypoints", "EnvironmentSpec.temperature_c",
            "AgingSpec.sn_slope"} <= found
    assert len(CASES) >= 60


def _bounds(f: FieldInfo) -> dict[str, float]:
    out = {}
    for meta in f.metadata:
        for key in ("ge", "gt", "le", "lt"):
            v = getattr(meta, key, None)
            if v is not None:
                out[key] = float(v)
    return out


@pytest.mark.parametrize(("model", "name", "field"), CASES, ids=[f"{m.__name__}.{n}" for m, n, _ in CASES])
def test_a_ranged_field_accepts_only_what_the_core_accepts(model: type[BaseModel], name: str,
                                                           field: FieldInfo) -> None:
    assert isinstance(field.json_schema_extra, dict)
    core = core_interval(str(field.json_schema_extra[CORE_PARAMETER]))
    adapter: TypeAdapter[Any] = TypeAdapter(Annotated[field.annotation, field])  # type: ignore[arg-type]
    is_int = core.kind is int
    bounds = _bounds(field)
    assert bounds, f"{model.__name__}.{name}: a ranged field without a range"
    for key, edge in bounds.items():
        step = 1 if is_int else max(abs(edge), 1.0) * 1e-9
        inside = edge + (step if key == "gt" else -step if key == "lt" else 0)
        outside = edge - step if key in ("ge", "gt") else edge + step
        if key in ("gt", "lt") and is_int:
            inside = edge + (1 if key == "gt" else -1)
        value = int(inside) if is_int else float(inside)
        assert adapter.validate_python(value) == value
        assert value in core, f"{model.__name__}.{name}: the file accepts {value}, the core's {core} does not"
        bad = int(outside) if is_int else float(outside)
        with pytest.raises(ValidationError) as info:
            adapter.validate_python(bad)
        (err,) = info.value.errors()
        (_, text), = describe(err, Mission)
        op = {"ge": ">=", "gt": ">", "le": "<=", "lt": "<"}[key]
        shown = int(edge) if float(edge).is_integer() else edge
        assert text == f"must be {op} {shown}, got {bad!r}"
    if not any(k in bounds for k in ("le", "lt")) and core.right is None:
        assert adapter.validate_python(10 ** 6 if is_int else 1e6) is not None
