"""``python -m tools.bench serve``: the planner service under many concurrent clients.

Starts ``uavplan-fleet serve`` on 127.0.0.1 with small limits, opens one Zenoh session per client (50 by
default), and sends at the same moment a mix of good, malformed, oversized (too many bytes, over the budget),
escaping (mesh paths out of ``--missions-dir``) and slow (within the budget, beyond the time limit) requests.
Every client must get exactly one reply within its deadline (the service's time limit plus a margin), of the
kind its request calls for or ``busy``; then a long request is started and the service is sent SIGTERM: it
must answer that request ``stopping`` and exit 0 within 5 s, its worker processes gone.

Prints replies per kind and code, the largest reply latency per kind, and the SIGTERM stop time.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import zenoh

from uavplan.io.zenoh_io import planner_token, request_key, session_config, wait_for_peers

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "missions" / "paper.yaml"
SITE = "paper"


@dataclass(frozen=True)
class Request:
    """One client's request: its kind, payload, and the reply codes it may get ('ok' for a summary)."""

    kind: str
    name: str
    payload: bytes
    expect: frozenset[str]


@dataclass
class Result:
    request: Request
    replies: list[tuple[str, str]] = field(default_factory=list)
    """(code, text) per reply; code 'ok' for a summary."""
    latency_s: float | None = None
    """From the get to its end (the query finalised), s."""
    encodings: list[str] = field(default_factory=list)


def _with_planner(text: str, **kw: int) -> str:
    line = next(ln for ln in text.splitlines() if ln.startswith("planner:"))
    fields = ", ".join([f"{k}: {v}" for k, v in kw.items()] + ["seed: 0, method: svr, time_law: cruise, waypoints: 3"])
    return text.replace(line, "planner: {" + fields + "}")


def _with_mesh(text: str, file: str) -> str:
    return text.replace("obstacles:\n", "obstacles:\n  - {name: outside, mesh: {file: " + json.dumps(file)
                        + ", position_m: [3.0, 6.5, 0.0]}}\n", 1)


def prepare(base: Path) -> tuple[Path, Path]:
    """A missions folder (the bundled meshes, and a symbolic link out of it) and a folder beside it with a mesh
    the service must not read; returns (missions, outside)."""
    missions, outside = base / "missions", base / "outside"
    shutil.rmtree(base, ignore_errors=True)
    (missions / "meshes").mkdir(parents=True)
    outside.mkdir()
    for f in (ROOT / "missions" / "meshes").iterdir():
        shutil.copy(f, missions / "meshes" / f.name)
    shutil.copy(ROOT / "missions" / "meshes" / "water_tower.stl", outside / "secret.stl")
    (missions / "link.stl").symlink_to(outside / "secret.stl")
    return missions, outside


def requests(outside: Path, *, max_request_bytes: int, slow_iterations: int) -> dict[str, list[Request]]:
    """Every request kind, by kind."""
    good = PAPER.read_text()
    bad = frozenset({"bad_request"})
    out: dict[str, list[Request]] = {
        "good": [Request("good", "paper.yaml", good.encode(), frozenset({"ok"}))],
        "malformed": [
            Request("malformed", "yaml-syntax", b"version: 1\nsite: [unclosed\n", bad),
            Request("malformed", "schema", _with_planner(good, particles=-3, iterations=100, subproblems=8).encode(),
                    bad),
            Request("malformed", "not-utf8", b"\xff\xfe\x00garbage\x80", bad),
            Request("malformed", "empty", b"", bad),
            Request("malformed", "json-list", b"[1, 2, 3]", bad),
            Request("malformed", "other-site", good.replace("name: paper", "name: elsewhere").encode(), bad),
        ],
        "oversized": [
            Request("oversized", "bytes", good.encode() + b"#" * (max_request_bytes + 1) + b"\n",
                    frozenset({"too_large"})),
            Request("oversized", "budget", _with_planner(good, particles=1000, iterations=1000,
                                                         subproblems=16).encode(), frozenset({"over_budget"})),
        ],
        "memory": [Request("memory", "grid-665MiB", _with_mesh(good, "meshes/water_tower.stl").replace(
            "position_m: [3.0, 6.5, 0.0]", "position_m: [200.0, 200.0, 0.0], scale: 10").replace(
            "max_enu_m: [7.0, 7.0, 4.0]", "max_enu_m: [400.0, 400.0, 300.0]").encode(),
            # the mission file's surrogate-cell limit refuses it first (bad_request); else the memory limit
            frozenset({"over_memory", "bad_request"}))],
        "escaping": [Request("escaping", f, _with_mesh(good, f).encode(), bad) for f in (
            str(outside / "secret.stl"), "../outside/secret.stl", "meshes/../../outside/secret.stl", "link.stl",
            "nothere.stl", "../outside/nothere.stl", "/etc/passwd.stl")],
        # schema-valid extremes that crash the planning process (a segmentation fault in FCL/Eigen): the
        # service answers 'internal' and replaces the process ('bad_request' once such input is refused)
        "crash": [Request("crash", "mesh-at-1e300", _with_mesh(good, "meshes/water_tower.stl").replace(
            "position_m: [3.0, 6.5, 0.0]", "position_m: [1.0e+300, 0.0, 0.0]").replace(
            "max_enu_m: [7.0, 7.0, 4.0]", "max_enu_m: [1.0e+301, 7.0, 4.0]").encode(),
            frozenset({"internal", "bad_request"}))],
        "slow": [Request("slow", f"iterations-{slow_iterations}", _with_planner(
            good, particles=48, iterations=slow_iterations, subproblems=8).encode(), frozenset({"time_limit"}))],
    }
    return out


def mix(by_kind: dict[str, list[Request]], n: int) -> list[Request]:
    """``n`` requests: one slow and one crashing request, then the other kinds in turn, each kind's variants
    in turn."""
    singles = ("slow", "crash", "memory")
    kinds = [k for k in by_kind if k not in singles]
    out = [by_kind[k][0] for k in singles if k in by_kind]
    i = 0
    while len(out) < n:
        k = kinds[i % len(kinds)]
        out.append(by_kind[k][(i // len(kinds)) % len(by_kind[k])])
        i += 1
    return out[:n]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_service(port: int, missions: Path, *, cache: Path, jobs: int, queue: int, time_limit_s: float,
                  max_budget: int, max_request_bytes: int, stderr: IO[str], max_memory_mb: int = 1024
                  ) -> subprocess.Popen[str]:
    """The service, its stderr (and its workers', where a crashing mesh library prints a lot) to a file: a pipe
    nobody reads would fill and stall the workers."""
    env = {**os.environ, "UAVPLAN_CACHE": str(cache)}
    return subprocess.Popen(
        [sys.executable, "-m", "uavplan.fleet.cli", "serve", "--site", SITE, "--listen", f"tcp/127.0.0.1:{port}",
         "--missions-dir", str(missions), "--jobs", str(jobs), "--queue", str(queue), "--time-limit",
         str(time_limit_s), "--max-budget", str(max_budget), "--max-request-bytes", str(max_request_bytes),
         "--max-memory-mb", str(max_memory_mb)],
        stderr=stderr, text=True, env=env)


def client_session(port: int) -> zenoh.Session:
    return zenoh.open(session_config(listen=[], connect=[f"tcp/127.0.0.1:{port}"]))


def wait_up(port: int, proc: subprocess.Popen[str], timeout_s: float = 120.0) -> None:
    """Wait until the service's liveliness token is visible (it declares it once its workers are ready)."""
    s = client_session(port)
    try:
        end = time.monotonic() + timeout_s
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"the service exited with {proc.returncode} before it came up")
            if time.monotonic() > end:
                raise RuntimeError("the service did not come up")
            if wait_for_peers(s, timeout_s=0.5) and any(
                    r.ok is not None for r in s.liveliness().get(planner_token(SITE), timeout=1.0)):
                return
            time.sleep(0.2)
    finally:
        s.close()


def decode(reply: zenoh.Reply) -> tuple[str, str, str]:
    """(code, text, encoding) of a reply: 'ok' and the site for a summary, else the error's code and text."""
    if reply.ok is not None:
        body = json.loads(reply.ok.payload.to_bytes())
        return "ok" if body.get("success") else "ok-infeasible", str(body.get("site")), str(reply.ok.encoding)
    if reply.err is None:
        return "no-reply", "", ""
    err = json.loads(reply.err.payload.to_bytes())
    return str(err.get("code")), str(err.get("error")), str(reply.err.encoding)


def run_clients(port: int, reqs: Sequence[Request], deadline_s: float) -> list[Result]:
    """One Zenoh session per request, all connected first, then every get at the same moment."""
    sessions = [client_session(port) for _ in reqs]
    try:
        for s in sessions:
            wait_for_peers(s, timeout_s=10.0)
        results = [Result(r) for r in reqs]
        go = threading.Barrier(len(reqs))

        def one(s: zenoh.Session, res: Result) -> None:
            go.wait()
            t0 = time.monotonic()
            for reply in s.get(request_key(SITE), payload=res.request.payload, timeout=deadline_s):
                try:
                    code, text, enc = decode(reply)
                except Exception as exc:  # noqa: BLE001 - a reply that is not JSON is a finding
                    code, text, enc = "not-json", repr(exc), ""
                res.replies.append((code, text))
                res.encodings.append(enc)
            res.latency_s = time.monotonic() - t0

        threads = [threading.Thread(target=one, args=(s, r)) for s, r in zip(sessions, results, strict=True)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(deadline_s + 30.0)
        return results
    finally:
        for s in sessions:
            s.close()


def worker_pids(pid: int) -> set[int]:
    """The service's worker processes (multiprocessing's spawned children, not its resource tracker)."""
    import psutil

    out = set()
    try:
        for c in psutil.Process(pid).children(recursive=True):
            try:
                if any("spawn_main" in a for a in c.cmdline()):
                    out.add(c.pid)
            except (psutil.NoSuchProcess, psutil.ZombieProcess):
                pass
    except psutil.NoSuchProcess:
        pass
    return out


def sigterm_during(port: int, proc: subprocess.Popen[str], payload: bytes, *, after_s: float = 1.0
                   ) -> tuple[float, int, list[tuple[str, str]], set[int]]:
    """Start a long request, SIGTERM the service ``after_s`` later: (stop time s, exit code, replies that
    request got, worker pids still alive 1 s after the exit)."""
    s = client_session(port)
    got: list[tuple[str, str]] = []
    try:
        wait_for_peers(s, timeout_s=10.0)
        pids = worker_pids(proc.pid)

        def ask() -> None:
            for reply in s.get(request_key(SITE), payload=payload, timeout=60.0):
                code, text, _ = decode(reply)
                got.append((code, text))

        t = threading.Thread(target=ask)
        t.start()
        time.sleep(after_s)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        try:
            rc = proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            rc = -999
        stop_s = time.monotonic() - t0
        t.join(10.0)
        time.sleep(1.0)
        import psutil

        alive = {p for p in pids if psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE}
        return stop_s, rc, got, alive
    finally:
        s.close()


def same_words(texts: Sequence[tuple[str, str]]) -> bool:
    """Whether every (file name, message) pair says the same once its file name is taken out."""
    return len({re.sub(r"\s+", " ", msg.replace(name, "<F>")) for name, msg in texts}) == 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.bench serve", description=__doc__.split("\n\n")[0])
    ap.add_argument("--clients", type=int, default=50)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--queue", type=int, default=8)
    ap.add_argument("--time-limit", type=float, default=20.0)
    ap.add_argument("--work", default="/tmp/uavplan-bench-serve")
    args = ap.parse_args(argv)
    max_bytes, budget = 64 * 1024, 10_000_000
    missions, outside = prepare(Path(args.work))
    by_kind = requests(outside, max_request_bytes=max_bytes, slow_iterations=20000)
    port = free_port()
    t_start = time.monotonic()
    log = (Path(args.work) / "serve.log").open("w")
    proc = start_service(port, missions, cache=Path(args.work) / "cache", jobs=args.jobs, queue=args.queue,
                         time_limit_s=args.time_limit, max_budget=budget, max_request_bytes=max_bytes, stderr=log)
    try:
        wait_up(port, proc)
        print(f"service up in {time.monotonic() - t_start:.1f} s ({args.jobs} jobs, {args.queue} queued, "
              f"time limit {args.time_limit:g} s)")
        deadline = args.time_limit + 10.0
        results = run_clients(port, mix(by_kind, args.clients), deadline)
        failures = report(results, deadline)
        stop_s, rc, got, alive = sigterm_during(port, proc, by_kind["slow"][0].payload)
        print(f"SIGTERM with a long request running: stopped in {stop_s:.2f} s, exit {rc}, that request got "
              f"{[c for c, _ in got]}, worker processes left: {len(alive)}")
        if stop_s > 5.0 or rc != 0 or [c for c, _ in got] != ["stopping"] or alive:
            failures += 1
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
    print(f"service log: {log.name}")
    print("PASS" if failures == 0 else f"FAIL ({failures})")
    return 0 if failures == 0 else 1


def report(results: Sequence[Result], deadline_s: float) -> int:
    """Print replies per kind and code and the largest latency per kind; return the number of failures."""
    per_kind: dict[str, Counter[str]] = {}
    worst: dict[str, float] = {}
    failures = 0
    for r in results:
        k = r.request.kind
        per_kind.setdefault(k, Counter())
        codes = [c for c, _ in r.replies]
        per_kind[k][codes[0] if len(codes) == 1 else f"{len(codes)} replies"] += 1
        lat = r.latency_s if r.latency_s is not None else float("inf")
        worst[k] = max(worst.get(k, 0.0), lat)
        ok = (len(codes) == 1 and (codes[0] in r.request.expect or codes[0] == "busy") and lat < deadline_s
              and all(e.startswith("application/json") for e in r.encodings))
        if not ok:
            failures += 1
            print(f"  FAIL {k} {r.request.name}: {r.replies} in {lat:.2f} s ({r.encodings})")
    print(f"{len(results)} clients, deadline {deadline_s:g} s each")
    for k, c in per_kind.items():
        print(f"  {k:10s} {sum(c.values()):3d}: " + ", ".join(f"{code} {n}" for code, n in sorted(c.items()))
              + f"; max latency {worst[k]:.2f} s")
    print(f"  max reply latency {max(worst.values()):.2f} s")
    escapes = [(r.request.name, r.replies[0][1]) for r in results
               if r.request.kind == "escaping" and len(r.replies) == 1 and r.replies[0][0] == "bad_request"]
    alike = same_words(escapes) if escapes else True
    print(f"  escaping requests refused with the same words (missing and forbidden alike): {alike}")
    return failures + (0 if alike else 1)


def summary_of(results: Sequence[Result]) -> dict[str, Any]:
    return {r.request.name: r.replies for r in results}


if __name__ == "__main__":
    sys.exit(main())
