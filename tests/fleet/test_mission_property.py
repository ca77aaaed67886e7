"""Whatever a mission file holds, loading it returns a Mission or raises MissionFileError with one line."""

from __future__ import annotations

import copy
import math
import shutil
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uavplan.fleet.mission import Mission, MissionFileError, load_mission

CUBE = Path(__file__).parent / "data" / "meshes" / "cube.obj"
SETTINGS = settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])

VALID: dict[str, Any] = {
    "version": 1,
    "site": {
        "name": "yard",
        "origin": {"latitude_deg": 46.6, "longitude_deg": 14.3, "altitude_amsl_m": 446.0},
        "bounds": {"min_enu_m": [-20, -20, 0], "max_enu_m": [20, 20, 15]},
        "geofence": {"polygon_enu_m": [[-18, -18], [18, -18], [18, 18], [-18, 18]], "floor_m": 0.0, "ceiling_m": 12},
    },
    "environment": {"temperature_c": 10.0, "corrosivity": "C3"},
    "airframes": [{"name": "heavy", "mass_kg": 0.7, "v_max_mps": [2, 2, 1], "serial": "HV-1"}],
    "obstacles": [
        {"name": "shed", "mesh": {"file": "cube.obj", "position_m": [5, 5, 0], "rpy_deg": [0, 0, 10], "scale": 3}},
        {"name": "mast", "cylinder": {"center_xy_m": [-5, 5], "radius_m": 0.4, "z_max_m": 10}},
        {"name": "crate", "box": {"center_m": [0, -8, 1], "size_m": [2, 2, 2], "yaw_deg": 30}},
        {"name": "ball", "sphere": {"center_m": [8, -8, 4], "radius_m": 1}},
    ],
    "vehicles": [
        {"id": "uav1", "start": {"position_m": [-15, -15, 3], "yaw_deg": 0},
         "goal": {"position_m": [15, 15, 3], "yaw_deg": 45}, "via": [{"position_m": [0, 10, 3]}],
         "fixed_altitude": True, "weighting": {"preference": {"time": 2}, "alpha": 0.4, "omega": {"obstacle": 2}}},
        {"id": "uav2", "airframe": "heavy", "start": {"position_m": [15, -15, 2]},
         "goal": {"position_m": [-15, 15, 6]}, "safety_radius_m": 0.4, "t_max_s": 60, "priority": 1},
    ],
    "planner": {"particles": 16, "iterations": 5, "subproblems": 4},
    "deconfliction": {"separation_margin_m": 0.5, "max_rounds": 2},
    "outputs": {"dir": "out", "zenoh": {"mode": "peer", "listen": ["tcp/127.0.0.1:0"]}},
}

FIELD_NAMES = sorted({k for k in yaml.safe_dump(VALID).replace(":", " ").split() if k.isidentifier()})

scalars = (st.none() | st.booleans() | st.integers(min_value=-(10**20), max_value=10**20)
           | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=12)
           | st.sampled_from(["table1", "heavy", "C9", "svr", "uav1", "cube.obj", "1.5", "", "-1", "yes"]))
keys = st.sampled_from(FIELD_NAMES) | st.text(max_size=8)
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(keys, inner, max_size=4),
                      max_leaves=12)


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("property")
    shutil.copy(CUBE, d / "cube.obj")
    return d


def _load(path: Path) -> Mission | None:
    """Load; a MissionFileError is a pass, any other exception fails the property."""
    try:
        return load_mission(path)
    except MissionFileError as exc:
        msg = str(exc)
        assert msg.startswith(str(path)) and "\n" not in msg, msg
        errors = exc.errors  # the property reads the error it caught (not a pytest.raises case)
        assert errors and all(isinstance(p, str) and isinstance(t, str) for _, p, t in errors)
        return None


def _write(folder: Path, doc: Any) -> Path:
    path = folder / "m.yaml"
    path.write_text(yaml.safe_dump(doc, allow_unicode=True, sort_keys=False))
    return path


def _paths(doc: Any, here: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [here]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, here + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, here + (i,))
    return out


def _mutate(doc: Any, data: st.DataObject) -> Any:
    path = data.draw(st.sampled_from(_paths(doc)))
    op = data.draw(st.sampled_from(["delete", "replace", "insert", "retype", "grow"]))
    if not path:
        return data.draw(values) if op == "replace" else doc
    parent = doc
    for p in path[:-1]:
        parent = parent[p]
    last = path[-1]
    target = parent[last]
    if op == "delete":
        del parent[last]
    elif op == "replace":
        parent[last] = data.draw(values)
    elif op == "insert" and isinstance(target, dict):
        target[data.draw(keys)] = data.draw(values)
    elif op == "retype":
        parent[last] = [target] if not isinstance(target, list) else {"x": target}
        if isinstance(target, int | float) and not isinstance(target, bool):
            parent[last] = data.draw(st.sampled_from([str(target), -target, target * 1e300, math.nan, None]))
    elif op == "grow" and isinstance(target, list):
        target.append(copy.deepcopy(target[0]) if target else data.draw(values))
    return doc


def test_valid_base_document_loads(folder: Path) -> None:
    m = _load(_write(folder, VALID))
    assert m is not None and len(m.vehicles) == 2 and len(m.obstacles) == 4


@SETTINGS
@given(doc=values | st.dictionaries(keys, values, max_size=6))
def test_random_documents(folder: Path, doc: Any) -> None:
    _load(_write(folder, doc))


@SETTINGS
@given(data=st.data(), n=st.integers(min_value=1, max_value=3))
def test_mutated_valid_documents(folder: Path, data: st.DataObject, n: int) -> None:
    doc = copy.deepcopy(VALID)
    for _ in range(n):
        doc = _mutate(doc, data)
    path = _write(folder, doc)
    m = _load(path)
    if m is not None:  # what loads survives a round trip through YAML
        dumped = m.model_dump(mode="json")
        again = _load(_write(folder, dumped))
        assert again is not None and again.model_dump(mode="json") == dumped


@SETTINGS
@given(content=st.binary(max_size=400))
def test_random_bytes(folder: Path, content: bytes) -> None:
    path = folder / "m.yaml"
    path.write_bytes(content)
    _load(path)


@SETTINGS
@given(text=st.text(alphabet="{}[]:,-?|>!&*#%@`'\"\\ \t\n.0123456789abcyz~", max_size=200))
def test_random_yaml_like_text(folder: Path, text: str) -> None:
    path = folder / "m.yaml"
    path.write_text(text)
    _load(path)
