"""`uavplan-fleet plan --cluster`: a LocalCluster run gives the files a local run gives; bad clusters exit 2."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')

ROOT = Path(__file__).resolve().parents[2]


def run_cli(*args: str, cwd: Path, env_cache: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "UAVPLAN_CACHE": str(env_cache)}
    return subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", *args], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=300)


def _small_site(tmp_path: Path) -> Path:
    """The bundled site (five vehicles, six meshes, a conflict to repair) with a small swarm."""
    shutil.copytree(ROOT / "missions" / "meshes", tmp_path / "meshes")
    doc = yaml.safe_load((ROOT / "missions" / "site.yaml").read_text())
    doc["planner"].update(particles=24, iterations=25, subproblems=4)
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_plan_on_a_local_cluster_writes_what_a_local_run_writes(tmp_path):
    mission = _small_site(tmp_path)
    start = ("--start-at", "2026-05-01T09:30:00Z")  # the same mission clock: the same stream stamps
    local = run_cli("plan", str(mission), "-o", str(tmp_path / "a"), "--no-publish", *start, cwd=tmp_path,
                    env_cache=tmp_path / "cache")
    dask = run_cli("plan", str(mission), "-o", str(tmp_path / "b"), "--no-publish", "--cluster", "local:2", *start,
                   cwd=tmp_path, env_cache=tmp_path / "cache")
    assert local.returncode == 0 and dask.returncode == 0, local.stderr + dask.stderr
    a = json.loads((tmp_path / "a" / "summary.json").read_text())
    b = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert a["conflicts_resolved"] >= 1 and a["success"]
    drop = {"plan_time_s"}  # wall time is the one thing allowed to differ
    assert [{k: v for k, v in x.items() if k not in drop} for x in a["vehicles"]] == \
           [{k: v for k, v in x.items() if k not in drop} for x in b["vehicles"]]
    assert a["messages"] == b["messages"] and a["min_separation_margin_m"] == b["min_separation_margin_m"]
    assert a["flown"] == b["flown"]  # the same exports certified as flown
    for v in a["vehicles"]:  # the exported setpoints and mission files are the same bytes
        for name in (f"{v['id']}.waypoints", f"{v['id']}.plan", f"{v['id']}.tlog"):
            assert (tmp_path / "a" / name).exists() == (tmp_path / "b" / name).exists()
            if (tmp_path / "a" / name).exists():
                assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    ex = b["execution"]
    assert ex["executor"] == "dask local:2 (2 workers)" and ex["workers_lost"] == [] and ex["notes"] == []
    # tasks travel without the meshes (the site's triangles pickle to about 1 MB, a task to some 15 kB)
    assert ex["task_payload_bytes"]["max"] * 40 < ex["site_bytes"]
    assert a["execution"]["executor"] == "in-process"


@pytest.mark.parametrize(("cluster", "text"), [
    ("local:nope", "cluster='local:nope': expected tcp://HOST:PORT"),
    ("local:0", "cluster='local:0': local:N needs N >= 1 workers"),
    (None, "no Dask scheduler answered within 1 s"),
])
def test_plan_with_a_bad_cluster_exits_2_with_one_line(tmp_path, monkeypatch, cluster, text):
    if cluster is None:
        with socket.socket() as s:  # a port nobody listens on
            s.bind(("127.0.0.1", 0))
            cluster = f"tcp://127.0.0.1:{s.getsockname()[1]}"
    monkeypatch.setenv("DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT", "1s")  # Dask's own connect timeout
    proc = run_cli("plan", str(ROOT / "missions" / "paper.yaml"), "-o", str(tmp_path / "out"), "--cluster",
                   cluster, cwd=tmp_path, env_cache=tmp_path / "cache")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("uavplan-fleet: ") and text in lines[0]
    assert not (tmp_path / "out").exists()


_QP_FALLBACK = """\
version: 1
site:
  name: wide
  origin: {latitude_deg: 46.6, longitude_deg: 14.2, altitude_amsl_m: 446.0}
  bounds: {min_enu_m: [-40, -40, 0], max_enu_m: [40, 40, 20]}
obstacles:
  - {name: block, box: {center_m: [0, 0, 5], size_m: [8, 8, 10]}}
vehicles:
  - id: a
    start: {position_m: [-35, -30, 4]}
    goal: {position_m: [35, 30, 4]}
    via: [{position_m: [30, -30, 4]}]
planner: {particles: 24, iterations: 30, subproblems: 4, seed: 1, waypoints: 6}
"""


def test_qp_fallback_plans_alike_on_one_process_two_processes_and_a_local_cluster(tmp_path):
    """Regression: on a site of 80 m with a via point (9 knots), swarm fits leave the SVR's closed form for the
    QP; the trajectory kept the OSQP solver, so --workers 2 died with "cannot pickle 'module' object" and
    --cluster with "cannot pickle 'osqp.ext_builtin.OSQPSolver'"."""
    import pickle

    from uavplan.fleet.mission import load_mission
    from uavplan.fleet.pipeline import run_mission

    mission_file = tmp_path / "wide.yaml"
    mission_file.write_text(_QP_FALLBACK)
    run = run_mission(load_mission(mission_file))
    plan = run.result.plans["a"]
    engine = plan.trajectory.path.engine if plan.trajectory is not None else None
    assert getattr(engine, "_solved", None) or getattr(engine, "_qp", None)  # the QP fallback was used
    assert pickle.loads(pickle.dumps(plan)).objectives == plan.objectives  # what a task returns pickles
    outs = {}
    for name, extra in (("one", ["--workers", "1"]), ("two", ["--workers", "2"]), ("dask", ["--cluster", "local:2"])):
        proc = run_cli("plan", str(mission_file), "-o", str(tmp_path / name), "--no-publish", *extra,
                       "--start-at", "2026-05-01T09:30:00Z", cwd=tmp_path, env_cache=tmp_path / "cache")
        assert proc.returncode == 0, proc.stderr
        outs[name] = json.loads((tmp_path / name / "summary.json").read_text())
    drop = {"plan_time_s"}
    rows = {k: [{f: v for f, v in x.items() if f not in drop} for x in d["vehicles"]] for k, d in outs.items()}
    assert rows["one"] == rows["two"] == rows["dask"]
    for ext in ("waypoints", "plan", "tlog"):  # on one mission clock, the same bytes
        assert (tmp_path / "one" / f"a.{ext}").read_bytes() == (tmp_path / "two" / f"a.{ext}").read_bytes() \
            == (tmp_path / "dask" / f"a.{ext}").read_bytes()
