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
