"""``python -m tools.bench faults``: a fuzz and fault run of ``uavplan-fleet`` as a user and an adversary would
drive it, each case a real process with a deadline, and the counts the issue asks for.

Cases: mutated mission files (keys deleted, values swapped for extremes, wrong types, byte flips, truncation)
through ``validate`` and ``plan``; output folders that are files, below files, too long, foreign, earlier runs,
file size limits (``ulimit -f``); Zenoh configurations and endpoints that are garbage; archives with flipped
bytes or cut short through ``replay``; Ctrl-C and SIGTERM at random moments; SIGKILL at random moments.

Each case is classified:

- clear: the expected exit code (0, 1, 2, 130, 143), at most one stderr line when it fails, no traceback;
- traceback: ``Traceback`` on stderr;
- hang: not finished within its deadline (killed);
- partial: the output folder is neither absent, nor untouched, nor a complete run (summary.json and every file
  it names), or a staging folder of a finished process is left beside it;
- unclear: anything else (several lines, an unexpected exit code).

Prints the counts and the first examples of each failure; ``--json`` writes every case.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import random
import resource
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
TINY: dict[str, Any] = {
    "version": 1,
    "site": {"name": "tiny", "origin": {"latitude_deg": 46.6, "longitude_deg": 14.2, "altitude_amsl_m": 446.0},
             "bounds": {"min_enu_m": [-12, -12, 0], "max_enu_m": [12, 12, 10]}},
    "obstacles": [{"name": "crate", "box": {"center_m": [0, 6, 1], "size_m": [2, 2, 2]}},
                  {"name": "cube", "mesh": {"file": "meshes/cube.obj", "position_m": [4, -6, 0]}}],
    "vehicles": [{"id": "uav1", "start": {"position_m": [-8, 0, 3], "yaw_deg": 0},
                  "goal": {"position_m": [8, 0, 3], "yaw_deg": 0}}],
    "planner": {"particles": 8, "iterations": 4, "subproblems": 2, "seed": 1, "waypoints": 3},
}
EXTREMES: list[Any] = [None, -1, 0, 1e308, -1e308, 1.0e5 + 1, "x", "", [], {}, True, [1, 2], {"a": 1}, 10**30,
                       "1e3", -0.0, 2**63, "é" * 80]


@dataclass
class Case:
    name: str
    argv: list[str]
    expect: tuple[int, ...]
    out: str | None = None  # output folder to check (relative to the case folder)
    deadline_s: float = 90.0
    signal_after_s: tuple[int, float] | None = None  # (signal, seconds after start) sent to the process group
    fsize: int | None = None  # RLIMIT_FSIZE, bytes
    prepare: Callable[[Path], object] | None = None
    result: dict[str, Any] = field(default_factory=dict)


def tiny(folder: Path, doc: dict[str, Any] | None = None, name: str = "m.yaml", text: str | None = None) -> Path:
    (folder / "meshes").mkdir(exist_ok=True)
    shutil.copy(ROOT / "tests" / "fleet" / "data" / "meshes" / "cube.obj", folder / "meshes" / "cube.obj")
    path = folder / name
    path.write_text(text if text is not None else json.dumps(doc or TINY, indent=1))
    return path


def _leaves(x: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    if isinstance(x, dict):
        return [path] + [p for k, v in x.items() for p in _leaves(v, (*path, k))]
    if isinstance(x, list):
        return [path] + [p for i, v in enumerate(x) for p in _leaves(v, (*path, i))]
    return [path]


def _set(doc: Any, path: tuple[Any, ...], value: Any, delete: bool = False) -> None:
    for k in path[:-1]:
        doc = doc[k]
    if delete:
        del doc[path[-1]]
    else:
        doc[path[-1]] = value


def mutated(rng: random.Random) -> tuple[str, str]:
    """(description, mission text) of one random mutation of the tiny mission."""
    doc = json.loads(json.dumps(TINY))
    kind = rng.choice(["delete", "extreme", "extreme", "flip", "truncate", "duplicate"])
    paths = [p for p in _leaves(doc) if p]
    if kind == "delete":
        p = rng.choice(paths)
        _set(doc, p, None, delete=True)
        return f"delete {p}", json.dumps(doc)
    if kind == "extreme":
        p, v = rng.choice(paths), rng.choice(EXTREMES)
        _set(doc, p, v)
        text = json.dumps(doc).replace("Infinity", ".inf")
        return f"set {p} = {v!r:.30}", text
    if kind == "duplicate":
        doc["vehicles"].append(dict(doc["vehicles"][0]))
        return "duplicate vehicle id", json.dumps(doc)
    text = json.dumps(doc, indent=1)
    if kind == "flip":
        b = bytearray(text.encode())
        for _ in range(rng.randint(1, 4)):
            b[rng.randrange(len(b))] = rng.randrange(256)
        return "byte flips", b.decode("utf-8", "replace")
    return "truncated", text[: rng.randrange(len(text))]


def cases(rng: random.Random, n_mutations: int, n_signals: int) -> list[Case]:
    out: list[Case] = []
    for i in range(n_mutations):
        what, text = mutated(rng)
        cmd = "plan" if i % 4 == 0 else "validate"
        argv = [cmd, "m.yaml"] + (["-o", "out", "--no-publish"] if cmd == "plan" else [])
        out.append(Case(f"mission {what}", argv, (0, 1, 2), out="out" if cmd == "plan" else None,
                        prepare=functools.partial(tiny, text=text)))
    plan = ["plan", "m.yaml", "--no-publish"]

    def afile(f: Path) -> None:
        tiny(f)
        (f / "afile").write_text("keep")

    def foreign(f: Path) -> None:
        tiny(f)
        (f / "out").mkdir()
        (f / "out" / "notes.txt").write_text("mine")

    def earlier(f: Path) -> None:
        tiny(f)
        subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", *plan, "-o", "out"], cwd=f, env=_env(f),
                       capture_output=True, timeout=120)

    out += [
        Case("-o a file", [*plan, "-o", "afile"], (2,), out="afile", prepare=afile),
        Case("-o below a file", [*plan, "-o", "afile/sub"], (2,), out="afile", prepare=afile),
        Case("-o 300 characters", [*plan, "-o", "x" * 300], (2,), prepare=tiny),
        Case("-o a foreign folder", [*plan, "-o", "out"], (2,), out="out", prepare=foreign),
        Case("-o an earlier run", [*plan, "-o", "out"], (0,), out="out", prepare=earlier),
        Case("--zenoh-config missing", ["plan", "m.yaml", "-o", "out", "--zenoh-config", "nope.json5"], (2,),
             out="out", prepare=tiny),
        Case("watch --connect bogus", ["watch", "--connect", "bogus", "--timeout", "1"], (2,)),
        Case("serve --listen bogus", ["serve", "--listen", "tcp/999.1.1.1:x"], (2,)),
        Case("aging --export below a file", ["aging", "--export", "afile/x.csv"], (0, 2), prepare=afile),
        Case("replay a mission file", ["replay", "m.yaml"], (2,), prepare=tiny),
        Case("--cluster at a closed port", [*plan, "-o", "out", "--cluster", f"tcp://127.0.0.1:{_free_port()}"],
             (2,), out="out", prepare=tiny),
    ]
    for k in range(6):
        garbage = "".join(rng.choice("{}[]:,\"' abc123\n") for _ in range(rng.randint(1, 60)))
        out.append(Case(f"zenoh config garbage {k}", ["plan", "m.yaml", "-o", "out", "--zenoh-config", "z.json5"],
                        (0, 2), out="out", prepare=functools.partial(_with_file, name="z.json5", text=garbage)))
        endpoint = rng.choice(["tcp/", "udp/1.2.3.4", "tcp/127.0.0.1:99999", "x/y:1", "tcp/[::1", "", "tcp/a b:1"])
        out.append(Case(f"watch --connect {endpoint!r}", ["watch", "--connect", endpoint, "--timeout", "1"],
                        (0, 2)))
    for _ in range(6):
        size = rng.choice([2_000, 8_000, 20_000, 60_000, 150_000, 400_000])
        out.append(Case(f"ulimit -f {size} B", [*plan, "-o", "out"], (0, 2), out="out", fsize=size,
                        prepare=tiny))
    for _ in range(6):
        flips = rng.randint(1, 40)
        cut = rng.random() < 0.5
        seed = rng.random()
        out.append(Case(f"replay archive {'cut' if cut else f'{flips} flips'}", ["replay", "a.mcap"], (0, 2),
                        prepare=functools.partial(_archive, flips=flips, cut=cut, seed=seed)))
    for k in range(n_signals):
        sig = rng.choice([signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
        after = rng.uniform(0.5, 4.0)
        # before the command has set up its handlers (importing, some 1-2 s) a signal ends the process with
        # its default action: the shell reports 128 + the signal, the documented 130 or 143, and nothing is written
        expect = {signal.SIGINT: (0, 130, -2), signal.SIGTERM: (0, 143, -15), signal.SIGKILL: (0, -9)}[sig]
        workers = rng.choice(["1", "2"])
        out.append(Case(f"{sig.name} after {after:.1f} s (workers {workers})",
                        [*plan, "-o", "out", "--workers", workers], expect, out="out",
                        signal_after_s=(sig, after), prepare=earlier if k % 2 else tiny))
    return out


def _with_file(folder: Path, *, name: str, text: str) -> None:
    tiny(folder)
    (folder / name).write_text(text)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _archive(folder: Path, *, flips: int, cut: bool, seed: float) -> None:
    tiny(folder)
    subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "plan", "m.yaml", "-o", "run", "--no-publish"],
                   cwd=folder, env=_env(folder), capture_output=True, timeout=120)
    raw = bytearray((folder / "run" / "tiny.mcap").read_bytes())
    rng = random.Random(seed)
    if cut:
        raw = raw[: rng.randrange(len(raw))]
    else:
        for _ in range(flips):
            raw[rng.randrange(len(raw))] ^= 1 << rng.randrange(8)
    (folder / "a.mcap").write_bytes(bytes(raw))


def _env(folder: Path) -> dict[str, str]:
    return {**os.environ, "UAVPLAN_CACHE": str(folder / "cache"), "UAVPLAN_STATE_DIR": str(folder / "state"),
            "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "3s"}


def _snapshot(path: Path) -> dict[str, bytes] | None:
    if not path.exists():
        return None
    if path.is_file():
        return {"": path.read_bytes()}
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def _complete(path: Path) -> bool:
    try:
        summary = json.loads((path / "summary.json").read_text())
    except (OSError, ValueError):
        return False
    names = {p.name for p in path.iterdir()}
    expected = {"summary.json"} | ({summary["archive"]} if "archive" in summary else set())
    for vid in summary.get("exports") or {}:
        expected.add(f"{vid}.tlog")
    return expected <= names


def run_case(case: Case, base: Path) -> Case:
    folder = Path(tempfile.mkdtemp(dir=base, prefix="case-"))
    if case.prepare is not None:
        case.prepare(folder)
    out = folder / case.out if case.out else None
    before = _snapshot(out) if out is not None else None

    def child() -> None:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if case.fsize is not None:
            resource.setrlimit(resource.RLIMIT_FSIZE, (case.fsize, case.fsize))

    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "uavplan.fleet.cli", *case.argv], cwd=folder, env=_env(folder),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=child)
    hang = False
    try:
        if case.signal_after_s is not None:
            sig, delay = case.signal_after_s
            try:
                proc.wait(timeout=delay)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, sig)
        err = proc.communicate(timeout=case.deadline_s)[1]
    except subprocess.TimeoutExpired:
        hang = True
        os.killpg(proc.pid, signal.SIGKILL)
        err = proc.communicate()[1]
    wall = time.monotonic() - t0
    time.sleep(0.2)
    lines = err.strip().splitlines()
    leftovers = []
    if out is not None:
        leftovers = [p.name for p in out.parent.glob(f".{out.name}.stage-*")]
    partial = False
    if out is not None and not hang:
        after = _snapshot(out)
        ok = after is None or after == before or (out.is_dir() and _complete(out))
        killed = proc.returncode < 0  # a process that died by a signal cannot remove its staging folder
        partial = not ok or (bool(leftovers) and not killed)
    if hang:
        verdict = "hang"
    elif "Traceback" in err:
        verdict = "traceback"
    elif partial:
        verdict = "partial"
    elif proc.returncode in case.expect and (proc.returncode <= 0 and not lines[1:] or len(lines) == 1):
        verdict = "clear"
    else:
        verdict = "unclear"
    case.result = {"verdict": verdict, "code": proc.returncode, "wall_s": round(wall, 2), "stderr": lines[:3],
                   "leftovers": leftovers}
    shutil.rmtree(folder, ignore_errors=True)
    return case


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.bench faults", description=__doc__.split("\n\n")[0])
    ap.add_argument("--mutations", type=int, default=80, help="mutated mission files (default 80)")
    ap.add_argument("--signals", type=int, default=16, help="signal cases (default 16)")
    ap.add_argument("--jobs", type=int, default=2, help="cases run at once (default 2)")
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--json", default=None, metavar="FILE", help="write every case and its verdict")
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    todo = cases(rng, args.mutations, args.signals)
    base = Path(tempfile.mkdtemp(prefix="uavplan-faults-"))
    t0 = time.monotonic()
    try:
        with ThreadPoolExecutor(args.jobs) as pool:
            done = list(pool.map(lambda c: run_case(c, base), todo))
    finally:
        shutil.rmtree(base, ignore_errors=True)
    counts = Counter(c.result["verdict"] for c in done)
    print(f"cases tried {len(done)} in {time.monotonic() - t0:.0f} s: clear {counts['clear']}, tracebacks "
          f"{counts['traceback']}, hangs {counts['hang']}, partial outputs {counts['partial']}, unclear "
          f"{counts['unclear']}")
    for verdict in ("traceback", "hang", "partial", "unclear"):
        for c in [c for c in done if c.result["verdict"] == verdict][:5]:
            print(f"  {verdict}: {c.name}: exit {c.result['code']}: {c.result['stderr']} {c.result['leftovers']}")
    if args.json:
        Path(args.json).write_text(json.dumps([{k: v for k, v in asdict(c).items() if k != "prepare"}
                                               for c in done], indent=1, default=str))
    return 0 if counts["clear"] == len(done) else 1


if __name__ == "__main__":
    sys.exit(main())
