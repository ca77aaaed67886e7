"""Packs as serials in the ledger: calendar fade between two recorded missions against the closed form, a
version-1 ledger migrated, the BLAST-Lite state carried per pack, swaps by hand."""

from __future__ import annotations

import datetime as dt
import math
import sqlite3

import numpy as np
import pytest

from uavplan.aging import COMPONENTS, AgingParameters, Damage, battery_end_of_life
from uavplan.fleet.errors import LedgerError
from uavplan.fleet.ledger import Ledger, Record

T0 = dt.datetime(2026, 3, 1, 8, 0, tzinfo=dt.UTC)
# NMC coefficients written out (uavplan.aging.BATTERY_CHEMISTRIES["nmc"]): k_T, k_sigma, k_t, alpha_sei, beta_sei
K_T, K_SOC, K_CAL, A_SEI, B_SEI = 0.07848, 1.153, 1.328e-10, 0.1144, 43.40


def flight(run: str, serial: str, *, pack: str = "", f_d: float = 2e-5, dod: float = 0.3, tf: float = 600.0,
           rest_soc: float | None = None, rest_t: float = 25.0, model: str = "xu") -> Record:
    d = Damage.from_dict({c: 1e-5 for c in COMPONENTS})
    return Record(run_id=run, serial=serial, airframe="table1", source="flight", site="s", vehicle="uav1",
                  mission_hash="h", damage=d, flight_time_s=tf, arm_cycles=2.0, electrical_energy_j=dod * 87912,
                  depth_of_discharge=dod, f5=1.0, pack=pack, battery_degradation=f_d, rest_soc=rest_soc,
                  rest_temperature_c=rest_t, battery_model=model)


def xu_fade(f: float) -> float:
    return 1 - A_SEI * math.exp(-B_SEI * f) - (1 - A_SEI) * math.exp(-f)


def test_calendar_fade_between_two_recorded_missions_is_the_closed_form(tmp_path):
    """Flight 1 lands at T0, the pack rests 3 days at 40 % and 30 degC, flight 2 (600 s) lands at T0 + 3 d."""
    t1 = T0 + dt.timedelta(days=3)
    with Ledger(tmp_path) as ledger:
        ledger.commit([flight("r1", "AF-1", pack="PK-1", rest_soc=0.4, rest_t=30.0)], at=T0)
        ledger.commit([flight("r2", "AF-1", pack="PK-1", rest_soc=0.4, rest_t=30.0)], at=t1)
        st = ledger.pack_state("PK-1", at=t1)
        later = ledger.pack_state("PK-1", at=t1 + dt.timedelta(days=10))
        af = ledger.state("AF-1", at=t1)
    rest_s = 3 * 86400 - 600.0  # the second flight's own time is in its f_d
    s_t = math.exp(K_T * 5 * 298.15 / 303.15)
    f_rest = K_CAL * rest_s * math.exp(K_SOC * (0.4 - 0.5)) * s_t
    np.testing.assert_allclose(st.rest_degradation, f_rest, rtol=1e-3)  # coefficients rounded in the test
    np.testing.assert_allclose(st.capacity_fade, xu_fade(2 * 2e-5 + f_rest), rtol=1e-3)
    np.testing.assert_allclose(later.rest_degradation - st.rest_degradation,
                               K_CAL * 10 * 86400 * math.exp(K_SOC * -0.1) * s_t, rtol=1e-3)
    assert af.pack is not None and af.pack.serial == "PK-1"
    np.testing.assert_allclose(af.damage.battery, st.capacity_fade / 0.2, rtol=1e-12)
    np.testing.assert_allclose(af.state_of_health, 1 - 2e-5, rtol=1e-12)  # its worst part: 2 x 1e-5


def test_a_swap_moves_the_fade_with_the_pack_and_the_wear_stays_with_the_airframe(tmp_path):
    with Ledger(tmp_path) as ledger:
        ledger.commit([flight("r1", "AF-1", pack="PK-1", f_d=1e-3), flight("r1", "AF-2", pack="PK-2")], at=T0)
        # PK-1 moves into AF-2, PK-2 into AF-1: recorded with the next mission
        ledger.commit([flight("r2", "AF-1", pack="PK-2"), flight("r2", "AF-2", pack="PK-1", f_d=1e-3)],
                      at=T0 + dt.timedelta(hours=1))
        at = T0 + dt.timedelta(hours=1)
        a1, a2 = ledger.state("AF-1", at=at), ledger.state("AF-2", at=at)
        assert (a1.pack.serial, a2.pack.serial) == ("PK-2", "PK-1")  # type: ignore[union-attr]
        assert a1.pack.flight_degradation == pytest.approx(4e-5)  # type: ignore[union-attr]
        assert a2.pack.flight_degradation == pytest.approx(2e-3)  # type: ignore[union-attr]
        assert a1.damage.exposure == a2.damage.exposure == pytest.approx(2e-5)
        assert [(i["pack"], i["airframe"]) for i in ledger.installs()] == [
            ("PK-1", "AF-1"), ("PK-2", "AF-2"), ("PK-2", "AF-1"), ("PK-1", "AF-2")]
        # by hand: PK-3 (new, LMO) into AF-1; AF-1's battery is now PK-3's (fresh)
        ledger.install("PK-3", "AF-1", at=at, chemistry="lmo")
        assert ledger.installed("AF-1") == "PK-3" and ledger.state("AF-1", at=at).damage.battery == 0.0
        with pytest.raises(LedgerError, match="flies pack 'PK-1' in two airframes"):
            ledger.commit([flight("r3", "AF-1", pack="PK-1"), flight("r3", "AF-2", pack="PK-1")])
        with pytest.raises(LedgerError, match="has no time zone"):
            ledger.commit([flight("r4", "AF-1")], at=dt.datetime(2026, 1, 1))


V1 = """
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE airframes (serial TEXT PRIMARY KEY, airframe TEXT NOT NULL, first_recorded_utc TEXT NOT NULL);
CREATE TABLE records (seq INTEGER PRIMARY KEY AUTOINCREMENT, run_id TEXT NOT NULL, serial TEXT NOT NULL
    REFERENCES airframes(serial), source TEXT NOT NULL CHECK (source IN ('plan', 'flight')), recorded_utc TEXT NOT
    NULL, site TEXT NOT NULL, vehicle TEXT NOT NULL, mission_hash TEXT NOT NULL, flight_time_s REAL NOT NULL,
    arm_cycles REAL NOT NULL, electrical_energy_j REAL NOT NULL, depth_of_discharge REAL NOT NULL, f5 REAL NOT NULL,
    {cols}, UNIQUE (run_id, serial));
CREATE TABLE replacements (seq INTEGER PRIMARY KEY AUTOINCREMENT, serial TEXT NOT NULL REFERENCES
    airframes(serial), component TEXT NOT NULL, recorded_utc TEXT NOT NULL, damage_before REAL NOT NULL,
    record_seq INTEGER NOT NULL);
INSERT INTO meta VALUES ('schema_version', '1');
INSERT INTO airframes VALUES ('OLD-1', 'table1', '2026-01-01T00:00:00+00:00');
"""


def test_a_version_1_ledger_is_read_as_is_and_migrated_on_first_write(tmp_path):
    conn = sqlite3.connect(tmp_path / "ledger.sqlite3")
    conn.executescript(V1.format(cols=", ".join(f"{c} REAL NOT NULL" for c in COMPONENTS)))
    for k in range(2):
        conn.execute(f"INSERT INTO records (run_id, serial, source, recorded_utc, site, vehicle, mission_hash, "
                     f"flight_time_s, arm_cycles, electrical_energy_j, depth_of_discharge, f5, "
                     f"{', '.join(COMPONENTS)}) "
                     f"VALUES (?, 'OLD-1', 'plan', ?, 's', 'uav1', 'h', 60, 1, 3000, 0.03, 1, "
                     f"{', '.join(['1e-4'] * len(COMPONENTS))})", (f"old{k}", f"2026-01-0{k + 1}T00:00:00+00:00"))
    conn.commit()
    conn.close()
    f_eol_lmo = battery_end_of_life(AgingParameters.for_chemistry("lmo"))
    with Ledger(tmp_path, create=False) as ro:  # read-only: a migrated copy in memory, the file untouched
        assert ro.pack_state("OLD-1/battery", at="2026-01-02T00:00:00+00:00").flight_degradation == \
            pytest.approx(2e-4 * f_eol_lmo, rel=1e-12)
    version = sqlite3.connect(tmp_path / "ledger.sqlite3").execute("SELECT value FROM meta").fetchone()[0]
    assert version == "1"
    with Ledger(tmp_path) as ledger:  # a writer migrates in one transaction
        ledger.commit([flight("new", "OLD-1", f_d=1e-5)], at="2026-01-03T00:00:00+00:00")
        st = ledger.state("OLD-1", at="2026-01-03T00:00:00+00:00")
        assert st.missions == 3 and st.damage.exposure == pytest.approx(2e-4 + 1e-5)
        assert st.pack is not None and st.pack.serial == "OLD-1/battery" and st.pack.chemistry == "lmo"
        assert st.pack.flight_degradation == pytest.approx(2e-4 * f_eol_lmo + 1e-5, rel=1e-12)
        assert ledger.integrity_ok()
    version = sqlite3.connect(tmp_path / "ledger.sqlite3").execute("SELECT value FROM meta").fetchone()[0]
    assert version == "2"


def test_a_blast_pack_carries_its_state_from_record_to_record(tmp_path):
    blast = pytest.importorskip("uavplan.blast")
    if not blast.available():
        pytest.skip("BLAST-Lite is not installed")
    model = "blast:Nmc111_Gr_Sanyo2Ah_Battery"
    t1 = T0 + dt.timedelta(hours=4)
    with Ledger(tmp_path) as ledger:
        ledger.commit([flight("r1", "AF-1", pack="PK-B", model=model)], at=T0)
        ledger.commit([flight("r2", "AF-1", pack="PK-B", model=model)], at=t1)
        st = ledger.pack_state("PK-B", at=t1)
    # independently: the same segments through BLAST-Lite's own model object, never saved in between
    cell = blast.model_class(model)()
    for t, soc in (([0, 600], [1.0, 0.7]),  # flight 1
                   ([0, 4 * 3600 - 600 - 1080], [0.7, 0.7]),  # rest at the post-flight SoC
                   ([0, 1080], [0.7, 1.0]),  # the 1C charge (0.3 h)
                   ([0, 600], [1.0, 0.7])):  # flight 2
        cell.update_battery_state(np.array(t, float), np.array(soc), np.full(2, 25.0))
    np.testing.assert_allclose(st.capacity_fade, 1 - cell.outputs["q"][-1], rtol=1e-12)
    assert st.blast_state is not None and st.blast_state["model"] == "Nmc111_Gr_Sanyo2Ah_Battery"


# ---- the command line: forecast and assignment ---------------------------------------------------------------------
def run_folder(tmp_path, vehicles: list[tuple[str, float, float]]):
    """A run folder whose summary.json has certified vehicles (id, depth of discharge, flight time s)."""
    import json

    out = tmp_path / "run"
    out.mkdir()
    vs = [{"id": vid, "serial": f"s/{vid}", "aging_increment": {
        "damage": {**{c: 1e-6 for c in COMPONENTS}, "exposure": tf / 3.6e6}, "flight_time_s": tf,
        "depth_of_discharge": dod, "electrical_energy_j": dod * 87912, "battery_degradation": dod / 50}}
        for vid, dod, tf in vehicles]
    (out / "summary.json").write_text(json.dumps({"site": "s", "vehicles": vs}))
    return out


def test_forecast_prints_each_packs_fade_by_the_closed_form(tmp_path, capsys):
    import json

    from uavplan.aging import DutyCycle, forecast_fade
    from uavplan.fleet.cli import main

    run = run_folder(tmp_path, [("uav1", 0.05, 80.0), ("deep", 0.8, 1300.0)])
    assert main(["aging", "--forecast", str(run), "--days", "200", "--flights-per-day", "4", "--temperature-c", "30",
                 "--rest-soc", "0.5", "--state", str(tmp_path / "st"), "--json"]) == 0
    fc = json.loads(capsys.readouterr().out)
    p = AgingParameters()
    for pk, (dod, tf) in zip(fc["packs"], ((0.05, 80.0), (0.8, 1300.0)), strict=True):
        duty = DutyCycle(dod=dod, flight_time_s=tf, flights_per_day=4, temperature_c=30.0, rest_soc=0.5)
        np.testing.assert_allclose(pk["capacity_fade_pct"], 100 * forecast_fade(200.0, duty, p), rtol=1e-12)
        f_eol = battery_end_of_life(p)
        np.testing.assert_allclose(pk["end_of_life_day"], f_eol / duty.daily_degradation(p), rtol=1e-9)
    deep = fc["airframes"][1]  # 4 flights a day of 1300 s for 200 days over 1000 flight hours of exposure
    np.testing.assert_allclose(deep["state_of_health_pct"], 100 * (1 - 200 * 4 * 1300 / 3.6e6), rtol=1e-12)
    assert main(["aging", "--forecast", str(run), "--state", str(tmp_path / "st")]) == 0
    shown = capsys.readouterr().out
    assert "replace on day" in shown and "deep" in shown
    assert main(["aging", "--forecast", str(run), "--rest-soc", "1.5"]) == 2
    assert "--rest-soc: must be in [0, 1], got 1.5" in capsys.readouterr().err
    assert main(["aging", "--forecast", str(tmp_path / "nowhere")]) == 2
    assert "summary.json: not found" in capsys.readouterr().err


def test_assign_gives_the_heavy_mission_to_the_least_worn_and_writes_a_mission_to_plan(tmp_path, capsys):
    import json

    import yaml

    from uavplan.fleet.cli import main
    from uavplan.fleet.mission import load_mission

    state = tmp_path / "st"
    with Ledger(state) as ledger:  # AF-1 and PK-1 worn, AF-2 / PK-2 a little, AF-3 / PK-3 new
        for k, wear in enumerate((0.3, 0.05, 0.0)):
            d = Damage.from_dict({c: wear for c in COMPONENTS})
            ledger.commit([Record(run_id=f"r{k}", serial=f"AF-{k + 1}", airframe="table1", source="flight", site="s",
                                  vehicle="v", mission_hash="h", damage=d, flight_time_s=1.0, arm_cycles=1.0,
                                  electrical_energy_j=1.0, depth_of_discharge=0.1, f5=1.0, pack=f"PK-{k + 1}",
                                  battery_degradation=wear)])
    run = run_folder(tmp_path, [("uav1", 0.05, 80.0), ("uav2", 0.8, 1300.0)])
    mission = tmp_path / "m.yaml"
    doc = yaml.safe_load((ROOT / "missions" / "paper.yaml").read_text())
    doc["vehicles"].append({**doc["vehicles"][0], "id": "uav2"})
    mission.write_text(yaml.safe_dump(doc))
    out = tmp_path / "day.yaml"
    assert main(["aging", "--assign", str(run), "--state", str(state), "--mission", str(mission), "--write",
                 str(out), "--json"]) == 0
    rows = {r["vehicle"]: r for r in json.loads(capsys.readouterr().out)["assignment"]}
    assert rows["uav2"]["airframe"] == "AF-3" and rows["uav2"]["pack"] == "PK-3"  # the deep one: the newest
    assert rows["uav1"]["airframe"] == "AF-2" and rows["uav1"]["pack"] == "PK-2"  # the worn ones stay home
    m = load_mission(out)
    assert [(v.serial, v.pack) for v in m.vehicles] == [("AF-2", "PK-2"), ("AF-3", "PK-3")]
    assert main(["aging", "--assign", str(run), "--airframes", "AF-1", "--state", str(state)]) == 2
    assert "2 missions need as many airframes and packs" in capsys.readouterr().err


from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def test_plan_commit_records_the_mission_files_pack_and_its_storage(tmp_path, capsys):
    import yaml

    from uavplan.errors import MissionError
    from uavplan.fleet.cli import main
    from uavplan.fleet.mission import load_mission

    doc = yaml.safe_load((ROOT / "missions" / "paper.yaml").read_text())
    doc["planner"].update(particles=24, subproblems=4, iterations=30)
    doc["packs"] = [{"serial": "PK-9", "chemistry": "lmo", "storage_soc": 0.55, "storage_temperature_c": 12.0}]
    doc["vehicles"][0].update(serial="AF-9", pack="PK-9")
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(doc))
    state = tmp_path / "st"
    assert main(["plan", str(path), "-o", str(tmp_path / "out"), "--no-publish", "--commit", "--state",
                 str(state)]) == 0, capsys.readouterr().err
    with Ledger(state) as ledger:
        (rec,) = ledger.history()
        assert (rec["serial"], rec["pack"], rec["rest_soc"], rec["rest_temperature_c"]) == ("AF-9", "PK-9", 0.55, 12.0)
        st = ledger.pack_state("PK-9")
        assert st.chemistry == "lmo" and st.airframe == "AF-9" and st.flight_degradation > 0
    # the LMO pack's flight is scored with Xu's LMO coefficients: its f_d is the closed form's
    summary = __import__("json").loads((tmp_path / "out" / "summary.json").read_text())
    inc = summary["vehicles"][0]["aging_increment"]
    lmo = AgingParameters.for_chemistry("lmo")
    from uavplan.aging import calendar_degradation, cycle_degradation, environment_factors
    from uavplan.fleet.mission import adapter

    m = load_mission(path)
    s_t = environment_factors(adapter.environment(m.environment), lmo)["battery_temperature"]
    dod = inc["depth_of_discharge"]
    expected = (cycle_degradation(dod, 1 - dod / 2, 25.0, lmo) + calendar_degradation(inc["flight_time_s"],
                                                                                     1 - dod / 2, 25.0, lmo)) * s_t
    np.testing.assert_allclose(inc["battery_degradation"], expected, rtol=1e-9)
    doc["vehicles"].append({**doc["vehicles"][0], "id": "uav2", "serial": "AF-10"})
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(MissionError, match=r"vehicles\[1\]\.pack: pack 'PK-9' is already flown by vehicles\[0\]"):
        load_mission(path)
