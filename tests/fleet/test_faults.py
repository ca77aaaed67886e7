"""Faults and fuzz at the edge of every ``uavplan-fleet`` command (issue 14): each case checks the exit code,
exactly one stderr line, no traceback, and an output folder that is either complete or untouched.

Most cases run ``main`` in this process (real files, real Zenoh on 127.0.0.1, real sockets); the ones that need
a signal or a resource limit run the command as a subprocess. Missions are tiny (8 particles, 4 iterations).
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import resource
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

import pytest

from uavplan.fleet.cli import main
from uavplan.fleet.cli.boundary import EXIT_BUG, EXIT_INTERRUPTED, EXIT_TERMINATED, describe

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')

DATA = Path(__file__).parent / "data"
ROOT_USER = hasattr(os, "geteuid") and os.geteuid() == 0
RUN_FILES = {"summary.json", "tiny.mcap", "uav1.plan", "uav1.waypoints", "uav1.tlog"}

TINY = {
    "version": 1,
    "site": {"name": "tiny", "origin": {"latitude_deg": 46.6, "longitude_deg": 14.2, "altitude_amsl_m": 446.0},
             "bounds": {"min_enu_m": [-12, -12, 0], "max_enu_m": [12, 12, 10]}},
    "obstacles": [{"name": "crate", "box": {"center_m": [0, 6, 1], "size_m": [2, 2, 2]}}],
    "vehicles": [{"id": "uav1", "start": {"position_m": [-8, 0, 3], "yaw_deg": 0},
                  "goal": {"position_m": [8, 0, 3], "yaw_deg": 0}}],
    "planner": {"particles": 8, "iterations": 4, "subproblems": 2, "seed": 1, "waypoints": 3},
}


def mission(folder: Path, name: str = "tiny.yaml", **changes: object) -> Path:
    """The tiny mission (one vehicle, one crate) with top-level ``changes``, written to ``folder/name``."""
    doc = json.loads(json.dumps(TINY))
    doc.update(changes)
    path = folder / name
    path.write_text(json.dumps(doc, indent=1))  # JSON is YAML, and quick to write
    return path


@pytest.fixture
def here(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """tmp_path as the working folder with its own surrogate cache and ledger; the process's signal handlers and
    warning format restored after main() changed them."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("UAVPLAN_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("UAVPLAN_STATE_DIR", str(tmp_path / "state"))
    monkeypatch.delenv("UAVPLAN_DEBUG", raising=False)
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGXFSZ)}
    fmt = warnings.formatwarning
    yield tmp_path
    for s, h in saved.items():
        signal.signal(s, h)
    warnings.formatwarning = fmt


def cli(capfd: pytest.CaptureFixture[str], *argv: str) -> tuple[int, list[str]]:
    """Run ``uavplan-fleet argv`` in this process: (exit code, stderr lines)."""
    try:
        code = main(list(argv))
    except SystemExit as exc:  # argparse
        code = int(exc.code or 0)
    err = capfd.readouterr().err
    assert "Traceback" not in err
    return code, err.strip().splitlines()


def one_line(lines: list[str], *needles: str) -> str:
    assert len(lines) == 1, lines
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def tree(folder: Path) -> dict[str, bytes]:
    """Every file below ``folder`` (hidden ones too) with its bytes: to show a folder untouched."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def complete_run(folder: Path, files: set[str] = RUN_FILES) -> dict[str, object]:
    assert {p.name for p in folder.iterdir()} == files
    return json.loads((folder / "summary.json").read_text())


def cli_process(*argv: str, cwd: Path, **kw: object) -> subprocess.Popen[str]:
    """``uavplan-fleet argv`` as its own process group, with Ctrl-C delivered (a background job ignores it)."""
    env = {**os.environ, "UAVPLAN_CACHE": str(cwd / "cache"), "UAVPLAN_STATE_DIR": str(cwd / "state")}

    def child() -> None:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if "fsize" in kw:
            resource.setrlimit(resource.RLIMIT_FSIZE, (int(kw["fsize"]), int(kw["fsize"])))  # type: ignore[call-overload]

    return subprocess.Popen([sys.executable, "-m", "uavplan.fleet.cli", *argv], cwd=cwd, env=env, text=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=child)


def finished(proc: subprocess.Popen[str], timeout: float = 60) -> tuple[int, list[str]]:
    err = proc.communicate(timeout=timeout)[1]
    assert "Traceback" not in err, err
    return proc.returncode, err.strip().splitlines()


# ---- output folders: one line, nothing written ---------------------------------------------------------------
def test_output_that_is_a_file_or_below_a_file_is_one_line(here, capfd):
    m = mission(here)
    (here / "afile").write_text("keep")
    code, err = cli(capfd, "plan", str(m), "-o", "afile", "--no-publish")
    assert code == 2
    one_line(err, "afile", "is a file, not a folder")
    code, err = cli(capfd, "plan", str(m), "-o", "afile/sub/run", "--no-publish")
    assert code == 2
    one_line(err, "afile", "is a file")
    assert (here / "afile").read_text() == "keep"
    assert sorted(p.name for p in here.iterdir()) == ["afile", "tiny.yaml"]  # no staging folder left


def test_output_name_too_long_is_one_line_and_creates_nothing(here, capfd):
    m = mission(here)
    code, err = cli(capfd, "plan", str(m), "-o", "x" * 300, "--no-publish")
    assert code == 2
    one_line(err, "File name too long", "shorter")
    assert sorted(p.name for p in here.iterdir()) == ["tiny.yaml"]


@pytest.mark.skipif(ROOT_USER, reason="root writes into a read-only folder")
def test_output_in_unwritable_folder_is_one_line(here, capfd):
    m = mission(here)
    ro = here / "ro"
    ro.mkdir(mode=0o555)
    code, err = cli(capfd, "plan", str(m), "-o", "ro/run", "--no-publish")
    assert code == 2
    one_line(err, "ro/run", "Permission denied")
    assert list(ro.iterdir()) == []


def test_a_foreign_non_empty_folder_is_refused_untouched(here, capfd):
    m = mission(here)
    (here / "photos").mkdir()
    (here / "photos" / "cat.jpg").write_bytes(b"\xff\xd8")
    before = tree(here / "photos")
    code, err = cli(capfd, "plan", str(m), "-o", "photos", "--no-publish")
    assert code == 2
    one_line(err, "photos", "not a uavplan run", "cat.jpg")
    assert tree(here / "photos") == before


# ---- outputs all or nothing ----------------------------------------------------------------------------------
def test_a_new_run_replaces_an_earlier_one_whole(here, capfd):
    first = mission(here)
    assert cli(capfd, "plan", str(first), "-o", "out", "--no-publish")[0] == 0
    run1 = complete_run(here / "out")
    vehicles = [{**TINY["vehicles"][0], "id": "uav9"}]  # type: ignore[dict-item]
    second = mission(here, "second.yaml", vehicles=vehicles)
    assert cli(capfd, "plan", str(second), "-o", "out", "--no-publish")[0] == 0
    run2 = complete_run(here / "out", {"summary.json", "tiny.mcap", "uav9.plan", "uav9.waypoints", "uav9.tlog"})
    assert run2["run_id"] != run1["run_id"]
    assert [p.name for p in here.iterdir() if p.name.startswith(".")] == []  # no staging or old folder left


def test_a_failing_run_leaves_no_earlier_exports_beside_its_summary(here, capfd):
    assert cli(capfd, "plan", str(mission(here)), "-o", "out", "--no-publish")[0] == 0
    wall = [{"name": "wall", "box": {"center_m": [0, 0, 5], "size_m": [1, 30, 12]}}]  # no way round or over
    code, err = cli(capfd, "plan", str(mission(here, "wall.yaml", obstacles=wall)), "-o", "out", "--no-publish")
    assert code == 1 and "'uav1' not certified" in err[-1]
    summary = complete_run(here / "out", {"summary.json"})
    assert summary["success"] is False


def test_files_take_their_mode_from_the_umask(here, capfd):
    old = os.umask(0o027)
    try:
        assert cli(capfd, "plan", str(mission(here)), "-o", "out", "--no-publish")[0] == 0
    finally:
        os.umask(old)
    assert (here / "out").stat().st_mode & 0o777 == 0o750
    assert {p.stat().st_mode & 0o777 for p in (here / "out").iterdir()} == {0o640}


def test_a_zenoh_error_after_the_exports_leaves_the_target_untouched(here, capfd):
    import zenoh

    from uavplan.fleet.mission import load_mission
    from uavplan.fleet.pipeline import plan_and_deliver
    from uavplan.io.zenoh_io import PlanPublisher, session_config

    assert cli(capfd, "plan", str(mission(here)), "-o", "out", "--no-publish")[0] == 0
    before = tree(here / "out")
    session = zenoh.open(session_config())
    pub = PlanPublisher(session, "tiny")
    session.close()  # publishing on a closed session fails after every export is written
    with pytest.raises(zenoh.ZError):
        plan_and_deliver(load_mission(mission(here)), out_dir=here / "out", publisher=pub)
    assert tree(here / "out") == before
    assert [p.name for p in here.iterdir() if p.name.startswith(".")] == []


def test_a_dead_runs_staging_folder_is_swept_by_the_next_run(here, capfd):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True, check=True)
    stale = here / f".out.stage-{int(dead.stdout)}-abc123"
    stale.mkdir()
    (stale / "uav1.plan").write_text("half")
    assert cli(capfd, "plan", str(mission(here)), "-o", "out", "--no-publish")[0] == 0
    assert not stale.exists()
    complete_run(here / "out")


def test_sigkill_at_any_moment_leaves_the_target_complete_or_absent(here):
    m = mission(here)
    for delay in (1.5, 2.7):  # importing, then planning or exporting
        shutil.rmtree(here / "out", ignore_errors=True)
        proc = cli_process("plan", str(m), "-o", "out", "--no-publish", cwd=here)
        time.sleep(delay)
        proc.kill()
        proc.communicate(timeout=30)
        if (here / "out").exists():
            complete_run(here / "out")
    proc = cli_process("plan", str(m), "-o", "out", "--no-publish", cwd=here)
    assert finished(proc)[0] == 0
    complete_run(here / "out")
    assert [p.name for p in here.iterdir() if p.name.startswith(".")] == []


# ---- interruption, disk, resource limits: as a process -------------------------------------------------------
@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, EXIT_INTERRUPTED), (signal.SIGTERM, EXIT_TERMINATED)])
def test_ctrl_c_and_sigterm_mid_plan_are_one_line_and_leave_the_earlier_run(here, capfd, sig, code):
    assert cli(capfd, "plan", str(mission(here)), "-o", "out", "--no-publish")[0] == 0
    before = tree(here / "out")
    slow = mission(here, "slow.yaml", planner={**TINY["planner"], "particles": 64, "iterations": 5000})
    proc = cli_process("plan", str(slow), "-o", "out", "--no-publish", "--workers", "2", cwd=here)
    time.sleep(5.0)
    t0 = time.monotonic()
    os.killpg(proc.pid, sig)  # as a terminal sends Ctrl-C: to the whole group, workers included
    got, err = finished(proc)
    assert time.monotonic() - t0 < 5.0
    assert got == code
    one_line(err, "interrupted" if sig == signal.SIGINT else "terminated")
    assert tree(here / "out") == before
    with pytest.raises(ProcessLookupError):  # no worker outlives the command
        os.killpg(proc.pid, 0)


def test_a_file_size_limit_is_one_line_and_writes_nothing(here):
    proc = cli_process("plan", str(mission(here)), "-o", "out", "--no-publish", cwd=here, fsize=20_000)
    code, err = finished(proc)
    assert code == 2
    one_line(err, "out/", "File too large", "ulimit -f")
    assert sorted(p.name for p in here.iterdir() if p.name != "cache") == ["tiny.yaml"]


def test_disk_full_names_the_file_and_the_fix():
    line, code = describe(OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "out/uav1.tlog"))
    assert code == 2 and line.startswith("uavplan-fleet: out/uav1.tlog: No space left on device")
    assert "free some space" in line


def test_debug_shows_the_traceback_of_an_unexpected_error(here, capfd, monkeypatch):
    from uavplan.fleet.cli import validate

    def broken(args: object) -> int:
        raise RuntimeError("boom")

    monkeypatch.setattr(validate, "run", broken)
    m = mission(here)
    code, err = cli(capfd, "validate", str(m))
    assert code == EXIT_BUG
    one_line(err, "internal error (RuntimeError: boom)", "--debug")
    assert main(["validate", str(m), "--debug"]) == EXIT_BUG
    assert "Traceback" in capfd.readouterr().err


def test_a_usage_error_is_one_line(here, capfd):
    code, err = cli(capfd, "plan", "--workers", "many")
    assert code == 2
    one_line(err, "--workers", "--help")


# ---- Zenoh configuration and endpoints -----------------------------------------------------------------------
def test_zenoh_config_missing_or_invalid_and_bogus_endpoints_are_one_line(here, capfd):
    m = mission(here)
    code, err = cli(capfd, "plan", str(m), "-o", "out", "--zenoh-config", "missing.json5")
    assert code == 2
    one_line(err, "--zenoh-config missing.json5", "no such file")
    (here / "bad.json5").write_text("{ mode: ")
    code, err = cli(capfd, "plan", str(m), "-o", "out", "--zenoh-config", "bad.json5")
    assert code == 2
    one_line(err, "--zenoh-config bad.json5", "not a valid Zenoh configuration")
    assert not (here / "out").exists()
    for argv in (("watch", "--connect", "bogus", "--timeout", "1"), ("serve", "--listen", "bogus")):
        code, err = cli(capfd, *argv)
        assert code == 2
        assert ".rs:" not in one_line(err, "bogus", "tcp/127.0.0.1:7447")


def test_a_listen_port_in_use_is_one_line(here):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        proc = cli_process("serve", "--listen", f"tcp/127.0.0.1:{port}", "--missions-dir", str(here), cwd=here)
        code, err = finished(proc, timeout=30)
    assert code == 2
    one_line(err, f"127.0.0.1:{port}", "Address already in use")


# ---- archives, aging, caches ---------------------------------------------------------------------------------
def test_a_damaged_or_foreign_archive_is_one_line(here, capfd):
    assert cli(capfd, "plan", str(mission(here)), "-o", "out", "--no-publish")[0] == 0
    raw = bytearray((here / "out" / "tiny.mcap").read_bytes())
    for i in range(64, len(raw) - 64, 257):  # flipped bytes all through: no chunk decompresses
        raw[i] ^= 0xFF
    (here / "flipped.mcap").write_bytes(bytes(raw))
    code, err = cli(capfd, "replay", "flipped.mcap")
    assert code == 2
    one_line(err, "flipped.mcap")
    code, err = cli(capfd, "replay", "tiny.yaml")
    assert code == 2
    one_line(err, "tiny.yaml", "not an MCAP file")


def test_aging_export_into_a_missing_folder_and_onto_a_folder(here, capfd):
    assert cli(capfd, "plan", str(mission(here)), "-o", "out", "--no-publish", "--commit")[0] == 0
    code, err = cli(capfd, "aging", "--export", "new/folder/records.csv")
    assert code == 0 and err == []
    assert (here / "new" / "folder" / "records.csv").read_text().count("\n") == 2  # header and the record
    (here / "taken.csv").mkdir()
    code, err = cli(capfd, "aging", "--export", "taken.csv")
    assert code == 2
    one_line(err, "taken.csv")


def test_a_surrogate_cache_that_cannot_be_created_only_costs_the_build(here, capfd, monkeypatch):
    (here / "meshes").mkdir()
    shutil.copy(DATA / "meshes" / "cube.obj", here / "meshes" / "cube.obj")
    m = mission(here, obstacles=[{"name": "cube", "mesh": {"file": "meshes/cube.obj", "position_m": [0, 6, 0]}}])
    (here / "cachefile").write_text("")
    monkeypatch.setenv("UAVPLAN_CACHE", str(here / "cachefile" / "below"))
    code, err = cli(capfd, "plan", str(m), "-o", "out", "--no-publish")
    # nothing but each vehicle's mission-file decision: no warning about the cache
    assert code == 0 and [line for line in err if ": mission file " not in line] == []
    complete_run(here / "out")


# ---- the ledger, read only -----------------------------------------------------------------------------------
def test_reading_the_ledger_writes_nothing(here, capfd):
    m = mission(here)
    assert cli(capfd, "plan", str(m), "-o", "out", "--no-publish", "--commit")[0] == 0
    state = here / "state"
    with sqlite3.connect(state / "ledger.sqlite3") as c:  # the WAL checkpointed: the file is the whole ledger
        c.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    digest = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in state.iterdir()}
    assert cli(capfd, "plan", str(m), "-o", "out2", "--no-publish")[0] == 0
    assert cli(capfd, "aging", "--json")[0] == 0
    after = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in state.iterdir() if p.name in digest}
    assert after == digest
    empty = here / "empty"
    empty.mkdir()
    (empty / "ledger.sqlite3").write_bytes(b"")  # a ledger file without tables reads as empty, and stays empty
    code, _ = cli(capfd, "aging", "--state", str(empty))
    assert code == 0 and (empty / "ledger.sqlite3").stat().st_size == 0


@pytest.mark.skipif(ROOT_USER, reason="root writes into a read-only folder")
def test_a_ledger_that_may_be_read_but_not_written_is_read(here, capfd):
    assert cli(capfd, "plan", str(mission(here)), "-o", "out", "--no-publish", "--commit")[0] == 0
    state = here / "state"
    for p in state.iterdir():
        p.chmod(0o444)
    state.chmod(0o555)
    try:
        code, err = cli(capfd, "aging")
        assert code == 0 and err == []
        assert cli(capfd, "plan", str(mission(here)), "-o", "out2", "--no-publish")[0] == 0
    finally:
        state.chmod(0o755)


# ---- limits, checked before work -----------------------------------------------------------------------------
def test_limits_are_one_line_input_errors(here, capfd, monkeypatch):
    from uavplan.fleet.mission import limits

    cases = {
        "particles x iterations": {"planner": {**TINY["planner"], "particles": 1000, "iterations": 2000}},
        "must be in [-100000, 100000], got -123456.5": {"site": {**TINY["site"], "bounds": {
            "min_enu_m": [-123456.5, -12, 0], "max_enu_m": [12, 12, 10]}}},
        "2001 obstacles, more than the limit of 2000": {"obstacles": [
            {"name": f"b{i}", "sphere": {"center_m": [i / 100, 0, 1], "radius_m": 0.001}} for i in range(2001)]},
    }
    for needle, changes in cases.items():
        t0 = time.perf_counter()
        code, err = cli(capfd, "plan", str(mission(here, **changes)), "-o", "out", "--no-publish")
        assert code == 2
        one_line(err, "tiny.yaml", needle)
        assert time.perf_counter() - t0 < 10
    (here / "big.yaml").write_bytes(b"# padding\n" * (limits.MAX_FILE_BYTES // 10 + 1))
    code, err = cli(capfd, "validate", "big.yaml")
    assert code == 2
    one_line(err, "big.yaml", "MiB")
    (here / "meshes").mkdir()
    shutil.copy(DATA / "meshes" / "cube.obj", here / "meshes" / "cube.obj")
    cube = {"name": "cube", "mesh": {"file": "meshes/cube.obj", "position_m": [0, 6, 0]}}
    code, err = cli(capfd, "validate", str(mission(here, obstacles=[{**cube, "mesh": {**cube["mesh"],
                                                                                       "scale": 1000}}])))
    assert code == 2
    one_line(err, "obstacle 'cube'", "scale: 0.001")
    code, err = cli(capfd, "validate", str(mission(here, obstacles=[{**cube, "mesh": {**cube["mesh"],
                                                                                       "position_m": [0, 2e5, 0]}}])))
    assert code == 2
    one_line(err, "position_m", "100000")
    monkeypatch.setattr(limits, "MAX_TRIANGLES_PER_MESH", 11)  # the cube has 12
    code, err = cli(capfd, "validate", str(mission(here, obstacles=[cube])))
    assert code == 2
    one_line(err, "12 triangles", "decimate")
    monkeypatch.setattr(limits, "MAX_TRIANGLES_PER_MESH", 12)
    monkeypatch.setattr(limits, "MAX_TRIANGLES_PER_SITE", 20)
    code, err = cli(capfd, "validate", str(mission(here, obstacles=[cube, {**cube, "name": "cube2"}])))
    assert code == 2
    one_line(err, "24 triangles together")
    assert not (here / "out").exists()


# ---- --cluster at something that is not a Dask scheduler ----------------------------------------------------
def test_cluster_at_a_non_dask_peer_is_refused_within_the_timeout(here, capfd, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.setenv("DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT", "2s")
    import dask

    dask.config.refresh()
    m = mission(here)
    with socket.socket() as silent, socket.socket() as http:
        for s in (silent, http):
            s.bind(("127.0.0.1", 0))
            s.listen()

        def answer_http() -> None:  # an HTTP server that greets first: its bytes are no Dask length
            conn, _ = http.accept()
            conn.sendall(b"HTTP/1.0 400 Bad Request\r\n\r\n")
            time.sleep(3)
            conn.close()

        threading.Thread(target=answer_http, daemon=True).start()
        for s, needle in ((silent, "answered within 2 s"), (http, "not a Dask scheduler")):
            t0 = time.monotonic()
            code, err = cli(capfd, "plan", str(m), "-o", "out", "--no-publish", "--cluster",
                            f"tcp://127.0.0.1:{s.getsockname()[1]}")
            assert code == 2
            one_line(err, "cluster=", needle)
            assert time.monotonic() - t0 < 2.0 + 1.5
    assert not (here / "out").exists()


# ---- planning ------------------------------------------------------------------------------------------------
def test_a_heading_change_over_180_degrees_is_feasible(here, capfd):
    v = {**TINY["vehicles"][0], "goal": {"position_m": [8, 0, 3], "yaw_deg": 200}}  # type: ignore[dict-item]
    assert cli(capfd, "plan", str(mission(here, vehicles=[v])), "-o", "out", "--no-publish")[0] == 0
    assert complete_run(here / "out")["success"] is True
