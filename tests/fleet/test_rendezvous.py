"""The stock flows on the real default rendezvous (tcp/127.0.0.1:7457), no config file, real sessions.

These tests need the default port itself, so they hold a machine-wide file lock
(``$TMPDIR/uavplan-rendezvous-7457.lock``) for as long as they use it, and skip when something outside the lock
(a user's own ``serve`` or ``watch``) already listens there.
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
import zenoh.ext as zx
from mcap.reader import make_reader

from uavplan.io.archive import read_archive
from uavplan.io.messages import PLAN_SCHEMA, plan_json_schema
from uavplan.io.zenoh_io import RENDEZVOUS, RENDEZVOUS_PORT, request_key, session_config

pytestmark = [pytest.mark.e2e,  # plans missions end to end (deselect with -m "not e2e")
              pytest.mark.xdist_group("rendezvous")]  # one worker runs these in turn: they share the port

ROOT = Path(__file__).resolve().parents[2]
SITE = ROOT / "missions" / "site.yaml"
VEHICLES = {f"uav{i}" for i in range(1, 6)}


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


@pytest.fixture
def default_port() -> Iterator[None]:
    """The default rendezvous port, held under a machine-wide lock; skipped if another program holds it."""
    with open(Path(tempfile.gettempdir()) / f"uavplan-rendezvous-{RENDEZVOUS_PORT}.lock", "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            if _listening(RENDEZVOUS_PORT):
                pytest.skip(f"{RENDEZVOUS} is in use by a program outside these tests")
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _cli(*args: str, env: dict[str, str], **kw: object) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "uavplan.fleet.cli", *args], text=True, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)  # type: ignore[call-overload]


def _wait_port(proc: subprocess.Popen[str], timeout_s: float = 30.0) -> None:
    end = time.monotonic() + timeout_s
    while not _listening(RENDEZVOUS_PORT):
        assert proc.poll() is None and time.monotonic() < end, "the rendezvous did not come up"
        time.sleep(0.05)


def _env(tmp_path: Path) -> dict[str, str]:
    return {**os.environ, "UAVPLAN_CACHE": str(tmp_path / "cache")}


def test_default_watch_started_before_default_plan_receives_every_plan(tmp_path, default_port):
    env = _env(tmp_path)
    record = tmp_path / "seen.mcap"
    watch = _cli("watch", "riverside", "--count", "5", "--timeout", "900", "--record", str(record), env=env)
    try:
        _wait_port(watch)
        plan = subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "plan", str(SITE), "-o",
                               str(tmp_path / "out"), "--workers", "2"], capture_output=True, text=True, env=env,
                              timeout=800)
        assert plan.returncode == 0, plan.stderr
        out, err = watch.communicate(timeout=30)
    finally:
        if watch.poll() is None:
            watch.kill()
    assert watch.returncode == 0, err
    assert "hosting the rendezvous on tcp/127.0.0.1:7457" in err
    assert {line.split(":")[0] for line in out.splitlines()} == VEHICLES
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["published"] == 5 and summary["publication"]["sent"] == 5  # a subscriber matched every plan
    # the record carries the plan's real JSON Schema, one channel per vehicle
    got = read_archive(record)
    assert set(got.messages) == {f"/uavplan/riverside/{v}/plan" for v in VEHICLES}
    with open(record, "rb") as fh:
        schemas = {s.name: json.loads(s.data) for s in make_reader(fh).get_summary().schemas.values()}
    assert schemas == {PLAN_SCHEMA: plan_json_schema()}


def test_default_plan_with_nobody_listening_counts_zero_and_warns(tmp_path, default_port):
    if _listening(7447):
        pytest.skip("a Zenoh router runs on tcp/127.0.0.1:7447: someone may be listening")
    plan = subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "plan", str(ROOT / "missions" / "paper.yaml"),
                           "-o", str(tmp_path / "out")], capture_output=True, text=True, env=_env(tmp_path),
                          timeout=300)
    assert plan.returncode == 0, plan.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["published"] == 0 and summary["publication"]["sent"] == 1
    assert "warning: 1 plans published on uavplan/paper/<vehicle>/plan but no subscriber matched" in plan.stderr


def test_late_default_watch_and_advanced_subscriber_get_every_plan_from_serve(tmp_path, default_port):
    env = _env(tmp_path)
    serve = _cli("serve", "--site", "riverside", "--missions-dir", str(ROOT / "missions"), "--workers", "2", env=env)
    client = None
    try:
        assert serve.stderr is not None
        for line in serve.stderr:  # its request queryable is declared once it says so
            if "planning requests on" in line:
                break
        assert _listening(RENDEZVOUS_PORT)
        client = zenoh.open(session_config(mode="client", listen=[], connect=[RENDEZVOUS]))
        replies = list(client.get(request_key("riverside"), payload=SITE.read_bytes(), timeout=800.0))
        assert len(replies) == 1 and replies[0].ok is not None, replies
        assert json.loads(replies[0].ok.payload.to_bytes())["success"]
        # both join after the plans were served
        watch = subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "watch", "riverside", "--count", "5",
                                "--timeout", "60"], capture_output=True, text=True, env=env, timeout=120)
        assert watch.returncode == 0, watch.stderr
        assert "joined tcp/127.0.0.1:7457" in watch.stderr
        assert {line.split(":")[0] for line in watch.stdout.splitlines()} == VEHICLES  # each once
        got: dict[str, dict] = {}
        sub = zx.declare_advanced_subscriber(
            client, "uavplan/riverside/*/plan",
            lambda s: got.__setitem__(str(s.key_expr), json.loads(s.payload.to_bytes())),
            history=zx.HistoryConfig(detect_late_publishers=True))
        end = time.monotonic() + 10
        while len(got) < 5 and time.monotonic() < end:
            time.sleep(0.05)
        sub.undeclare()
        assert {p["vehicle"] for p in got.values()} == VEHICLES and all(p["certified"] for p in got.values())
        # a wildcard over the site returns its data only, never the planner's error
        wild = list(client.get("uavplan/riverside/**", timeout=5.0))
        assert all(r.err is None for r in wild)
        keys = {str(r.ok.key_expr) for r in wild if r.ok is not None}
        assert keys == {f"uavplan/riverside/{v}/plan" for v in VEHICLES} | {"uavplan/riverside/fleet"}
    finally:
        if client is not None:
            client.close()
        serve.send_signal(signal.SIGTERM)
        try:
            serve.wait(timeout=20)
        finally:
            if serve.poll() is None:
                serve.kill()
