"""A fleet run's MCAP archive: round trip of every channel, Foxglove schemas, and recovery of a truncated file."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from uavplan.fleet.archive import write_run_archive
from uavplan.fleet.mission import load_mission
from uavplan.fleet.pipeline import run_mission
from uavplan.io.archive import ArchiveWarning, read_archive

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')

ROOT = Path(__file__).resolve().parents[2]
# the reference copies in shared/, beside the checkout (CI lays one there too); else the package's own copies
SCHEMAS = next((p for p in (ROOT.parent / "shared" / "reference" / "foxglove-schemas",
                            Path("/work/shared/reference/foxglove-schemas")) if p.exists()),
               ROOT / "io" / "schemas")


@pytest.fixture(scope="module")
def archived(tmp_path_factory):
    import os

    os.environ.setdefault("UAVPLAN_CACHE", str(tmp_path_factory.mktemp("cache")))
    mission = load_mission(ROOT / "missions" / "paper.yaml")
    run = run_mission(mission)
    assert run.result.success
    path = write_run_archive(tmp_path_factory.mktemp("mcap") / "paper.mcap", run, run.summary(),
                             epoch_ns=1_700_000_000 * 10**9, chunk_size=4096)
    return path, run, mission


def traj_positions_xy(run, t):
    return run.result.plans["uav1"].trajectory.positions(t)[:, :2]


def test_round_trip_of_every_channel(archived):
    path, run, mission = archived
    got = read_archive(path)
    assert got.complete
    assert set(got.messages) == {"/tf", "/scene", "/fleet/summary", "/uav1/trajectory", "/uav1/location",
                                 "/uav1/objectives", "/uav1/margins", "/uav1/pareto", "/uav1/convergence",
                                 "/uav1/plan", "/uav1/setpoints", "/uav1/aging"}
    aging = got.messages["/uav1/aging"][0][1]
    cert = run.result.plans["uav1"].certificate.aging
    assert aging["run_id"] == run.run_id == got.metadata["uavplan"]["run_id"] and not aging["committed"]
    assert aging["increment"]["damage"] == cert.damage.to_dict()  # the exact figures, unrounded
    assert aging["before"] == dict.fromkeys(aging["before"], 0.0)  # a new airframe
    assert aging["after"] == cert.damage.to_dict()
    plan_msg = got.messages["/uav1/plan"][0][1]  # the plan payload (as published) carries the prediction
    assert plan_msg["aging"]["predicted_increment"] == cert.damage.to_dict()
    assert plan_msg["aging"]["serial"] == "paper/uav1"
    sp = got.messages["/uav1/setpoints"]
    ned = np.array([m[1]["position_ned_m"] for m in sp])
    t_sp = np.array([m[1]["t_s"] for m in sp])
    np.testing.assert_allclose(ned[:, [1, 0]], traj_positions_xy(run, t_sp), atol=1e-12)  # NED (n, e) = ENU (y, x)
    pareto = got.messages["/uav1/pareto"][0][1]["solutions"]
    assert len(pareto) == mission.planner.subproblems  # one solution per subproblem
    conv = [m[1] for m in got.messages["/uav1/convergence"]]
    assert len(conv) == mission.planner.iterations + 1 and conv[-1]["evaluations"] > conv[0]["evaluations"]
    traj = run.result.plans["uav1"].trajectory
    poses = got.messages["/uav1/trajectory"][0][1]["poses"]
    t = np.arange(0.0, traj.t_f + 1e-9, 0.1)
    p = np.array([[q["position"][k] for k in "xyz"] for q in poses])
    np.testing.assert_allclose(p, traj.positions(t), atol=1e-12)  # JSON keeps doubles exactly
    tf = got.messages["/tf"]
    assert len(tf) == len(t) and [m[0] for m in tf] == sorted(m[0] for m in tf)
    assert tf[-1][0] - tf[0][0] == int(round(t[-1] * 1e9))  # log time = epoch + flight time
    obj = got.messages["/uav1/objectives"][0][1]
    assert obj["length_m"] == pytest.approx(run.result.plans["uav1"].objectives["length"])
    assert got.metadata["uavplan"]["content_hash"] == mission.content_hash()
    assert got.attachments["paper.yaml"] == mission.source_text.encode()
    margins = [m[1] for m in got.messages["/uav1/margins"]]
    assert min(m["torque_margin_nm"] for m in margins) >= 0 and min(m["speed_margin_mps"] for m in margins) >= 0


def test_foxglove_channels_validate_against_the_reference_schemas(archived):
    got = read_archive(archived[0])
    for topic, name in got.schemas.items():
        if not name.startswith("foxglove."):
            continue
        schema = json.loads((SCHEMAS / f"{name}.json").read_text())
        for _, msg in got.messages[topic][:50]:
            jsonschema.validate(msg, schema)


def test_truncated_archive_is_still_read_with_a_warning(archived, tmp_path):
    path = archived[0]
    raw = path.read_bytes()
    full = read_archive(path)
    total = sum(len(v) for v in full.messages.values())
    counts = []
    for frac in np.linspace(0.05, 0.95, 19):  # a killed writer: cut anywhere, mostly mid-chunk
        cut = tmp_path / f"cut{frac:.2f}.mcap"
        cut.write_bytes(raw[: int(len(raw) * frac)])
        with pytest.warns(ArchiveWarning, match="not finished"):
            got = read_archive(cut)
        assert not got.complete
        for topic, msgs in got.messages.items():  # what is recovered is exactly the start of each channel
            assert msgs == full.messages[topic][: len(msgs)]
        counts.append(sum(len(v) for v in got.messages.values()))
    assert counts == sorted(counts)  # a longer file never yields less
    assert any(0 < c < total for c in counts)  # some cuts fall inside the data: partial, not nothing
