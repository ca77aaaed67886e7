"""`serve` and `watch` with real Zenoh sessions on 127.0.0.1."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh

from tests.net import free_port
from uavplan.io.archive import read_archive
from uavplan.io.zenoh_io import PlanPublisher, request_key, session_config, wait_for_peers

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')

ROOT = Path(__file__).resolve().parents[2]


def _alive(session: zenoh.Session, key: str) -> bool:
    return any(r.ok is not None for r in session.liveliness().get(key, timeout=1.0))


def test_serve_answers_good_bad_good_and_stops_cleanly(tmp_path):
    port = free_port()
    env = {**os.environ, "UAVPLAN_CACHE": str(tmp_path / "cache")}
    proc = subprocess.Popen([sys.executable, "-m", "uavplan.fleet.cli", "serve", "--site", "paper", "--listen",
                             f"tcp/127.0.0.1:{port}", "--missions-dir", str(ROOT / "missions")],
                            stderr=subprocess.PIPE, text=True, env=env)
    client = None
    try:
        client = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
        deadline = time.monotonic() + 30
        while not (wait_for_peers(client, timeout_s=0.5) and _alive(client, "uavplan/paper/planner")):
            assert time.monotonic() < deadline and proc.poll() is None, "service did not come up"
        plans = []
        sub = client.declare_subscriber("uavplan/paper/*/plan",
                                        lambda s: plans.append(json.loads(s.payload.to_bytes())))
        good = (ROOT / "missions" / "paper.yaml").read_bytes()

        def ask(payload: bytes) -> list[zenoh.Reply]:
            return list(client.get(request_key("paper"), payload=payload, timeout=120.0))

        r1 = ask(good)
        assert len(r1) == 1 and r1[0].ok is not None
        s1 = json.loads(r1[0].ok.payload.to_bytes())
        assert s1["success"] and s1["vehicles"][0]["certified"] and s1["published"] == 1
        r2 = ask(b"version: 1\nsite: [unclosed\n")
        assert len(r2) == 1 and r2[0].err is not None
        assert str(r2[0].err.encoding) == "application/json"
        err = json.loads(r2[0].err.payload.to_bytes())
        assert err["code"] == "bad_request"
        assert "YAML syntax error" in err["error"] and "<request>" in err["error"]  # clear, no path leaked
        r3 = ask(good)  # still serving after the bad request
        assert r3[0].ok is not None and json.loads(r3[0].ok.payload.to_bytes())["success"]
        time.sleep(0.5)
        assert len(plans) == 2 and all(p["certified"] for p in plans)
        # a ground station that joins now gets the latest plan from the service's queryable
        late = zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))
        try:
            assert wait_for_peers(late)
            replies = [r.ok for r in late.get("uavplan/paper/*/plan", timeout=5.0) if r.ok is not None]
            assert [json.loads(r.payload.to_bytes()) for r in replies] == [plans[-1]]
            # a wildcard over the whole site is no planning request: the latest plan and fleet summary only
            every = list(late.get("uavplan/paper/**", timeout=5.0))
            assert all(r.err is None for r in every)
            assert sorted(str(r.ok.key_expr) for r in every if r.ok is not None) == [
                "uavplan/paper/fleet", "uavplan/paper/uav1/plan"]
        finally:
            late.close()
        sub.undeclare()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 0
        assert "stopped" in proc.stderr.read()
        deadline = time.monotonic() + 10
        while _alive(client, "uavplan/paper/planner"):  # its liveliness token goes away with it
            assert time.monotonic() < deadline, "liveliness token still there after the service stopped"
            time.sleep(0.1)
    finally:
        if proc.poll() is None:
            proc.kill()
        if client is not None:
            client.close()


def test_watch_prints_and_records_what_arrives(tmp_path):
    port = free_port()
    station = session_config(listen=[f"tcp/127.0.0.1:{port}"])
    session = zenoh.open(station)
    record = tmp_path / "seen.mcap"
    try:
        proc = subprocess.Popen([sys.executable, "-m", "uavplan.fleet.cli", "watch", "yard", "--connect",
                                 f"tcp/127.0.0.1:{port}", "--record", str(record), "--count", "2", "--timeout", "30"],
                                stdout=subprocess.PIPE, text=True)
        assert wait_for_peers(session, timeout_s=20)
        time.sleep(1.0)  # let the subscriber's declaration reach us
        pub = PlanPublisher(session, "yard")
        for vid, length in (("uav1", 10.5), ("uav2", 12.25)):
            pub.publish_plan(vid, {"vehicle": vid, "certified": True, "t_f_s": 7.0,
                                   "objectives": {"length_m": length}})
        out, _ = proc.communicate(timeout=30)
        pub.close()
    finally:
        session.close()
    assert proc.returncode == 0
    assert "uav1: length 10.50 m, t_f 7.00 s, certified True" in out
    assert "uav2: length 12.25 m" in out
    got = read_archive(record)
    assert set(got.messages) == {"/uavplan/yard/uav1/plan", "/uavplan/yard/uav2/plan"}


# ------------------------------------------------------------------------------------ the hardened service

def _run_serve(*args: str, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "serve", *args], capture_output=True,
                          text=True, timeout=timeout)


def _one_line_exit_2(r: subprocess.CompletedProcess[str], *words: str) -> None:
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert all(w in lines[0] for w in words), lines[0]


def test_serve_refuses_a_missing_unusable_or_unwritable_missions_dir(tmp_path):
    _one_line_exit_2(_run_serve("--missions-dir", str(tmp_path / "nope")), "--missions-dir", "no such folder")
    (tmp_path / "file.yaml").write_text("x")
    _one_line_exit_2(_run_serve("--missions-dir", str(tmp_path / "file.yaml")), "is not a folder")
    if os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o555)
    else:  # root writes through file modes; a folder of procfs is one root cannot write to
        ro = Path("/proc/self")
    assert not os.access(ro, os.W_OK)
    _one_line_exit_2(_run_serve("--missions-dir", str(ro)), "is not writable")


def test_serve_reports_bad_endpoints_and_ports_in_use_in_one_line(tmp_path):
    _one_line_exit_2(_run_serve("--missions-dir", str(tmp_path), "--listen", "bogus"), "--listen", "bogus")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        _one_line_exit_2(_run_serve("--missions-dir", str(tmp_path), "--listen", f"tcp/127.0.0.1:{port}"),
                         "cannot open the Zenoh session", "Address already in use")


def test_mesh_paths_are_confined_to_the_missions_dir_without_telling_what_exists(tmp_path):
    from uavplan.fleet.mission import MissionFileError, load_mission_bytes
    from uavplan.fleet.service import REQUEST_LABEL

    missions, outside = tmp_path / "missions", tmp_path / "outside"
    (missions / "meshes").mkdir(parents=True)
    (missions / "sub").mkdir()
    (missions / "folder.stl").mkdir()
    outside.mkdir()
    mesh = ROOT / "missions" / "meshes" / "water_tower.stl"
    (missions / "meshes" / "tower.stl").write_bytes(mesh.read_bytes())
    (outside / "secret.stl").write_bytes(mesh.read_bytes())
    (missions / "escape.stl").symlink_to(outside / "secret.stl")
    (missions / "inside.stl").symlink_to(missions / "meshes" / "tower.stl")
    (missions / "meshes" / "fifo.stl").unlink(missing_ok=True)
    os.mkfifo(missions / "meshes" / "fifo.stl")
    text = (ROOT / "missions" / "paper.yaml").read_text()

    def load(file: str) -> str | None:
        raw = text.replace("obstacles:\n", "obstacles:\n  - {name: m, mesh: {file: " + json.dumps(file)
                           + ", position_m: [3.0, 6.5, 0.0], scale: 0.05}}\n", 1).encode()
        try:
            mission = load_mission_bytes(raw, label=REQUEST_LABEL, meshes_in=missions)
        except MissionFileError as exc:
            return str(exc)
        assert mission.obstacles[0].resolved_path == (missions / "meshes" / "tower.stl").resolve()
        return None

    # inside the folder, however it is spelled, a mesh is read
    for ok in ("meshes/tower.stl", "inside.stl", "sub/../meshes/tower.stl", "./meshes/tower.stl",
               "nosuchdir/../meshes/tower.stl"):
        assert load(ok) is None, ok
    # out of it (absolute, by .., by a symbolic link), missing, or not a regular file: the same words
    refused = {f: load(f) for f in (str(outside / "secret.stl"), "../outside/secret.stl", str(mesh),
                                    "meshes/../../outside/secret.stl", "escape.stl", "nothere.stl",
                                    "../outside/nothere.stl", "/etc/nothere.stl", "meshes/fifo.stl",
                                    "folder.stl", "meshes\\\\tower.stl")}
    for f, msg in refused.items():
        assert msg is not None and msg.startswith("<request>:15: obstacles[0].mesh.file: "), (f, msg)
        assert str(tmp_path) not in msg.replace(f, "") and "not found" not in msg, msg
    assert len({msg.replace(f, "<F>") for f, msg in refused.items() if msg}) == 1, refused


def test_a_request_over_the_budget_is_refused_before_planning(tmp_path):
    from uavplan.fleet.service import Limits, _plan_request, _WorkerConfig, request_budget

    good = (ROOT / "missions" / "paper.yaml").read_text()
    # within the mission file's own limit (particles x iterations <= 1,000,000), over the service's budget
    raw = good.replace("particles: 48, iterations: 100", "particles: 1000, iterations: 1000").encode()
    cfg = _WorkerConfig("paper", str(ROOT / "missions"), 1, str(tmp_path / "state"), Limits().max_budget)
    t0 = time.monotonic()
    ok, body, code, sent = _plan_request(raw, cfg)
    assert time.monotonic() - t0 < 10  # the schema check and the product, no planning
    assert not ok and code == "over_budget" and sent == []
    msg = json.loads(body)["error"]
    assert request_budget(1000, 1000, 8, 1) == 8 * 10**6
    assert "1000 x 1000 x 8 x 1 = 8,000,000" in msg and f"<= {Limits().max_budget:,}" in msg, msg
    # the bundled missions fit the default budget: 48 x 100 x 8 x 5 (site.yaml)
    assert request_budget(48, 100, 8, 5) == 192_000 <= Limits().max_budget


def test_serve_answers_many_concurrent_clients_in_time_and_stops_on_sigterm(tmp_path):
    """12 clients with their own Zenoh sessions at once (good, malformed, oversized, escaping, one crashing,
    one over the memory limit, one slow): one
    JSON reply each within the deadline, of its kind; a killed worker is replaced; over capacity is 'busy' at
    once; SIGTERM with requests running and queued stops the service within 5 s, every request answered."""
    from tools.bench import serveload as sl

    jobs, queue, limit, max_bytes = 2, 10, 25.0, 64 * 1024
    missions, outside = sl.prepare(tmp_path / "w")
    kinds = sl.requests(outside, max_request_bytes=max_bytes, slow_iterations=20000)
    port = sl.free_port()
    log = (tmp_path / "serve.log").open("w")
    proc = sl.start_service(port, missions, cache=tmp_path / "cache", jobs=jobs, queue=queue, time_limit_s=limit,
                            max_budget=10_000_000, max_request_bytes=max_bytes, stderr=log)
    try:
        sl.wait_up(port, proc)
        first = sl.worker_pids(proc.pid)
        assert len(first) == jobs
        batch = sl.mix(kinds, 12)
        assert {r.kind for r in batch} == {"good", "malformed", "oversized", "escaping", "crash", "memory",
                                          "slow"}
        deadline = limit + 8.0
        results = sl.run_clients(port, batch, deadline)
        for r in results:
            assert len(r.replies) == 1 and r.latency_s is not None and r.latency_s < deadline, (r.request.name, r)
            code, text = r.replies[0]
            # capacity 12: nobody is busy; on a starved machine a request may run out of its time, not before
            late = code == "time_limit" and r.latency_s >= limit - 0.5
            assert code in r.request.expect or late, (r.request.name, r.replies, r.latency_s)
            assert r.encodings[0] == ("application/json;uavplan.FleetSummary/1" if code == "ok"
                                      else "application/json")
            assert "\n" not in text
        slow = next(r for r in results if r.request.kind == "slow")
        assert slow.latency_s is not None and limit - 0.5 < slow.latency_s < limit + 5.0
        escapes = [(r.request.name, r.replies[0][1]) for r in results
                   if r.request.kind == "escaping" and r.replies[0][0] == "bad_request"]
        assert escapes and sl.same_words(escapes) and all(str(tmp_path) not in t.replace(f, "") for f, t in escapes)
        crashed = next(r for r in results if r.request.kind == "crash").replies[0]
        assert crashed[0] in ("bad_request", "time_limit") or "signal 11" in crashed[1], crashed
        # the slow request's process was killed (and the crashed one died): replaced, as many as before
        time.sleep(1.0)
        now = sl.worker_pids(proc.pid)
        assert len(now) == jobs and len(now & first) <= jobs - 1, (first, now)

        # fill every worker and queue place with slow requests: the next one is busy at once
        client = sl.client_session(port)
        try:
            assert wait_for_peers(client)
            slow_raw = kinds["slow"][0].payload
            held = [client.get(sl.request_key(sl.SITE), payload=slow_raw, timeout=60.0)
                    for _ in range(jobs + queue)]
            time.sleep(1.5)
            t0 = time.monotonic()
            busy = [sl.decode(r) for r in client.get(sl.request_key(sl.SITE), payload=slow_raw, timeout=30.0)]
            assert [b[0] for b in busy] == ["busy"] and time.monotonic() - t0 < 3.0, busy
            # SIGTERM now: two requests planning, ten queued, all answered 'stopping'; exit 0 within 5 s
            t0 = time.monotonic()
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(timeout=20) == 0
            stop_s = time.monotonic() - t0
            assert stop_s < 5.0, stop_s
            codes = [[sl.decode(r)[0] for r in h] for h in held]
            assert codes == [["stopping"]] * (jobs + queue), codes
        finally:
            client.close()
        time.sleep(1.0)
        assert not [p for p in first | now if os.path.exists(f"/proc/{p}") and
                    "Z" not in Path(f"/proc/{p}/stat").read_text().split()[2]]
        assert (tmp_path / "serve.log").read_text().rstrip().endswith("uavplan-fleet serve: stopped")
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
