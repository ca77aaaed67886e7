"""The aging ledger end to end: accumulation over committed runs, run-id deduplication, flown records, wear
feeding back into planning, durability under SIGKILL, concurrent writers, the archive's before/after, CSV."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from uavplan.aging import COMPONENTS, AgingParameters, Damage, battery_end_of_life, capacity_fade
from uavplan.fleet.cli import main
from uavplan.fleet.ledger import Ledger, Record
from uavplan.io.archive import read_archive

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "missions" / "paper.yaml"


def cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def fast_paper(tmp_path: Path, *, favour_time: bool = False, name: str = "paper.yaml") -> Path:
    """The paper mission with a smaller swarm (and, optionally, a preference for short flights)."""
    m = yaml.safe_load(PAPER.read_text())
    m["planner"].update(particles=24, subproblems=4, iterations=40)
    if favour_time:
        m["vehicles"][0]["weighting"]["preference"] = {"length": 0.1, "harshness": 0.1, "time": 5.0,
                                                       "energy": 0.1, "aging": 0.1}
    path = tmp_path / name
    path.write_text(yaml.safe_dump(m))
    return path


def airframe_part(damage: dict[str, float]) -> np.ndarray:
    """The components that stay with the airframe (arms, bearings, exposure): additive over missions."""
    return np.array([v for k, v in damage.items() if k != "battery"])


def record(run_id: str, serial: str, value: float, vehicle: str = "uav1", source: str = "plan") -> Record:
    d = Damage.from_dict({c: value * (k + 1) for k, c in enumerate(COMPONENTS)})
    return Record(run_id=run_id, serial=serial, airframe="table1", source=source, site="s", vehicle=vehicle,
                  mission_hash="h", damage=d, flight_time_s=10.0, arm_cycles=3.0, electrical_energy_j=500.0,
                  depth_of_discharge=0.01, f5=0.5)


# ---- accumulation ----------------------------------------------------------------------------------------------------
@pytest.mark.e2e
def test_three_committed_runs_give_three_increments(tmp_path, capsys):
    state = tmp_path / "state"
    mission = fast_paper(tmp_path)  # the accumulation, not the planning, is under test (the site: 40 s more)
    increments = []
    for k in range(3):
        out = tmp_path / f"out{k}"
        assert main(["plan", str(mission), "-o", str(out), "--no-publish", "--commit", "--state", str(state)]) == 0, \
            capsys.readouterr().err
        increments.append(json.loads((out / "summary.json").read_text()))
    runs = {d["run_id"] for d in increments}
    assert len(runs) == 3  # every planning run has its own id
    first = increments[0]["vehicles"]
    with Ledger(state) as ledger:
        assert len(ledger.history()) == 3 * len(first)
        for v in first:
            st = ledger.state(v["serial"])
            assert st.missions == 3
            # same mission, same seed: three equal plans (wear feeds back in steps of 1 % of life; three
            # missions use ~1e-4), so three times the first increment
            inc = v["aging_increment"]
            np.testing.assert_allclose(airframe_part(st.damage.to_dict()), 3 * airframe_part(inc["damage"]), rtol=1e-9)
            np.testing.assert_allclose(st.flight_time_s, 3 * inc["flight_time_s"], rtol=1e-9)
            # the battery's fade goes with the pack: Xu's curve of three flights' f_d and the rest between them
            assert st.pack is not None and st.pack.serial == f"{v['serial']}/battery"
            np.testing.assert_allclose(st.pack.flight_degradation, 3 * inc["battery_degradation"], rtol=1e-9)
            np.testing.assert_allclose(st.damage.battery, capacity_fade(st.pack.degradation, AgingParameters()) / 0.2,
                                       rtol=1e-9)
    # the third summary's "after" is the ledger's state after it
    last = increments[2]
    for v in last["vehicles"]:
        np.testing.assert_allclose(airframe_part(last["ledger"]["after"][v["serial"]]["damage"]),
                                   3 * airframe_part(v["aging_increment"]["damage"]), rtol=1e-9)


@pytest.mark.e2e
def test_a_run_recorded_twice_counts_once_and_a_flight_replaces_its_plan(tmp_path, rng):
    from tests.fleet.test_replay import _flight_log

    state, out = tmp_path / "state", tmp_path / "out"
    mission = fast_paper(tmp_path)
    assert main(["plan", str(mission), "-o", str(out), "--no-publish"]) == 0
    assert not (state / "ledger.sqlite3").exists()  # planning alone records nothing
    archive = out / "paper.mcap"
    for _ in range(2):  # the archived plans, twice: one record
        proc = cli("replay", str(archive), "--commit", "--state", str(state))
        assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    v = summary["vehicles"][0]
    with Ledger(state) as ledger:
        assert [r["source"] for r in ledger.history()] == ["plan"]
        st = ledger.state(v["serial"])
        np.testing.assert_allclose(airframe_part(st.damage.to_dict()), airframe_part(v["aging_increment"]["damage"]),
                                   rtol=1e-12)
        assert st.pack is not None
        np.testing.assert_allclose(st.pack.flight_degradation, v["aging_increment"]["battery_degradation"],
                                   rtol=1e-12)
    # the flown trajectory (a perfect flight, logged at 50 Hz) replaces the planned record, and only once
    from uavplan.fleet.replay import _plan_samples

    contents = read_archive(archive)
    tp, pos = _plan_samples(contents, "uav1")

    class Track:  # the archived plan at 50 Hz, flown exactly
        t_f = float(tp[-1])

        @staticmethod
        def positions(t):
            return np.column_stack([np.interp(t, tp, pos[:, k]) for k in range(3)])

    log = tmp_path / "flight.tlog"
    _flight_log(log, Track, np.random.default_rng(0), offset=np.zeros(3), noise_m=0.0, rate_hz=50.0)
    for _ in range(2):
        proc = cli("replay", str(archive), "--flight", str(log), "--commit", "--state", str(state))
        assert proc.returncode == 0, proc.stderr
    proc = cli("replay", str(archive), "--commit", "--state", str(state))  # a planned record never replaces it
    assert proc.returncode == 0, proc.stderr
    with Ledger(state) as ledger:
        hist = ledger.history()
        assert [r["source"] for r in hist] == ["flight"]
        flown = ledger.state(v["serial"])
    planned = v["aging_increment"]
    # flown from a 10 Hz archived plan re-sampled at 50 Hz and differentiated: time terms agree closely,
    # the battery by its energy, the arm by its ground-air-ground cycle
    np.testing.assert_allclose(flown.flight_time_s, planned["flight_time_s"], rtol=0.02)
    np.testing.assert_allclose(flown.damage.exposure, planned["damage"]["exposure"], rtol=0.02)
    assert flown.pack is not None
    np.testing.assert_allclose(flown.pack.flight_degradation, planned["battery_degradation"], rtol=0.03)
    np.testing.assert_allclose(max(flown.damage.arm), max(planned["damage"][f"arm{i}"] for i in range(1, 5)),
                               rtol=0.15)


# ---- wear feeds back -------------------------------------------------------------------------------------------------
@pytest.mark.e2e
def test_a_worn_airframe_gets_a_gentler_plan_and_a_worn_out_one_is_refused(tmp_path, capsys):
    mission = fast_paper(tmp_path, favour_time=True)
    fresh_out, worn_out, state = tmp_path / "fresh", tmp_path / "worn", tmp_path / "state"
    assert main(["plan", str(mission), "-o", str(fresh_out), "--no-publish", "--state", str(state)]) == 0
    with Ledger(state) as ledger:  # the airframe has flown: its arm 1 has used 60 % of its life
        ledger.commit([Record.from_assessment(
            {"damage": {**Damage().to_dict(), "arm1": 0.6}, "flight_time_s": 3.6e5, "arm_cycles": [1e4] * 4,
             "electrical_energy_j": 0.0, "depth_of_discharge": 0.0, "f5": 0.0},
            run_id="history", serial="paper/uav1", airframe="table1", source="flight", site="paper",
            vehicle="uav1", mission_hash="-")])
    assert main(["plan", str(mission), "-o", str(worn_out), "--no-publish", "--state", str(state)]) == 0
    fresh = json.loads((fresh_out / "summary.json").read_text())["vehicles"][0]
    worn = json.loads((worn_out / "summary.json").read_text())["vehicles"][0]
    tau_h = 0.65 * 9.806 / 4 * 7.5e-7 / 3.13e-5
    assert worn["tau_max_nm"] == pytest.approx(tau_h + (0.05 - tau_h) * (1 - 0.5 * 0.6), rel=1e-12)
    fresh_cert, worn_cert = fresh["aging_increment"], worn["aging_increment"]
    # the fresh, time-favouring plan uses torque the worn airframe no longer has: the worn plan is slower and
    # its arms see smaller stress ranges, so it ages them less per mission
    assert worn["t_f_s"] > 1.05 * fresh["t_f_s"]
    assert worn_cert["max_stress_range_pa"] < fresh_cert["max_stress_range_pa"]
    assert max(worn_cert["damage"][f"arm{i}"] for i in range(1, 5)) < \
        max(fresh_cert["damage"][f"arm{i}"] for i in range(1, 5))
    assert worn["aging_before"]["arm1"] == 0.6
    # past the limit: refused before planning, with the serial and the component named
    with Ledger(state) as ledger:
        ledger.commit([Record.from_assessment(
            {"damage": {**Damage().to_dict(), "battery": 1.0}, "flight_time_s": 1.0, "arm_cycles": [1] * 4,
             "electrical_energy_j": 0.0, "depth_of_discharge": 1.0, "f5": 0.0,
             "battery_degradation": battery_end_of_life(AgingParameters())}, run_id="wear-out",
            serial="paper/uav1", airframe="table1", source="flight", site="paper", vehicle="uav1",
            mission_hash="-")])
    capsys.readouterr()
    assert main(["plan", str(mission), "-o", str(tmp_path / "refused"), "--no-publish", "--state", str(state)]) == 2
    err = capsys.readouterr().err
    assert "airframe 'paper/uav1' is worn out: battery has used 100.0% of its life" in err
    assert not (tmp_path / "refused").exists()  # nothing written


# ---- durability ------------------------------------------------------------------------------------------------------
SERIALS = [f"SN-{i}" for i in range(5)]

# A fresh interpreter that never opens the ledger itself forks each committing child, so no SQLite state is
# inherited across fork (SQLite forbids that); it kills the child at a random instant, then waits for "go".
HARNESS = r"""
import os, signal, sys, time
import numpy as np
from uavplan.aging import COMPONENTS, Damage
from uavplan.fleet.ledger import Ledger, Record
state, trials, seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
swap = len(sys.argv) > 4  # every mission flies each airframe with another pack: swaps in every commit
serials = [f"SN-{i}" for i in range(5)]
rng = np.random.default_rng(seed)
def record(run, serial):
    d = Damage.from_dict({c: 1e-3 * (k + 1) for k, c in enumerate(COMPONENTS)})
    k = int(run.split("-")[1])
    pack = f"PK-{(int(serial[3:]) + k) % 7}" if swap else ""
    return Record(run_id=run, serial=serial, airframe="table1", source="plan", site="s", vehicle=serial,
                  mission_hash="h", damage=d, flight_time_s=10.0, arm_cycles=3.0, electrical_energy_j=500.0,
                  depth_of_discharge=0.01, f5=0.5, pack=pack, battery_degradation=1e-4)
for trial in range(trials):
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the committing child: one 5-vehicle mission after another, until killed
        os.close(r)
        ledger = Ledger(state)
        os.write(w, b"r")
        k = 0
        while True:
            ledger.commit([record(f"{trial:03d}-{k:06d}", s) for s in serials])
            k += 1
    os.close(w)
    os.read(r, 1)
    time.sleep(float(rng.uniform(0.0, 0.05)))  # a commit takes a few ms: the kill lands anywhere in one
    os.kill(pid, signal.SIGKILL)
    _, status = os.waitpid(pid, 0)
    assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL
    print("killed", flush=True)
    if sys.stdin.readline().strip() != "go":
        break
"""


def test_sigkill_at_random_points_leaves_whole_missions_only(tmp_path):
    state, trials = tmp_path / "state", 60
    h = subprocess.Popen([sys.executable, "-c", HARNESS, str(state), str(trials), "5"], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True)
    assert h.stdin is not None and h.stdout is not None
    committed, grew = 0, 0
    try:
        for trial in range(trials):
            assert h.stdout.readline().strip() == "killed"
            with Ledger(state) as ledger:
                assert ledger.integrity_ok(), f"trial {trial}: corrupt"
                by_run: dict[str, int] = {}
                for rec in ledger.history():
                    by_run[rec["run_id"]] = by_run.get(rec["run_id"], 0) + 1
                assert set(by_run.values()) <= {len(SERIALS)}, f"trial {trial}: a mission was half recorded"
                n = len(by_run)
                for s in SERIALS:  # and each airframe's state is exactly the sum of the whole missions
                    st = ledger.state(s)
                    assert st.missions == n
                    np.testing.assert_allclose(st.damage.exposure, n * 1e-3 * 10, rtol=1e-9)
                    assert st.pack is not None and st.pack.missions == n
                    np.testing.assert_allclose(st.pack.flight_degradation, n * 1e-4, rtol=1e-9)
            grew += n > committed
            committed = n
            h.stdin.write("go\n")
            h.stdin.flush()
    finally:
        h.stdin.close()
        h.wait(30)
    assert h.returncode == 0
    assert grew >= trials // 2, grew  # most kills landed among commits, not before the first one


def test_pack_swaps_survive_sigkill_and_every_pack_keeps_its_history(tmp_path):
    """Seven packs rotate through five airframes (mission k: airframe i flies pack (i + k) mod 7), so every commit
    swaps packs; a real process is killed at random instants. After each kill: every mission whole or absent,
    each pack's history exactly the missions it flew (in which airframe), each airframe flying the pack of its
    last whole mission, and a swap row for every pack change."""
    state, trials = tmp_path / "state", 25
    h = subprocess.Popen([sys.executable, "-c", HARNESS, str(state), str(trials), "11", "swap"], stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True)
    assert h.stdin is not None and h.stdout is not None
    grew = 0
    try:
        for trial in range(trials):
            assert h.stdout.readline().strip() == "killed"
            with Ledger(state) as ledger:
                assert ledger.integrity_ok(), f"trial {trial}: corrupt"
                runs = sorted({r["run_id"] for r in ledger.history()})
                flown: dict[str, list[tuple[str, str]]] = {}
                for run in runs:
                    k = int(run.split("-")[1])
                    for i, s in enumerate(SERIALS):
                        flown.setdefault(f"PK-{(i + k) % 7}", []).append((run, s))
                for pack, expected in flown.items():
                    got = [(r["run_id"], r["serial"]) for r in ledger.history() if r["pack"] == pack]
                    assert got == expected, f"trial {trial}: history of {pack}"
                    st = ledger.pack_state(pack)
                    assert st.missions == len(expected)
                    np.testing.assert_allclose(st.flight_degradation, len(expected) * 1e-4, rtol=1e-12)
                if runs:
                    k = int(runs[-1].split("-")[1])
                    for i, s in enumerate(SERIALS):
                        assert ledger.installed(s) == f"PK-{(i + k) % 7}", f"trial {trial}: {s}"
                # a swap for every record whose pack differs from its airframe's previous one
                installs = ledger.installs()
                seen: dict[str, str] = {}
                swaps = 0
                for r in ledger.history():
                    swaps += seen.get(r["serial"]) != r["pack"]
                    seen[r["serial"]] = r["pack"]
                assert len(installs) == swaps, f"trial {trial}: {len(installs)} installs, {swaps} swaps"
                grew += bool(runs)
            h.stdin.write("go\n")
            h.stdin.flush()
    finally:
        h.stdin.close()
        h.wait(30)
    assert h.returncode == 0
    assert grew >= trials // 2, grew




@pytest.mark.e2e
def test_two_concurrent_plan_commits_lose_no_update(tmp_path):
    state = tmp_path / "state"
    mission = fast_paper(tmp_path)
    procs = [subprocess.Popen([sys.executable, "-m", "uavplan.fleet.cli", "plan", str(mission), "-o",
                               str(tmp_path / f"o{k}"), "--no-publish", "--commit", "--state", str(state), "--seed",
                               str(k)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for k in range(2)]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    incs = [json.loads((tmp_path / f"o{k}" / "summary.json").read_text())["vehicles"][0] for k in range(2)]
    with Ledger(state) as ledger:
        assert len(ledger.history()) == 2
        st = ledger.state("paper/uav1")
    total = sum(airframe_part(v["aging_increment"]["damage"]) for v in incs)
    np.testing.assert_allclose(airframe_part(st.damage.to_dict()), total, rtol=1e-12)
    assert st.pack is not None
    np.testing.assert_allclose(st.pack.flight_degradation, sum(v["aging_increment"]["battery_degradation"]
                                                               for v in incs), rtol=1e-12)


WRITER = r"""
import sys
from uavplan.aging import COMPONENTS, Damage
from uavplan.fleet.ledger import Ledger, Record
state, tag, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
d = Damage.from_dict({c: 1e-4 * (k + 1) for k, c in enumerate(COMPONENTS)})
with Ledger(state) as ledger:  # both writers also race to create the ledger
    for k in range(n):
        ledger.commit([Record(run_id=f"{tag}-{k}", serial=s, airframe="table1", source="plan", site="s",
                              vehicle=s, mission_hash="h", damage=d, flight_time_s=1.0, arm_cycles=1.0,
                              electrical_energy_j=1.0, depth_of_discharge=0.0, f5=0.0) for s in ("SN-0", "SN-1")])
"""


def test_concurrent_writers_interleave_without_loss(tmp_path):
    state = str(tmp_path / "state")
    ps = [subprocess.Popen([sys.executable, "-c", WRITER, state, tag, "40"]) for tag in ("a", "b")]
    for p in ps:
        assert p.wait(120) == 0
    with Ledger(state) as ledger:
        assert ledger.state(SERIALS[0]).missions == 80
        np.testing.assert_allclose(ledger.state(SERIALS[1]).damage.exposure, 80 * 1e-4 * 10, rtol=1e-12)


# ---- what the outputs carry, and the aging command -------------------------------------------------------------------
@pytest.mark.e2e
def test_archive_carries_before_and_after_and_the_aging_command_shows_and_exports(tmp_path, capsys):
    state = tmp_path / "state"
    mission = fast_paper(tmp_path)
    with Ledger(state) as ledger:
        ledger.commit([record("earlier", "paper/uav1", 1e-6)])
        before = ledger.state("paper/uav1").damage.to_dict()
    out = tmp_path / "out"
    assert main(["plan", str(mission), "-o", str(out), "--no-publish", "--commit", "--state", str(state)]) == 0
    msg = read_archive(out / "paper.mcap").messages["/uav1/aging"][0][1]
    assert msg["committed"] and msg["serial"] == "paper/uav1"
    # the battery's figure is the pack's as of the time it is read (its rest counts): the airframe's parts exactly
    np.testing.assert_allclose(airframe_part(msg["before"]), airframe_part(before), rtol=1e-15)
    with Ledger(state) as ledger:
        after = ledger.state("paper/uav1").damage.to_dict()
    np.testing.assert_allclose(airframe_part(msg["after"]), airframe_part(after), rtol=1e-12)
    np.testing.assert_allclose(airframe_part(msg["after"]) - airframe_part(msg["before"]),
                               airframe_part(msg["increment"]["damage"]), rtol=1e-9, atol=1e-20)
    capsys.readouterr()
    csv_path = tmp_path / "exp" / "ledger.csv"
    assert main(["aging", "paper/uav1", "--state", str(state), "--export", str(csv_path)]) == 0
    shown = capsys.readouterr().out
    for label in ("per component", "history", "remaining missions", "arm1", "battery", "exposure"):
        assert label in shown
    rows = list(csv.DictReader(csv_path.open()))
    assert [r["run_id"] for r in rows][0] == "earlier" and len(rows) == 2
    np.testing.assert_allclose(sum(float(r["exposure"]) for r in rows), after["exposure"], rtol=1e-12)
    assert main(["aging", "nope", "--state", str(state)]) == 2
    assert "no airframe 'nope' in ledger" in capsys.readouterr().err
    assert main(["aging", "paper/uav1", "--state", str(state), "--replace", "battery"]) == 0
    assert "replacement of battery" in capsys.readouterr().out
    assert main(["aging", "paper/uav1", "--state", str(state), "--json"]) == 0
    st = json.loads(capsys.readouterr().out)["airframes"][0]
    assert st["damage"]["battery"] == 0.0 and st["damage"]["exposure"] == after["exposure"]
