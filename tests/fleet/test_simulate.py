"""``uavplan-fleet simulate``: a short mission's exports flown in rotorpy, and the airframe it is built from."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from uavplan import TABLE1

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')

SHORT: dict[str, Any] = {
    "version": 1,
    "site": {"name": "short", "origin": {"latitude_deg": 47.0, "longitude_deg": 8.5, "altitude_amsl_m": 400.0},
             "bounds": {"min_enu_m": [-8, -8, 0], "max_enu_m": [8, 8, 6]}},
    "obstacles": [{"name": "post", "cylinder": {"center_xy_m": [0.0, 1.5], "radius_m": 0.3, "z_min_m": 0,
                                                "z_max_m": 5}}],
    "vehicles": [
        {"id": "a", "start": {"position_m": [-3, 0, 2]}, "goal": {"position_m": [3, 0, 2]}, "fixed_altitude": True},
        {"id": "b", "start": {"position_m": [-3, 3.5, 2.5]}, "goal": {"position_m": [3, 3.5, 2.5]},
         "fixed_altitude": True},
    ],
    "planner": {"particles": 16, "iterations": 20, "subproblems": 4, "seed": 1, "waypoints": 2},
}


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", *args], capture_output=True, text=True,
                          timeout=600, cwd=cwd)


@pytest.fixture(scope="module")
def planned(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("sim")
    (tmp / "short.yaml").write_text(yaml.safe_dump(SHORT))
    proc = _cli("plan", str(tmp / "short.yaml"), "-o", str(tmp / "out"), "--no-publish",
                "--start-at", "2026-05-01T09:30:00Z", cwd=tmp)
    assert proc.returncode == 0, proc.stderr
    return tmp / "out"


def test_rotorpy_vehicle_is_the_airframe():
    from rotorpy.vehicles.multirotor import Multirotor

    from uavplan.fleet.simulate import rotorpy_parameters

    v = Multirotor(rotorpy_parameters(TABLE1), aero=False)
    arm, k = TABLE1.arm_m, TABLE1.drag_coef_nms2 / TABLE1.thrust_coef_ns2
    mixer = np.array([[1, 1, 1, 1], [0, arm, 0, -arm], [-arm, 0, arm, 0], [k, -k, k, -k]])  # quadrotor.md, '+' frame
    np.testing.assert_allclose(v.f_to_TM, mixer, atol=1e-15)
    # hover: m g / 4 = b w^2 at w_h = 225.6 rad/s (quadrotor.md; rotorpy's g = 9.81, ours 9.806)
    assert math.sqrt(TABLE1.mass_kg * 9.81 / 4 / v.k_eta) == pytest.approx(225.63, rel=5e-4)
    assert v.rotor_speed_max == pytest.approx(258.2, abs=0.05)  # sqrt(tau_max / d): the motors' limit


def test_simulate_flies_the_exports_within_their_allowances(planned: Path):
    proc = _cli("simulate", str(planned), "--json", "--workers", "2", cwd=planned)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["violations"] == []
    summary = json.loads((planned / "summary.json").read_text())
    files = {k for k, v in summary["flown"]["vehicles"].items() if v["mission_file"]["certified"]}
    for v in report["vehicles"]:
        assert v["min_clearance_m"] > 0  # the full safety radius kept, exact FCL distance of the flown path
        # the model the exports were certified under holds: at every sample within the allowance that applies there
        assert v["model_excess_m"] <= 0 and v["max_model_deviation_m"] >= v["model_excess_m"] + v["allowance_m"] - 1e-9
        assert 0 < v["flight_time_s"] < 60
        expected = "mission" if v["scenario"] == "missions" and v["vehicle"] in files else "setpoints"
        assert v["flew"] == expected
    assert {p["scenario"] for p in report["pairs"]} == {"setpoints", "missions"}
    assert all(p["min_separation_margin_m"] >= 0 for p in report["pairs"])
    from uavplan.io.archive import read_archive

    archive = read_archive(planned / "short.mcap")
    assert archive.messages["/simulate/report"][0][1]["violations"] == []
    assert {"/simulate/setpoints/a", "/simulate/missions/b", "/a/trajectory"} <= set(archive.messages)


def test_simulate_exits_1_when_the_flight_enters_an_obstacle(planned: Path, tmp_path: Path):
    """The same exports in a site with a box where vehicle a lands: one line naming it, exit 1."""
    import shutil

    from mcap.reader import make_reader

    from uavplan.io.archive import ArchiveWriter

    out = tmp_path / "out"
    shutil.copytree(planned, out)
    src = planned / "short.mcap"
    with open(src, "rb") as fh, ArchiveWriter(out / "short.mcap") as w:
        reader = make_reader(fh)
        for schema, channel, message in reader.iter_messages():
            assert schema is not None  # every channel of ours has one
            w.schema(schema.name, bytes(schema.data))
            w.channel(channel.topic, schema.name, dict(channel.metadata))
            w.put_bytes(channel.topic, message.log_time, bytes(message.data))
        for a in reader.iter_attachments():
            data = a.data
            if a.name == "short.yaml":
                doc = yaml.safe_load(data)
                doc["obstacles"].append({"name": "crate", "box": {"center_m": [3.0, 0.0, 1.5], "size_m": [1, 1, 3]}})
                data = yaml.safe_dump(doc).encode()
            w.attach(a.name, a.media_type, bytes(data), a.log_time)
    proc = _cli("simulate", str(out), "--scenario", "setpoints", "--no-archive", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    lines = [s for s in proc.stderr.splitlines() if s.startswith("uavplan-fleet:")]
    assert lines and "'crate'" in lines[0] and "setpoints: a" in lines[0]


def test_simulate_refuses_a_folder_without_a_run(tmp_path: Path):
    proc = _cli("simulate", str(tmp_path), cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "no summary.json" in proc.stderr
