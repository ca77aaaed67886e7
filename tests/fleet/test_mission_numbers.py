"""Every numeric field of the mission schema at the edges an operator meets (0, a negative number, 1e-300,
1e300, inf, nan): bad input is exit 2 with one line naming the file, the field, its range and the value; anything
the schema accepts is planned to a certified plan or refused as bad input, never another exit (issue 23).

The fields are found by walking the JSON Schema of the format (``uavplan-fleet schema``), so a field added later is
driven too. Loading is checked for every field and value (quick); planning (a tiny swarm) is hypothesis's property
over what loads, marked ``e2e``.
"""

from __future__ import annotations

import contextlib
import copy
import json
import math
import shutil
import tempfile
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uavplan.fleet.cli import main
from uavplan.fleet.mission import mission_json_schema
from uavplan.fleet.mission.errortext import show

CUBE = Path(__file__).parent / "data" / "meshes" / "cube.obj"
START = "2026-05-01T09:30:00Z"

BASE: dict[str, Any] = {
    "version": 1,
    "site": {
        "name": "edges",
        "origin": {"latitude_deg": 46.6, "longitude_deg": 14.3, "altitude_amsl_m": 446.0},
        "bounds": {"min_enu_m": [-12, -12, 0], "max_enu_m": [12, 12, 8]},
        "geofence": {"polygon_enu_m": [[-11.5, -11.5], [11.5, -11.5], [11.5, 11.5], [-11.5, 11.5]],
                     "floor_m": 0.5, "ceiling_m": 7.5,
                     "exclusions": [{"name": "pad", "polygon_enu_m": [[8, 8], [10, 8], [10, 10], [8, 10]],
                                     "z_min_m": 0.0, "z_max_m": 3.0}]},
    },
    "environment": {"temperature_c": 15.0, "relative_humidity_pct": 60.0, "wind_mps": 2.0},
    "airframes": [{"name": "af", "serial": "AF-1", "v_max_mps": [2.0, 2.0, 1.0],
                   "aging": {"arm_section_modulus_m3": 5.8e-8}}],
    "obstacles": [
        {"name": "shed", "mesh": {"file": "cube.obj", "position_m": [5, -6, 0], "rpy_deg": [0, 0, 10],
                                  "scale": [2, 2, 2]}},
        {"name": "crate", "box": {"center_m": [-5, 6, 1], "size_m": [1, 1, 2], "yaw_deg": 30}},
        {"name": "ball", "sphere": {"center_m": [-6, -6, 5], "radius_m": 0.8}},
        {"name": "mast", "cylinder": {"center_xy_m": [6, 5], "radius_m": 0.3, "z_min_m": 0.0, "z_max_m": 6.0}},
    ],
    "packs": [{"serial": "P-1", "storage_soc": 0.5, "storage_temperature_c": 20.0}],
    "vehicles": [
        {"id": "a", "airframe": "af", "pack": "P-1", "start": {"position_m": [-9, 0, 3], "yaw_deg": 0},
         "goal": {"position_m": [9, 0.5, 3], "yaw_deg": 10}, "via": [{"position_m": [0, 2, 3], "yaw_deg": 5}],
         "safety_radius_m": 0.3, "t_max_s": 60, "energy_budget_j": 20000, "priority": 1, "mavlink_system_id": 3,
         "weighting": {"preference": {"length": 1, "harshness": 1, "time": 2, "energy": 1, "aging": 1},
                       "alpha": 0.5, "beta": 100, "omega": {"obstacle": 1.0}}},
        {"id": "b", "start": {"position_m": [0, -9, 4]}, "goal": {"position_m": [0.5, 9, 4], "yaw_deg": 90}},
    ],
    "planner": {"particles": 6, "iterations": 3, "subproblems": 2, "seed": 1, "waypoints": 1, "time_law": "cruise"},
    "deconfliction": {"separation_margin_m": 0.5, "max_rounds": 1},
    "outputs": {"dir": "out", "setpoint_rate_hz": 10,
                "autopilot": {"acceleration_mps2": 2.0, "acceptance_radius_m": 0.5}},
}
KIND_INDEX = {"mesh": 0, "box": 1, "sphere": 2, "cylinder": 3}
"""Which obstacle of BASE carries each kind's fields."""
EXTREMES = (0.0, -1.0, 1e-300, 1e300, math.inf, math.nan)


def numeric_fields() -> list[tuple[tuple[Any, ...], str, dict[str, Any]]]:
    """Every numeric leaf of the mission schema: (path in a mission document, 'number' or 'integer', its bounds
    as JSON Schema keywords)."""
    schema = mission_json_schema()
    defs = schema["$defs"]
    out: dict[tuple[Any, ...], tuple[str, dict[str, Any]]] = {}

    def walk(node: dict[str, Any], path: tuple[Any, ...], seen: frozenset[str]) -> None:
        if "$ref" in node:
            name = node["$ref"].split("/")[-1]
            if name not in seen:
                walk(defs[name], path, seen | {name})
            return
        for sub in node.get("anyOf", []) + node.get("allOf", []):
            walk(sub, path, seen)
        kind = str(node.get("type"))
        if kind in ("number", "integer"):
            bounds: dict[str, Any] = {k: node[k] for k in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum")
                      if k in node}
            out.setdefault(path, (kind, bounds))
            return
        for key, sub in node.get("properties", {}).items():
            walk(sub, path + (key,), seen)
        for i, sub in enumerate(node.get("prefixItems", [])):
            walk(sub, path + (i,), seen)
        if isinstance(node.get("items"), dict) and "prefixItems" not in node:
            walk(node["items"], path + (0,), seen)

    walk(schema, (), frozenset())
    fields = []
    for path, (kind, bounds) in out.items():
        if path[:1] == ("obstacles",):  # the obstacle of BASE that has this kind
            path = ("obstacles", KIND_INDEX[path[2]], *path[2:])
        fields.append((path, kind, bounds))
    return sorted(fields, key=lambda f: [str(p) for p in f[0]])


FIELDS = numeric_fields()


def values_for(kind: str) -> tuple[Any, ...]:
    """The extremes; an integer field also gets them as integers where they are integers (0, -1, 10^300)."""
    return EXTREMES + ((0, -1, 10**300) if kind == "integer" else ())


def dotted(path: tuple[Any, ...]) -> str:
    """('vehicles', 0, 'start', 'position_m', 2) as a message names it: vehicles[0].start.position_m[2]."""
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else p)
    return out


def mutated(changes: dict[tuple[Any, ...], Any]) -> dict[str, Any]:
    doc = copy.deepcopy(BASE)
    for path, value in changes.items():
        node: Any = doc
        for p in path[:-1]:
            if isinstance(p, str) and p not in node:
                node[p] = {}
            node = node[p]
        node[path[-1]] = value
    return doc


def in_range(value: Any, kind: str, bounds: dict[str, Any]) -> bool:
    """Whether the schema accepts ``value`` for a field of this kind and these bounds."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    if kind == "integer" and not isinstance(value, int):
        return False
    if isinstance(value, float) and not math.isfinite(value):
        return False
    return not (("minimum" in bounds and value < bounds["minimum"])
                or ("maximum" in bounds and value > bounds["maximum"])
                or ("exclusiveMinimum" in bounds and value <= bounds["exclusiveMinimum"])
                or ("exclusiveMaximum" in bounds and value >= bounds["exclusiveMaximum"]))


@contextlib.contextmanager
def _captured() -> Iterator[list[str]]:
    """stdout discarded, stderr collected (the one list item, once the block has run)."""
    got: list[str] = []
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            yield got
        err.seek(0)
        got.append(err.read())


def write(folder: Path, changes: dict[tuple[Any, ...], Any]) -> Path:
    path = folder / "m.yaml"
    path.write_text(yaml.dump(mutated(changes), Dumper=yaml.CSafeDumper, sort_keys=False))
    return path


def validate(folder: Path, changes: dict[tuple[Any, ...], Any]) -> tuple[int, str]:
    """What ``uavplan-fleet validate`` does with BASE and ``changes``: the exit code and the line it prints
    (the command's own error boundary, without building its parser for each of the many cases)."""
    from uavplan.fleet.cli.boundary import describe
    from uavplan.fleet.mission import load_mission

    try:
        load_mission(write(folder, changes))
    except Exception as exc:  # noqa: BLE001 - the boundary decides what each error is
        line, code = describe(exc)
        return code, line
    return 0, ""


def run_cli(folder: Path, changes: dict[tuple[Any, ...], Any], *command: str) -> tuple[int, str]:
    """``uavplan-fleet COMMAND FILE ...`` in-process on BASE with ``changes``: the exit code and stderr."""
    argv = [command[0], str(write(folder, changes)), *command[1:]]
    with _captured() as err:
        code = main(argv)
    return code, err[0]


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("numbers")
    shutil.copy(CUBE, d / "cube.obj")
    return d


def test_the_walk_finds_every_section() -> None:
    names = {dotted(p) for p, _, _ in FIELDS}
    for expected in ("airframes[0].aging.arm_section_modulus_m3", "airframes[0].aging.sn_detail_category_pa",
                     "airframes[0].aging.battery_calendar_per_s", "airframes[0].v_max_mps[0]",
                     "vehicles[0].t_max_s", "outputs.setpoint_rate_hz", "deconfliction.separation_margin_m",
                     "obstacles[0].mesh.scale", "obstacles[0].mesh.scale[0]", "obstacles[3].cylinder.z_max_m",
                     "site.geofence.exclusions[0].z_min_m", "vehicles[0].via[0].position_m[1]",
                     "planner.particles", "outputs.autopilot.loop_damping", "packs[0].storage_soc"):
        assert expected in names
    assert len(FIELDS) >= 140


def test_the_base_mission_is_valid(folder: Path) -> None:
    code, err = run_cli(folder, {}, "validate")
    assert code == 0, err


@pytest.mark.parametrize(("path", "value"), [
    (("airframes", 0, "aging", "arm_section_modulus_m3"), 1e-300), (("airframes", 0, "aging", "sn_detail_category_pa"),
                                                                     1e-300),
    (("airframes", 0, "aging", "battery_calendar_per_s"), 1e308), (("airframes", 0, "v_max_mps", 0), 1e-300),
    (("vehicles", 0, "t_max_s"), 1e300), (("outputs", "setpoint_rate_hz"), 1e-300),
    (("deconfliction", "separation_margin_m"), 1e308)])
def test_the_values_that_ended_in_an_internal_error_are_bad_input(folder: Path, path: tuple[Any, ...],
                                                                  value: float) -> None:
    # issue 23: each of these ended in exit 70; now the command line says what is wrong with the file
    code, err = run_cli(folder, {path: value}, "validate")
    assert code == 2 and err.count("\n") == 1 and f" {dotted(path)}: must be in [" in err, err


SECTIONS = sorted({str(p[0]) for p, _, _ in FIELDS})


@pytest.mark.parametrize("section", SECTIONS)
def test_every_number_the_schema_refuses_is_one_line_naming_field_range_and_value(folder: Path,
                                                                                   section: str) -> None:
    """Every numeric field of a section at every extreme: exit 0 or 2, never anything else; a value outside the
    field's declared range is exit 2 with one line that names the file, the field, the range and the value."""
    codes: Counter[int] = Counter()
    for path, kind, bounds in (f for f in FIELDS if f[0][0] == section):
        for value in values_for(kind):
            code, line = validate(folder, {path: value})
            codes[code] += 1
            assert code in (0, 2), (dotted(path), value, line)
            if in_range(value, kind, bounds):
                continue
            assert code == 2 and "\n" not in line, (dotted(path), value, line)
            # one number for a mesh's scale stands for all three: the message names the first
            name = dotted(path) + ("[0]" if path[-1] == "scale" and isinstance(value, int | float) else "")
            assert line.startswith(str(folder / "m.yaml")) and f" {name}: must be" in line, line
            assert f"got {show(value)}" in line, line
            if "minimum" in bounds and "maximum" in bounds and isinstance(value, int | float) \
                    and math.isfinite(value) and not (kind == "integer" and isinstance(value, float)):
                assert "must be in [" in line, line  # the range, both ends
    assert codes[2] > 0
    print(f"validate {section}: {sum(codes.values())} cases, exits {dict(codes)}")


CASES = [(path, kind, bounds, value) for path, kind, bounds in FIELDS for value in values_for(kind)]
ACCEPTED = [c for c in CASES if in_range(c[3], c[1], c[2])]
"""The extremes a field's declared range admits (0 where 0 is allowed, a negative coordinate, ...): these are
planned, unless the mission as a whole is bad input (a start below the geofence's floor, ...)."""
TRIED: Counter[int] = Counter()
PICKS = (st.lists(st.sampled_from(ACCEPTED), min_size=1, max_size=2, unique_by=lambda c: c[0])
         | st.lists(st.sampled_from(CASES), min_size=1, max_size=3, unique_by=lambda c: c[0]))


@pytest.mark.e2e
@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                   HealthCheck.function_scoped_fixture])
@given(PICKS)
def test_any_edge_is_planned_certified_or_refused_as_bad_input(folder: Path, picks: list[Any]) -> None:
    """Up to three numeric fields at extremes at once (half the time only values their ranges admit), planned
    with a tiny swarm through ``uavplan-fleet plan``: exit 0 (certified, with its summary) or 2 (one line),
    never 1, 70 or anything else."""
    out = folder / "out"
    shutil.rmtree(out, ignore_errors=True)
    changes = {path: value for path, _, _, value in picks}
    code, err = run_cli(folder, changes, "plan", "-o", str(out), "--no-publish", "--start-at", START)
    TRIED[code] += 1
    named = [f"{dotted(p)}={v!r}" for p, _, _, v in picks]
    assert code in (0, 2), (named, code, err)
    if code == 2:
        assert err.strip() and "\n" not in err.strip(), (named, err)
    else:
        assert json.loads((out / "summary.json").read_text())["success"], named
    if any(not in_range(v, k, b) for _, k, b, v in picks):
        assert code == 2, (named, err)


@pytest.fixture(scope="module", autouse=True)
def _report_tried() -> Iterator[None]:
    yield
    if TRIED:
        print(f"\nplan: {sum(TRIED.values())} cases tried, exits {dict(TRIED)}")
