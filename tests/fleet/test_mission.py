"""Valid mission files: the bundled missions, a round trip through every section, and the core conversions."""

from __future__ import annotations

import json
import math
import re
import shutil
import typing
from pathlib import Path

import numpy as np
import pytest
import trimesh
import yaml
from pydantic import BaseModel

from uavplan import TABLE1, Airframe, Box, MissionProblem, Sphere, VerticalCylinder, Weighting, World
from uavplan.errors import MissionError
from uavplan.fleet.cli import main
from uavplan.fleet.mission import (
    Mission,
    MissionFileError,
    ObstacleSpec,
    VehicleSpec,
    adapter,
    load_mission,
    mission_meshes,
    validate_file,
)
from uavplan.problem import ViolationWeights
from uavplan.scenarios import PAPER_OBSTACLES, paper_problem

DATA = Path(__file__).parent / "data"
REPO = Path(__file__).parents[2]


@pytest.fixture
def full(tmp_path: Path) -> Path:
    """data/full.yaml (every section and optional field) with its mesh, copied to a scratch folder."""
    shutil.copytree(DATA, tmp_path / "site")
    return tmp_path / "site" / "full.yaml"


# ---- the bundled missions ---------------------------------------------------------------------------------------

def test_paper_mission_is_the_table2_scenario() -> None:
    m = load_mission(REPO / "missions" / "paper.yaml")
    assert adapter.primitives(m) == PAPER_OBSTACLES  # same names, centres, radii; cylinders infinite in z
    (v,) = m.vehicles
    b = m.site.bounds
    problem = MissionProblem(
        start=adapter.pose(v.start), goal=adapter.pose(v.goal),
        world=World.of(adapter.primitives(m), b.min_enu_m, b.max_enu_m), airframe=adapter.airframe(m, v.airframe),
        safety_radius_m=v.safety_radius_m, v_max_mps=adapter.v_max(m, v.airframe), t_max_s=v.t_max_s,
        fixed_altitude=v.fixed_altitude, weighting=adapter.weighting(v), name="paper")
    assert problem == paper_problem()
    assert (m.planner.particles, m.planner.iterations, m.planner.subproblems) == (48, 100, 8)


@pytest.mark.parametrize("path", sorted((REPO / "missions").glob("*.yaml")), ids=lambda p: p.name)
def test_bundled_missions_validate(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"OK: {path}: site '") and out.endswith(" obstacles\n")


# ---- round trip -------------------------------------------------------------------------------------------------

def _all_fields(model: type[BaseModel], seen: set[type[BaseModel]] | None = None) -> set[tuple[str, str]]:
    """(class, field) for every field of ``model`` and the models nested in it."""
    seen = set() if seen is None else seen
    if model in seen:
        return set()
    seen.add(model)
    out = {(model.__name__, f) for f in model.model_fields}
    for field in model.model_fields.values():
        stack = [field.annotation]
        while stack:
            tp = stack.pop()
            if isinstance(tp, type) and issubclass(tp, BaseModel):
                out |= _all_fields(tp, seen)
            else:
                stack.extend(typing.get_args(tp))
    return out


def _fields_set(obj: object) -> set[tuple[str, str]]:
    if isinstance(obj, BaseModel):
        out = {(type(obj).__name__, f) for f in obj.model_fields_set}
        for f in type(obj).model_fields:
            out |= _fields_set(getattr(obj, f))
        return out
    if isinstance(obj, tuple):
        return set().union(*(_fields_set(x) for x in obj)) if obj else set()
    return set()


def test_full_example_uses_every_field(full: Path) -> None:
    m = load_mission(full)
    assert _fields_set(m) == _all_fields(Mission)


def test_round_trip_keeps_every_value(full: Path) -> None:
    m = load_mission(full)
    dumped = m.model_dump(mode="json")
    again_path = full.with_name("again.yaml")
    again_path.write_text(yaml.safe_dump(dumped, sort_keys=False))
    again = load_mission(again_path)
    assert again.model_dump(mode="json") == dumped
    assert again.model_dump() == m.model_dump()  # tuples, floats and None survive YAML
    assert again == m and hash(again) == hash(m)  # equal contents; the source file is not part of equality
    assert Mission.model_validate(dumped, context={"base_dir": full.parent}).model_dump() == m.model_dump()
    assert again.content_hash() != m.content_hash()  # different text, same meaning


# ---- conversions ------------------------------------------------------------------------------------------------

def test_poses_are_converted_to_radians(full: Path) -> None:
    m = load_mission(full)
    uav1, uav2 = m.vehicles
    assert adapter.pose(uav1.start) == (0.0, 0.0, 2.0, 0.0)
    assert adapter.pose(uav1.goal) == pytest.approx((30.0, 30.0, 2.0, math.pi / 2), abs=0, rel=1e-15)
    (via,) = adapter.via_poses(uav1)
    assert via == pytest.approx((15.0, -10.0, 2.0, math.pi / 4), rel=1e-15)
    assert adapter.pose(uav2.start) == (5.0, 0.0, 2.0, 0.0)  # yaw_deg defaults to 0
    assert adapter.pose(uav2.goal)[3] == pytest.approx(-math.pi / 2, rel=1e-15)
    assert all(isinstance(x, float) for x in adapter.pose(uav2.goal))


def test_weighting_is_normalised_like_the_core(full: Path) -> None:
    uav1, uav2 = load_mission(full).vehicles
    w = adapter.weighting(uav1)
    raw = np.array([2.0, 1.0, 1.0, 0.5, 0.0])
    np.testing.assert_allclose(w.preference, raw / raw.sum(), rtol=1e-15)  # lambda / sum(lambda)
    assert w == Weighting(preference=(2.0, 1.0, 1.0, 0.5, 0.0), alpha=0.3, beta=50.0,
                          omega=ViolationWeights(obstacle=2.0, boundary=3.0, separation=2.0, energy_budget=1.5,
                                                 geofence=2.0))
    assert adapter.weighting(uav2) == Weighting()  # every key defaults to 1: the core's equal preference


def test_airframes(full: Path) -> None:
    m = load_mission(full)
    assert adapter.airframe(m, "table1") is TABLE1
    assert adapter.airframe(m, "heavy") == Airframe(mass_kg=0.8, ixx_kg_m2=0.08, iyy_kg_m2=0.08, izz_kg_m2=0.15,
                                           arm_m=0.25, tau_max_nm=0.07)
    assert adapter.airframe(m, "heavy").name == "heavy"
    assert adapter.v_max(m, "heavy") == (2.0, 2.0, 1.0)
    assert adapter.v_max(m, "table1") == (2.0, 2.0, 2.0)
    assert m.airframes[0].serial == "HV-0001"
    with pytest.raises(MissionError, match=r"^unknown airframe 'light' \(defined: table1, heavy\)$"):
        adapter.airframe(m, "light")
    assert m.vehicle("uav2").airframe == "table1"
    with pytest.raises(MissionError, match="unknown vehicle 'uav9'"):
        m.vehicle("uav9")


def test_obstacle_primitives(full: Path) -> None:
    m = load_mission(full)
    hangar, tower, tree, pole = m.obstacles
    assert [o.kind for o in m.obstacles] == ["mesh", "box", "sphere", "cylinder"]
    assert adapter.primitive(tower) == Box("tower", (0.0, 20.0, 10.0), (4.0, 4.0, 20.0), math.radians(15))
    assert adapter.primitive(tree) == Sphere("tree", (-20.0, 5.0, 3.0), 2.0)
    assert adapter.primitive(pole) == VerticalCylinder("pole", (1.0, -20.0), 0.3, 0.0, 12.0)
    assert adapter.primitives(m) == (adapter.primitive(tower), adapter.primitive(tree), adapter.primitive(pole))
    assert m.mesh_obstacles() == (hangar,)
    with pytest.raises(MissionError, match="obstacle 'hangar' is a mesh, not a primitive"):
        adapter.primitive(hangar)
    open_cyl = ObstacleSpec.model_validate({"name": "c", "cylinder": {"center_xy_m": [0, 0], "radius_m": 1}})
    assert adapter.primitive(open_cyl) == VerticalCylinder("c", (0.0, 0.0), 1.0)  # unbounded in z


def test_mesh_path_is_resolved_against_the_mission_file(full: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(full.parent.parent)
    m = load_mission("site/full.yaml")
    hangar = m.obstacles[0]
    assert hangar.mesh is not None
    assert hangar.resolved_path == hangar.mesh.resolved_path == full.parent / "meshes" / "cube.obj"
    assert hangar.resolved_path.is_absolute()
    assert m.obstacles[1].resolved_path is None
    assert set(mission_meshes(m)) == {"hangar"}
    assert m.location("obstacles", 0) == "site/full.yaml:33: obstacles[0]"
    assert m.location("vehicles", 1, "goal", "position_m") == "site/full.yaml:60: vehicles[1].goal.position_m"


def test_source_and_content_hash(full: Path, tmp_path: Path) -> None:
    m = load_mission(full)
    assert m.source_path == full
    assert m.source_text == full.read_text()
    h = m.content_hash()
    assert len(h) == 64 and int(h, 16) >= 0
    assert load_mission(full).content_hash() == h  # stable
    moved = tmp_path / "elsewhere"
    shutil.copytree(full.parent, moved)
    assert load_mission(moved / "full.yaml").content_hash() == h  # content, not location

    mesh = full.parent / "meshes" / "cube.obj"
    mesh.write_text(mesh.read_text() + "\n# a comment changes the bytes\n")
    assert load_mission(full).content_hash() != h  # the mesh bytes are part of it
    full.write_text(full.read_text().replace("# A mission", "#  A mission"))
    assert load_mission(full).content_hash() not in (h, load_mission(moved / "full.yaml").content_hash())


def test_validating_a_mapping_directly() -> None:
    """Without a file: the same rules apply; semantic errors still name their field."""
    doc = yaml.safe_load((REPO / "missions" / "paper.yaml").read_text())
    m = Mission.model_validate(doc)
    assert m.source_path is None and m.source_text is None
    assert len(m.content_hash()) == 64
    doc["vehicles"].append(dict(doc["vehicles"][0]))
    with pytest.raises(ValueError, match=r"vehicles\[1\]\.id: duplicate vehicle id 'uav1'"):
        Mission.model_validate(doc)


def test_planner_helpers(full: Path) -> None:
    p = load_mission(full).planner
    settings = adapter.planner_settings(p)
    assert (settings.method, settings.time_law, settings.n_waypoints) == ("bspline", "linear", 4)
    assert (adapter.algorithm(p).n_particles, adapter.algorithm(p).n_subproblems) == (24, 4)
    assert adapter.termination(p).n == 10


def test_models_are_frozen_and_closed(full: Path) -> None:
    m = load_mission(full)
    with pytest.raises(ValueError, match="frozen"):
        m.vehicles[0].safety_radius_m = 1.0  # type: ignore[misc]
    for model in (Mission, VehicleSpec, ObstacleSpec):
        assert model.model_config.get("extra") == "forbid" and model.model_config.get("frozen") is True


def test_validate_file_is_load_mission(full: Path) -> None:
    assert validate_file(full).model_dump() == load_mission(full).model_dump()
    with pytest.raises(MissionFileError):
        validate_file(full.with_name("absent.yaml"))


# ---- the JSON schema --------------------------------------------------------------------------------------------

def test_schema_command(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["title"] == "uavplan mission file"
    assert list(schema["properties"]) == list(Mission.model_fields)
    assert schema["required"] == ["version", "site", "vehicles"]
    assert schema["additionalProperties"] is False
    vehicle = schema["$defs"]["VehicleSpec"]["properties"]
    assert vehicle["safety_radius_m"] == {"default": 0.3, "description": vehicle["safety_radius_m"]["description"],
                                          "minimum": 0.02, "maximum": 10, "title": "Safety Radius M",
                                          "type": "number", "x-core-parameter": "MissionProblem.safety_radius_m"}
    assert ", m, in [0.02, 10]" in vehicle["safety_radius_m"]["description"]
    assert schema["properties"]["version"]["const"] == 1


def test_readme_example_is_valid(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = (REPO / "missions" / "README.md").read_text()
    example = re.search(r"## Example\n\n```yaml\n(.*?)```", text, re.S)
    assert example is not None
    (tmp_path / "meshes").mkdir()
    trimesh.load(DATA / "meshes" / "cube.obj").export(tmp_path / "meshes" / "hangar.stl")
    (tmp_path / "example.yaml").write_text(example.group(1))
    assert main(["validate", str(tmp_path / "example.yaml")]) == 0, capsys.readouterr().err


def test_readme_documents_every_aging_coefficient() -> None:
    import dataclasses

    from uavplan.aging import FIELD_DOCS, AgingParameters

    text = (REPO / "missions" / "README.md").read_text()
    for f in dataclasses.fields(AgingParameters):
        unit, doc = FIELD_DOCS[f.name]
        assert f"| `{f.name}` | {unit} | {f.default:g} |" in text, f.name
        assert doc in text


def test_system_ids_of_a_fleet_larger_than_one_mavlink_network_stay_valid() -> None:
    """600 vehicles, two with ids of their own: every id a valid vehicle id (1..254), the given ones kept and
    never handed out again, and the automatic ones distinct within each run of 252 (the free ids), so vehicles
    that share an id are a whole network apart."""
    from types import SimpleNamespace

    from uavplan.fleet.mission.identity import system_ids

    given = {"v10": 7, "v400": 254}
    vehicles = [SimpleNamespace(id=f"v{k}", mavlink_system_id=given.get(f"v{k}")) for k in range(600)]
    ids = system_ids(typing.cast(list, vehicles))
    assert all(1 <= i <= 254 for i in ids.values())
    assert ids["v10"] == 7 and ids["v400"] == 254
    auto = [ids[v.id] for v in vehicles if v.id not in given]
    assert 7 not in auto and 254 not in auto
    free = 252
    for start in range(0, len(auto), free):
        run = auto[start:start + free]
        assert len(set(run)) == len(run)
    assert auto[:3] == [1, 2, 3] and auto[free] == 1  # the second network starts again from the smallest
