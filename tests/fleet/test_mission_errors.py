"""Malformed mission files: each one fails with exit code 2 and one line naming the file, line and field path."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from uavplan.errors import MissionError
from uavplan.fleet.cli import main
from uavplan.fleet.mission import MissionFileError, load_mission

# A valid mission; every case below edits some of its lines (by number, so that the expected line is exact).
# Replacing a line by "" removes it without moving the others.
BASE = """\
version: 1
site:
  name: harbour
  origin: {latitude_deg: 47.0, longitude_deg: 8.5, altitude_amsl_m: 410.0}
  bounds: {min_enu_m: [-60, -60, 0], max_enu_m: [60, 60, 40]}
  geofence:
    polygon_enu_m: [[-50, -50], [50, -50], [50, 50], [-50, 50]]
    floor_m: 0.0
    ceiling_m: 35.0
environment:
  corrosivity: C3
airframes:
  - name: heavy
    mass_kg: 0.8
    tau_max_nm: 0.07
    v_max_mps: [2.0, 2.0, 1.0]
obstacles:
  - name: hangar
    mesh: {file: meshes/cube.obj, position_m: [10, 5, 0], scale: 2.0}
  - {name: tower, box: {center_m: [0, 20, 10], size_m: [4, 4, 20]}}
  - {name: tree, sphere: {center_m: [-20, 5, 3], radius_m: 2}}
vehicles:
  - id: uav1
    start: {position_m: [0, 0, 2], yaw_deg: 0}
    goal: {position_m: [30, 30, 2], yaw_deg: 90}
    safety_radius_m: 0.3
    weighting:
      alpha: 0.5
  - id: uav2
    airframe: heavy
    start: {position_m: [5, 0, 2]}
    goal: {position_m: [-30, 30, 5]}
planner: {particles: 24, iterations: 10}
"""
N_BASE = BASE.count("\n")


def edit(changes: dict[int, str]) -> str:
    """BASE with 1-based lines replaced; a key past the end appends the line there."""
    lines = BASE.splitlines()
    for n, text in sorted(changes.items()):
        if n <= len(lines):
            lines[n - 1] = text
        else:
            lines.extend([""] * (n - len(lines) - 1) + [text])
    return "\n".join(lines) + "\n"


ALL = ("id, airframe, serial, pack, start, goal, via, safety_radius_m, t_max_s, energy_budget_j, fixed_altitude, "
       "priority, weighting, mavlink_system_id")

CASES: dict[str, tuple[dict[int, str], str]] = {
    # name: (line edits, the exact start of the message after "m.yaml:")
    "wrong type (quoted number)": (
        {26: '    safety_radius_m: "0.3"'},
        "26: vehicles[0].safety_radius_m: must be a number, got '0.3' (a string); write it without quotes"),
    "exponent without a decimal point": (
        {14: "    mass_kg: 8e-1"},
        "14: airframes[0].mass_kg: must be a number, got '8e-1' (a string); YAML 1.1 reads an exponent without a "
        "decimal point as text: write e.g. 1.0e-3"),
    "wrong type (boolean for a number)": (
        {26: "    safety_radius_m: true"},
        "26: vehicles[0].safety_radius_m: must be a number, got true (a boolean)"),
    "wrong type (mapping for a list)": (
        {16: "    v_max_mps: {x: 2}"},
        "16: airframes[0].v_max_mps: must be a list of 3, got a mapping with keys 'x'"),
    "missing required field": (
        {25: ""},
        "23: vehicles[0].goal: required field missing"),
    "missing required section": (
        {n: "" for n in range(2, 10)},
        "1: site: required field missing"),
    "unknown key, top level": (
        {N_BASE + 1: "speed_mps: 3"},
        f"{N_BASE + 1}: speed_mps: unknown key (allowed: version, site, environment, airframes, obstacles, "
        f"packs, vehicles, planner, deconfliction, outputs)"),
    "unknown key, nested": (
        {26: "    max_speed_mps: 3.0"},
        f"26: vehicles[0].max_speed_mps: unknown key (allowed: {ALL})"),
    "unknown key, nested with a suggestion": (
        {26: "    safety_radius: 0.3"},
        f"26: vehicles[0].safety_radius: unknown key, did you mean 'safety_radius_m'? (allowed: {ALL})"),
    "aging coefficient out of range": (
        {16: "    aging: {pack_energy_j: -5.0}"},
        "16: airframes[0].aging.pack_energy_j: must be in [10, 1e+09], got -5.0"),
    "aging retire limit above 1": (
        {16: "    aging: {retire_damage: 1.5}"}, "16: airframes[0].aging.retire_damage: must be in (0, 1], got 1.5"),
    "unknown aging key": (
        {16: "    aging: {pack_energy: 1.0}"},
        "16: airframes[0].aging.pack_energy: unknown key, did you mean 'pack_energy_j'? (allowed: "),
    "duplicate serial": (
        {16: "    serial: HV-1", 27: "    serial: HV-1", 28: ""},
        "29: vehicles[1].serial: duplicate serial 'HV-1' (first used by vehicles[0])"),
    "explicit serial equal to an implicit one": (
        {27: "    serial: harbour/uav2", 28: ""},
        "29: vehicles[1].serial: duplicate serial 'harbour/uav2' (first used by vehicles[0])"),
    "airframe serial flown by two vehicles": (
        {16: "    serial: HV-1", 26: "    airframe: heavy"},
        "29: vehicles[1].serial: airframe 'heavy' has serial 'HV-1', which names one physical vehicle, but "
        "vehicles uav1, uav2 would all fly it: give each vehicle its own serial"),
    "serial with a space": (
        {27: "    serial: 'bad serial'", 28: ""},
        "27: vehicles[0].serial: must match ^[A-Za-z0-9][A-Za-z0-9._/-]*$, got 'bad serial'"),
    "unknown key in a flow mapping": (
        {19: "    mesh: {file: meshes/cube.obj, colour: red}"},
        "19: obstacles[0].mesh.colour: unknown key (allowed: file, position_m, rpy_deg, scale)"),
    "duplicate vehicle id": (
        {29: "  - id: uav1"},
        "29: vehicles[1].id: duplicate vehicle id 'uav1' (first used by vehicles[0])"),
    "duplicate obstacle name": (
        {21: "  - {name: tower, sphere: {center_m: [-20, 5, 3], radius_m: 2}}"},
        "21: obstacles[2].name: duplicate obstacle name 'tower' (first used by obstacles[1])"),
    "unknown airframe": (
        {30: "    airframe: heavvy"},
        "30: vehicles[1].airframe: unknown airframe 'heavvy' (defined: table1, heavy)"),
    "redefining table1": (
        {13: "  - name: table1"},
        "13: airframes[0].name: 'table1' is the built-in Table 1 airframe and may not be redefined; choose "
        "another name (and 1 more error)"),
    "airframe that cannot hover": (
        {15: "    tau_max_nm: 0.04"},
        "15: airframes[0].tau_max_nm: airframe 'heavy' cannot hover: hover rotor torque"),
    "missing mesh file": (
        {19: "    mesh: {file: meshes/hangar.stl}"},
        "19: obstacles[0].mesh.file: obstacle 'hangar': mesh file meshes/hangar.stl not found (relative to m.yaml)"),
    "mesh file of an unknown format": (
        {19: "    mesh: {file: meshes/cube.txt}"},
        "19: obstacles[0].mesh.file: must name an STL, OBJ, PLY, GLB or GLTF file, got 'meshes/cube.txt'"),
    "degenerate mesh": (
        {19: "    mesh: {file: meshes/flat.obj}"},
        "18: obstacles[0]: obstacle 'hangar': mesh file meshes/flat.obj is degenerate: all 2 faces have zero area"),
    "empty mesh file": (
        {19: "    mesh: {file: meshes/empty.stl}"},
        "18: obstacles[0]: obstacle 'hangar': mesh file meshes/empty.stl contains no triangles"),
    "mesh with non-finite vertices": (
        {19: "    mesh: {file: meshes/nan.obj}"},
        "18: obstacles[0]: obstacle 'hangar': mesh file meshes/nan.obj has non-finite vertex coordinates"),
    "YAML syntax error": (
        {11: "  corrosivity: C3: C4"},
        "11: YAML syntax error: mapping values are not allowed here"),
    "YAML key given twice": (
        {26: "    start: {position_m: [1, 1, 2]}"},
        "26: vehicles[0].start: duplicate key 'start' (first given on line 24)"),
    "goal outside bounds": (
        {25: "    goal: {position_m: [70, 30, 2], yaw_deg: 90}"},
        "25: vehicles[0].goal.position_m: goal (70, 30, 2) m lies outside site.bounds: must have x in [-60, 60] m"),
    "start outside geofence": (
        {24: "    start: {position_m: [55, 0, 2], yaw_deg: 0}"},
        "24: vehicles[0].start.position_m: start (55, 0, 2) m lies outside site.geofence.polygon_enu_m "
        "(x, y = 55, 0 m)"),
    "goal above geofence ceiling": (
        {32: "    goal: {position_m: [-30, 30, 38]}"},
        "32: vehicles[1].goal.position_m: goal (-30, 30, 38) m lies above site.geofence.ceiling_m 35 m"),
    "yaw_turn on the start": (
        {24: "    start: {position_m: [0, 0, 2], yaw_deg: 0, yaw_turn: clockwise}"},
        "24: vehicles[0].start.yaw_turn: the start has no turn to it: give yaw_turn on via points and the goal, got "
        "'clockwise' on start"),
    "unknown yaw_turn": (
        {25: "    goal: {position_m: [30, 30, 2], yaw_deg: 90, yaw_turn: left}"},
        "25: vehicles[0].goal.yaw_turn: must be one of 'shorter', 'counterclockwise' or 'clockwise', got 'left'"),
    "negative safety radius": (
        {26: "    safety_radius_m: -1.0"},
        "26: vehicles[0].safety_radius_m: must be in [0.02, 10], got -1.0"),
    "negative v_max": (
        {16: "    v_max_mps: [2.0, -2.0, 1.0]"},
        "16: airframes[0].v_max_mps[1]: must be in [0.1, 30], got -2.0"),
    "alpha out of range": (
        {28: "      alpha: 1.5"},
        "28: vehicles[0].weighting.alpha: must be in [0, 1], got 1.5"),
    "alpha not finite": (
        {28: "      alpha: .nan"},
        "28: vehicles[0].weighting.alpha: must be a finite number, got nan"),
    "bad corrosivity": (
        {11: "  corrosivity: C9"},
        "11: environment.corrosivity: must be one of 'C1', 'C2', 'C3', 'C4', 'C5' or 'CX', got 'C9'"),
    "obstacle with two kinds": (
        {21: "  - {name: tree, sphere: {center_m: [-20, 5, 3], radius_m: 2}, box: {center_m: [0, 0, 0], "
             "size_m: [1, 1, 1]}}"},
        "21: obstacles[2]: obstacle 'tree' needs exactly one of mesh, box, sphere, cylinder, got box and sphere"),
    "obstacle without a kind": (
        {21: "  - {name: tree}"},
        "21: obstacles[2]: obstacle 'tree' needs exactly one of mesh, box, sphere, cylinder, got none"),
    "bounds min >= max": (
        {5: "  bounds: {min_enu_m: [-60, -60, 0], max_enu_m: [60, 60, 0]}"},
        "5: site.bounds.max_enu_m: must be above min_enu_m on every axis, got min_enu_m (-60, -60, 0) and "
        "max_enu_m (60, 60, 0) (axis z)"),
    "position with two coordinates": (
        {25: "    goal: {position_m: [30, 30], yaw_deg: 90}"},
        "25: vehicles[0].goal.position_m: must have exactly 3 items, got 2: [30, 30]"),
    "self-intersecting geofence": (
        {7: "    polygon_enu_m: [[-50, -50], [50, 50], [50, -50], [-50, 50]]"},
        "7: site.geofence.polygon_enu_m: must be a simple polygon, got one that is not (Self-intersection"),
    "version != 1": (
        {1: "version: 2"},
        "1: version: must be 1 (the only mission format so far), got 2"),
    "empty vehicles list": (
        {22: "vehicles: []", **{n: "" for n in range(23, 33)}},
        "22: vehicles: must have at least 1 item, got 0"),
    "fixed altitude with a climb": (
        {30: "    fixed_altitude: true"},
        "32: vehicles[1].goal.position_m: fixed_altitude needs every point at the start altitude z = 2 m, "
        "got z = 5 m"),
    "name not lower case": (
        {23: "  - id: UAV1"},
        "23: vehicles[0].id: must be a lower-case name (a letter, then letters, digits, '_' or '-'; "
        "^[a-z][a-z0-9_-]*$), got 'UAV1'"),
    "more subproblems than particles": (
        {33: "planner: {particles: 4, subproblems: 8}"},
        "33: planner.subproblems: must be <= particles (4), got 8"),
    "integer given as a float": (
        {33: "planner: {particles: 24.0}"},
        "33: planner.particles: must be an integer, got 24.0 (a decimal number)"),
}


def _write_meshes(folder: Path) -> None:
    meshes = folder / "meshes"
    # two triangles, both with three collinear vertices: zero area
    (meshes / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n")
    (meshes / "empty.stl").write_bytes(b"")
    (meshes / "nan.obj").write_text("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n")


def _check(text: str | bytes, expected: str, capsys: pytest.CaptureFixture[str], name: str = "m.yaml") -> None:
    if isinstance(text, bytes):
        Path(name).write_bytes(text)
    else:
        Path(name).write_text(text)
    pattern = "^" + re.escape(f"{name}:{expected}" if expected[:1].isdigit() else f"{name}: {expected}")

    assert main(["validate", name]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.count("\n") == 1, err  # exactly one line
    assert re.match(pattern, err), f"\n  got: {err}  want: {pattern}"

    with pytest.raises(MissionFileError, match=pattern) as info:
        load_mission(name)
    assert isinstance(info.value, MissionError)
    assert "\n" not in str(info.value)


def test_base_is_valid(mission_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    Path("m.yaml").write_text(BASE)
    assert main(["validate", "m.yaml"]) == 0
    assert capsys.readouterr().out == "OK: m.yaml: site 'harbour', 2 vehicles, 3 obstacles\n"


@pytest.mark.parametrize("case", list(CASES))
def test_malformed_mission(case: str, mission_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write_meshes(mission_dir)
    changes, expected = CASES[case]
    _check(edit(changes), expected, capsys)


@pytest.mark.parametrize(("text", "expected"), [
    ("", "empty mission file: expected a mapping with the keys version, site, vehicles"),
    ("# only a comment\n", "empty mission file"),
    ("- a\n- b\n", "1: the top level must be a mapping with the keys version, site, vehicles, got ['a', 'b']"),
    ("\n\n42\n", "3: the top level must be a mapping with the keys version, site, vehicles, got 42"),
    ("version: 1\n---\nversion: 1\n", "2: YAML syntax error: expected a single document in the stream"),
    ("a: !!python/object:os.system {}\n", "1: YAML syntax error: could not determine a constructor for the tag"),
    ("version: 1\nwhen: 2024-13-01\n", "2: YAML syntax error: cannot read the value '2024-13-01': month must be"),
    ("version: 1\nsite: {name: x\n", "3: YAML syntax error: expected ',' or '}', but got '<stream end>'"),
    ("version: 1\n\x07\n", "2: YAML syntax error: the control character U+0007 is not allowed in YAML"),
    (b"version: 1\n\xff\xfe\n", "2: not UTF-8 text: byte 0xff at offset 11 cannot be decoded"),
])
def test_unreadable_documents(text: str | bytes, expected: str, mission_dir: Path,
                              capsys: pytest.CaptureFixture[str]) -> None:
    _check(text, expected, capsys)


def test_missing_file(mission_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", "missions/nope.yaml"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("missions/nope.yaml: mission file not found (looked for ")
    with pytest.raises(MissionFileError, match=r"^missions/nope\.yaml: mission file not found"):
        load_mission("missions/nope.yaml")
    with pytest.raises(MissionFileError, match=r"^meshes: is a folder, not a mission file$"):
        load_mission("meshes")


def test_every_error_is_kept_sorted_by_line(mission_dir: Path) -> None:
    text = edit({26: "    safety_radius_m: -1.0", 11: "  corrosivity: C9", 28: "      alpha: 2"})
    Path("m.yaml").write_text(text)
    with pytest.raises(MissionFileError, match=r"^m\.yaml:11: environment\.corrosivity: .* \(and 2 more errors\)$"
                       ) as info:
        load_mission("m.yaml")
    assert [(line, path) for line, path, _ in info.value.errors] == [
        (11, "environment.corrosivity"), (26, "vehicles[0].safety_radius_m"), (28, "vehicles[0].weighting.alpha")]
    assert info.value.errors[1][2] == "must be in [0.02, 10], got -1.0"
    assert (info.value.source, info.value.line, info.value.path) == ("m.yaml", 11, "environment.corrosivity")


def test_block_mapping_errors_point_at_the_key(mission_dir: Path) -> None:
    """A missing key inside a block mapping is reported at the line of the key that opens the mapping."""
    Path("m.yaml").write_text(edit({8: "", 9: "    ceiling_m: 35.0", 7: "    polygon: []"}))
    with pytest.raises(MissionFileError) as info:
        load_mission("m.yaml")
    assert info.value.errors[0][:2] == (6, "site.geofence.polygon_enu_m")
    assert info.value.errors[0][2] == "required field missing"
    assert info.value.errors[1][:2] == (7, "site.geofence.polygon")


def test_merge_keys_and_anchors_are_followed(mission_dir: Path) -> None:
    """YAML anchors, aliases and merge keys are plain YAML: errors inside them point at where they are written."""
    text = edit({23: "  - &first {id: uav1, start: {position_m: [0, 0, 2]}, goal: {position_m: [30, 30, 2]}}",
                 24: "", 25: "", 26: "", 27: "", 28: "",
                 29: "  - <<: *first", 30: "    id: uav2", 31: "    safety_radius_m: 0", 32: ""})
    Path("m.yaml").write_text(text)
    with pytest.raises(MissionFileError,
                       match=r"^m\.yaml:31: vehicles\[1\]\.safety_radius_m: must be in \[0\.02, 10\], got 0$"):
        load_mission("m.yaml")
