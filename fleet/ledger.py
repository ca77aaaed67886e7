"""The aging ledger: accumulated damage per airframe (serial) and fade per battery pack (serial) across missions,
in one SQLite file.

Where it lives: ``--state DIR``, else ``$UAVPLAN_STATE_DIR``, else the user's data directory
(``platformdirs.user_data_dir("uavplan")``, e.g. ``~/.local/share/uavplan``); the file is ``ledger.sqlite3``.
Planning only reads it (and does not create it); ``plan --commit`` and ``replay --commit`` write it.

One row per (run id, serial) in ``records``: the mission's damage per component, flight time, cycles and energy.
A mission (every vehicle of one run) is recorded in one transaction (``BEGIN IMMEDIATE``, WAL journal,
``synchronous=FULL``), so a process killed at any point leaves the ledger before or after the whole mission. A
run recorded twice counts once; a flown record (``source = 'flight'``, from a flight log) replaces the planned one
of the same run and is never replaced by it. Replacing a part (``replacements``) restarts that component's sum.
The state of an airframe is computed from its records, never stored beside them, so it cannot drift from them.

Packs are serials of their own (schema 2): each record names the pack that flew (``records.pack``), a pack
moved into another airframe is a swap (``installs``, written in the same transaction as the record that first
shows it, or by :meth:`Ledger.install`), and the airframe's arms, bearings and exposure stay with the airframe
while the battery's fade goes with the pack. A pack's fade is Xu et al.'s curve of the sum of its linearised
degradation (:func:`uavplan.aging.capacity_fade`): every flight's f_d (``records.battery_degradation``) plus the
calendar aging at rest between consecutive records from the recorded times, at the rest state of charge and
temperature the record names (``rest_soc``: null for the post-flight SoC; ``rest_temperature_c``). A pack whose
battery model is BLAST-Lite (``blast:<model>``) keeps that model's state in each record (``pack_state``, JSON),
advanced from the previous record's over the rest, the charge at 1C and the flight: its fade is the state, not
a sum. An airframe's ``battery`` damage is the fade of the pack it flies now over the end-of-life fade.
A version-1 ledger is migrated in one transaction on first write: each airframe's pack becomes
``<serial>/battery`` with Xu's LMO coefficients (what its records were computed with), its records' f_d their
battery damage times LMO's f_d at end of life.
"""

from __future__ import annotations

import csv
import datetime as dt
import json
import os
import sqlite3
import time
import urllib.parse
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavplan.aging import (
    COMPONENTS,
    AgingParameters,
    Damage,
    battery_end_of_life,
    calendar_degradation,
    capacity_fade,
)
from uavplan.io.atomic import atomic_write

from .errors import LedgerError

SCHEMA_VERSION = 2
CHARGE_C_RATE = 1.0
"""Charge rate (1/h) of a pack before each flight, in the BLAST-Lite segments."""
LEDGER_FILE = "ledger.sqlite3"
STATE_ENV = "UAVPLAN_STATE_DIR"
BUSY_TIMEOUT_S = 60.0
SOURCES = ("plan", "flight")

_SCHEMA = f"""
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS airframes (
    serial TEXT PRIMARY KEY, airframe TEXT NOT NULL, first_recorded_utc TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS records (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id TEXT NOT NULL, serial TEXT NOT NULL REFERENCES airframes(serial),
    source TEXT NOT NULL CHECK (source IN ('plan', 'flight')), recorded_utc TEXT NOT NULL,
    site TEXT NOT NULL, vehicle TEXT NOT NULL, mission_hash TEXT NOT NULL,
    flight_time_s REAL NOT NULL, arm_cycles REAL NOT NULL, electrical_energy_j REAL NOT NULL,
    depth_of_discharge REAL NOT NULL, f5 REAL NOT NULL,
    {", ".join(f"{c} REAL NOT NULL" for c in COMPONENTS)},
    pack TEXT, battery_degradation REAL NOT NULL DEFAULT 0, start_soc REAL NOT NULL DEFAULT 1,
    rest_soc REAL, rest_temperature_c REAL NOT NULL DEFAULT 25, temperature_c REAL NOT NULL DEFAULT 25,
    pack_state TEXT,
    UNIQUE (run_id, serial));
CREATE TABLE IF NOT EXISTS packs (
    serial TEXT PRIMARY KEY, chemistry TEXT NOT NULL, battery_model TEXT NOT NULL, first_recorded_utc TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS installs (
    seq INTEGER PRIMARY KEY AUTOINCREMENT, pack TEXT NOT NULL REFERENCES packs(serial),
    airframe TEXT NOT NULL REFERENCES airframes(serial), recorded_utc TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS replacements (
    seq INTEGER PRIMARY KEY AUTOINCREMENT, serial TEXT NOT NULL REFERENCES airframes(serial),
    component TEXT NOT NULL, recorded_utc TEXT NOT NULL, damage_before REAL NOT NULL,
    record_seq INTEGER NOT NULL);
"""


@dataclass(frozen=True)
class Record:
    """One vehicle's mission as it goes into the ledger."""

    run_id: str
    serial: str
    airframe: str
    source: str
    site: str
    vehicle: str
    mission_hash: str
    damage: Damage
    flight_time_s: float
    arm_cycles: float
    electrical_energy_j: float
    depth_of_discharge: float
    f5: float
    pack: str = ""
    """Serial of the battery pack that flew; "": the pack installed in the airframe, else '<serial>/battery'."""
    chemistry: str = "nmc"
    """Chemistry of a pack the ledger does not know yet (``uavplan.aging.CHEMISTRIES``)."""
    battery_model: str = "xu"
    """Battery model of a pack the ledger does not know yet: 'xu' or 'blast:<BLAST-Lite model>'."""
    battery_degradation: float = 0.0
    """Xu's linearised degradation f_d of this flight (:attr:`uavplan.aging.AgingAssessment.battery_degradation`)."""
    start_soc: float = 1.0
    """State of charge at take-off (the pack is charged to it before the flight), fraction."""
    rest_soc: float | None = None
    """State of charge the pack rests at after this flight, fraction; None: its post-flight SoC."""
    rest_temperature_c: float = 25.0
    """Temperature the pack rests at after this flight, degC."""
    temperature_c: float = 25.0
    """Air temperature of the flight, degC (the BLAST-Lite segment's)."""

    @classmethod
    def from_assessment(cls, assessment: Any, **kw: Any) -> Record:
        """From a :class:`uavplan.aging.AgingAssessment` (or its ``to_dict()``)."""
        a = assessment if isinstance(assessment, dict) else assessment.to_dict()
        return cls(damage=Damage.from_dict(a["damage"]), flight_time_s=float(a["flight_time_s"]),
                   arm_cycles=float(max(a["arm_cycles"])), electrical_energy_j=float(a["electrical_energy_j"]),
                   depth_of_discharge=float(a["depth_of_discharge"]), f5=float(a["f5"]),
                   battery_degradation=float(a.get("battery_degradation", 0.0)), **kw)


@dataclass(frozen=True)
class PackState:
    """What a battery pack has accumulated, as of ``at``: Xu's degradation (flights and rest), its capacity fade
    and state of health, or a BLAST-Lite model's."""

    serial: str
    chemistry: str
    battery_model: str
    airframe: str
    """The airframe it was last installed in ("" if never)."""
    missions: int
    flight_degradation: float
    """Sum of the flights' f_d."""
    rest_degradation: float
    """Calendar f_d at rest between its records and from the last one to ``at``."""
    capacity_fade: float
    """Fraction of the rated capacity lost: Xu's L(f_d) of the sum, or the BLAST-Lite state's."""
    equivalent_full_cycles: float
    at: str
    """UTC time (ISO 8601) the state is for."""
    blast_state: dict[str, Any] | None = None

    @property
    def degradation(self) -> float:
        return self.flight_degradation + self.rest_degradation

    @property
    def state_of_health(self) -> float:
        """Capacity left, fraction of rated."""
        return 1.0 - self.capacity_fade

    def to_dict(self) -> dict[str, Any]:
        return {"serial": self.serial, "chemistry": self.chemistry, "battery_model": self.battery_model,
                "airframe": self.airframe, "missions": self.missions, "flight_degradation": self.flight_degradation,
                "rest_degradation": self.rest_degradation, "capacity_fade_pct": 100 * self.capacity_fade,
                "state_of_health_pct": 100 * self.state_of_health,
                "equivalent_full_cycles": self.equivalent_full_cycles, "at": self.at}


@dataclass(frozen=True)
class AirframeState:
    """What an airframe has accumulated: damage per component (since its last replacement), totals."""

    serial: str
    airframe: str
    damage: Damage
    missions: int
    flight_time_s: float
    arm_cycles: float
    equivalent_full_cycles: float
    """Sum of the missions' depths of discharge: battery cycles as full-cycle equivalents."""
    per_mission: Damage = field(default_factory=Damage)
    """Mean damage per mission of each component since its replacement (for the remaining-life estimate)."""
    pack: PackState | None = None
    """The pack it flies now (its ``battery`` damage is that pack's fade over the end-of-life fade)."""

    @property
    def state_of_health(self) -> float:
        """1 - the worst arm, bearing or exposure damage: the airframe's life left, fraction."""
        d = self.damage
        return 1.0 - max(*d.arm, *d.bearing, d.exposure)

    def remaining_missions(self, limit: float = 1.0) -> dict[str, float]:
        """Missions like the average so far until each component reaches ``limit`` (inf if it does not age)."""
        d, r = self.damage.to_dict(), self.per_mission.to_dict()
        return {k: (max(limit - d[k], 0.0) / r[k] if r[k] > 0 else float("inf")) for k in d}

    def to_dict(self) -> dict[str, Any]:
        return {"serial": self.serial, "airframe": self.airframe, "damage": self.damage.to_dict(),
                "missions": self.missions, "flight_time_s": self.flight_time_s, "arm_cycles": self.arm_cycles,
                "equivalent_full_cycles": self.equivalent_full_cycles,
                "state_of_health_pct": 100 * self.state_of_health,
                "pack": None if self.pack is None else self.pack.to_dict()}


def state_dir(arg: str | os.PathLike[str] | None = None) -> Path:
    """--state DIR, else $UAVPLAN_STATE_DIR, else the user's data directory."""
    if arg:
        return Path(arg)
    if os.environ.get(STATE_ENV):
        return Path(os.environ[STATE_ENV])
    import platformdirs

    return Path(platformdirs.user_data_dir("uavplan", appauthor=False))


def _now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="microseconds")


def _utc(at: dt.datetime | str | None) -> str:
    """ISO 8601 UTC text of ``at`` (None: now); a time without zone is refused."""
    if at is None:
        return _now()
    t = dt.datetime.fromisoformat(at) if isinstance(at, str) else at
    if t.tzinfo is None:
        raise LedgerError(f"ledger time {t.isoformat()} has no time zone: give one (e.g. +00:00)")
    return t.astimezone(dt.UTC).isoformat(timespec="microseconds")


def _seconds(a: str, b: str) -> float:
    """b - a, s."""
    return (dt.datetime.fromisoformat(b) - dt.datetime.fromisoformat(a)).total_seconds()


def _rest_soc(rec: Sequence[Any]) -> float:
    """The SoC a pack rests at after a record (start_soc, dod at 4, 2; rest_soc at 5: None for post-flight)."""
    return float(rec[5]) if rec[5] is not None else max(float(rec[4]) - float(rec[2]), 0.0)


def pack_parameters(chemistry: str) -> AgingParameters:
    """Battery coefficients of a pack of ``chemistry`` (the ledger's rest and fade figures)."""
    return AgingParameters.for_chemistry(chemistry)


_V1_COLUMNS = ("pack TEXT", "battery_degradation REAL NOT NULL DEFAULT 0", "start_soc REAL NOT NULL DEFAULT 1",
               "rest_soc REAL", "rest_temperature_c REAL NOT NULL DEFAULT 25",
               "temperature_c REAL NOT NULL DEFAULT 25", "pack_state TEXT")


def _migrate_v1(conn: sqlite3.Connection) -> None:
    """Schema 1 -> 2 inside the caller's transaction: the new record columns, a pack '<serial>/battery' per
    airframe with Xu's LMO coefficients (what version 1 computed with), its records' f_d from their battery
    damage, the pack installed when the airframe was first recorded."""
    have = {r[1] for r in conn.execute("PRAGMA table_info(records)")}
    for col in _V1_COLUMNS:
        if col.split()[0] not in have:
            conn.execute(f"ALTER TABLE records ADD COLUMN {col}")
    f_eol = battery_end_of_life(AgingParameters.for_chemistry("lmo"))
    for serial, first in conn.execute("SELECT serial, first_recorded_utc FROM airframes").fetchall():
        pack = f"{serial}/battery"
        conn.execute("INSERT OR IGNORE INTO packs VALUES (?, 'lmo', 'xu', ?)", (pack, first))
        conn.execute("INSERT INTO installs (pack, airframe, recorded_utc) VALUES (?, ?, ?)", (pack, serial, first))
        conn.execute("UPDATE records SET pack = ?, battery_degradation = battery * ? WHERE serial = ?",
                     (pack, f_eol, serial))
    conn.execute("UPDATE meta SET value = ? WHERE key = 'schema_version'", (str(SCHEMA_VERSION),))


def _wal(conn: sqlite3.Connection) -> None:
    """Switch ``conn`` to write-ahead logging. SQLite may answer "database is locked" at once, without waiting
    for its busy timeout, while another process is creating the same ledger: retry until BUSY_TIMEOUT_S."""
    deadline = time.monotonic() + BUSY_TIMEOUT_S
    while True:
        try:
            conn.execute("PRAGMA journal_mode=WAL")
            return
        except sqlite3.OperationalError as exc:
            if "locked" not in str(exc) or time.monotonic() >= deadline:
                raise
            time.sleep(0.01)


class Ledger:
    """The ledger file in ``directory``. ``create=False`` opens an existing ledger only (reads then see an empty
    ledger when there is none, without creating anything)."""

    def __init__(self, directory: str | os.PathLike[str], *, create: bool = True) -> None:
        self.directory = Path(directory)
        self.path = self.directory / LEDGER_FILE
        self._conn: sqlite3.Connection | None = None
        if not self.path.exists() and not create:
            return
        try:
            if not create:
                self._open_read_only()
                return
            self.directory.mkdir(parents=True, exist_ok=True)
            conn = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None)
            _wal(conn)
            conn.execute("PRAGMA synchronous=FULL")
            conn.execute("PRAGMA foreign_keys=ON")
            self._conn = conn
            with self._transaction():
                for stmt in filter(str.strip, _SCHEMA.split(";")):
                    conn.execute(stmt)
                row = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
                if row is None:
                    conn.execute("INSERT INTO meta VALUES ('schema_version', ?)", (str(SCHEMA_VERSION),))
                elif int(row[0]) == 1:
                    _migrate_v1(conn)
                elif int(row[0]) != SCHEMA_VERSION:
                    raise LedgerError(f"ledger {self.path}: schema version {row[0]}, this uavplan reads "
                                      f"{SCHEMA_VERSION}")
        except sqlite3.DatabaseError as exc:
            self.close()
            raise LedgerError(f"ledger {self.path}: cannot be opened as an SQLite ledger ({exc})") from None
        except OSError as exc:
            self.close()
            raise LedgerError(f"ledger {self.path}: {exc.strerror or exc}") from None

    def _open_read_only(self) -> None:
        """Open for reading only (``mode=ro``: no table created, no write transaction, nothing written, so a
        ledger that may be read but not written can be read). A ledger without tables reads as empty. Where
        SQLite cannot keep its shared-memory file beside a WAL ledger (a read-only folder), it is read as an
        unchanging file."""
        uri = "file:" + urllib.parse.quote(str(self.path.absolute())) + "?mode=ro"
        for suffix in ("", "&immutable=1"):
            conn = sqlite3.connect(uri + suffix, uri=True, timeout=BUSY_TIMEOUT_S, isolation_level=None)
            try:
                tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            except sqlite3.OperationalError:
                conn.close()
                if suffix or os.access(self.directory, os.W_OK):
                    raise
                continue
            break
        if not {"meta", "airframes", "records", "replacements"} <= tables:
            conn.close()
            return
        row = conn.execute("SELECT value FROM meta WHERE key = 'schema_version'").fetchone()
        if row is not None and int(row[0]) == 1:
            conn.close()
            self._open_migrated_copy()
            return
        if row is not None and int(row[0]) != SCHEMA_VERSION:
            conn.close()
            raise LedgerError(f"ledger {self.path}: schema version {row[0]}, this uavplan reads {SCHEMA_VERSION}")
        self._conn = conn

    def _open_migrated_copy(self) -> None:
        """A version-1 ledger opened for reading: read a migrated copy in memory (the file is left as it is; the
        next write migrates it)."""
        src = sqlite3.connect("file:" + urllib.parse.quote(str(self.path.absolute())) + "?mode=ro", uri=True,
                              timeout=BUSY_TIMEOUT_S)
        mem = sqlite3.connect(":memory:", isolation_level=None)
        src.backup(mem)
        src.close()
        mem.execute("BEGIN")
        for stmt in filter(str.strip, _SCHEMA.split(";")):
            if "CREATE TABLE IF NOT EXISTS records" not in stmt:
                mem.execute(stmt)
        _migrate_v1(mem)
        mem.execute("COMMIT")
        self._conn = mem

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def __enter__(self) -> Ledger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        conn = self._conn
        assert conn is not None
        try:
            conn.execute("BEGIN IMMEDIATE")
        except sqlite3.OperationalError as exc:
            raise LedgerError(f"ledger {self.path}: busy for more than {BUSY_TIMEOUT_S:g} s ({exc})") from None
        try:
            yield conn
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        conn.execute("COMMIT")

    # ---- writing ---------------------------------------------------------------------------------------------
    def commit(self, records: Sequence[Record], *, at: dt.datetime | str | None = None) -> dict[str, AirframeState]:
        """Record one mission (all its vehicles) atomically, at ``at`` (default now; the end of the flights);
        returns each serial's state after it. Records of a (run id, serial) already present change nothing,
        except that a flight record replaces a planned one. A record whose pack is not the one installed in its
        airframe records that swap in the same transaction."""
        for r in records:
            if r.source not in SOURCES:
                raise LedgerError(f"record source must be one of {SOURCES}, got {r.source!r}")
        if self._conn is None:
            raise LedgerError(f"ledger {self.path}: opened read-only and does not exist")
        packs = [r.pack for r in records if r.pack]
        if len(packs) != len(set(packs)):
            raise LedgerError(f"one mission flies pack {max(packs, key=packs.count)!r} in two airframes")
        cols = ("run_id", "serial", "source", "recorded_utc", "site", "vehicle", "mission_hash", "flight_time_s",
                "arm_cycles", "electrical_energy_j", "depth_of_discharge", "f5", *COMPONENTS, "pack",
                "battery_degradation", "start_soc", "rest_soc", "rest_temperature_c", "temperature_c", "pack_state")
        update = ", ".join(f"{c} = excluded.{c}" for c in cols[2:])
        sql = (f"INSERT INTO records ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))}) "
               f"ON CONFLICT (run_id, serial) DO UPDATE SET {update} "
               f"WHERE excluded.source = 'flight' AND records.source = 'plan'")
        now = _utc(at)
        with self._transaction() as conn:
            for r in records:
                conn.execute("INSERT OR IGNORE INTO airframes VALUES (?, ?, ?)", (r.serial, r.airframe, now))
                pack = r.pack or self._installed(conn, r.serial) or f"{r.serial}/battery"
                conn.execute("INSERT OR IGNORE INTO packs VALUES (?, ?, ?, ?)", (pack, r.chemistry, r.battery_model,
                                                                               now))
                if self._installed(conn, r.serial) != pack or self._where(conn, pack) != r.serial:
                    conn.execute("INSERT INTO installs (pack, airframe, recorded_utc) VALUES (?, ?, ?)",
                                 (pack, r.serial, now))
                model = conn.execute("SELECT battery_model FROM packs WHERE serial = ?", (pack,)).fetchone()[0]
                state = None
                if model != "xu":
                    state = json.dumps(self._blast_after(conn, pack, r, now))
                d = r.damage.to_dict()
                conn.execute(sql, (r.run_id, r.serial, r.source, now, r.site, r.vehicle, r.mission_hash,
                                   r.flight_time_s, r.arm_cycles, r.electrical_energy_j, r.depth_of_discharge, r.f5,
                                   *(d[c] for c in COMPONENTS), pack, r.battery_degradation, r.start_soc,
                                   r.rest_soc, r.rest_temperature_c, r.temperature_c, state))
            return {s: self._state(conn, s, at=now) for s in dict.fromkeys(r.serial for r in records)}

    def install(self, pack: str, airframe: str, *, at: dt.datetime | str | None = None, chemistry: str = "nmc",
                battery_model: str = "xu", airframe_type: str = "table1") -> PackState:
        """Record that ``pack`` now flies in ``airframe`` (a swap, or a new pack: then of ``chemistry`` and
        ``battery_model``); returns the pack's state."""
        if self._conn is None:
            raise LedgerError(f"ledger {self.path}: opened read-only and does not exist")
        if battery_model != "xu" and not battery_model.startswith("blast:"):
            raise LedgerError(f"battery model must be 'xu' or 'blast:<BLAST-Lite model>', got {battery_model!r}")
        pack_parameters(chemistry)
        now = _utc(at)
        with self._transaction() as conn:
            conn.execute("INSERT OR IGNORE INTO airframes VALUES (?, ?, ?)", (airframe, airframe_type, now))
            conn.execute("INSERT OR IGNORE INTO packs VALUES (?, ?, ?, ?)", (pack, chemistry, battery_model, now))
            conn.execute("INSERT INTO installs (pack, airframe, recorded_utc) VALUES (?, ?, ?)", (pack, airframe, now))
            return self._pack_state(conn, pack, now)

    def replace_part(self, serial: str, component: str) -> AirframeState:
        """Record that ``component`` of ``serial`` was replaced: its damage restarts from zero. Replacing the
        ``battery`` installs a new pack ('<serial>/battery-N')."""
        if component not in COMPONENTS:
            raise LedgerError(f"component must be one of {', '.join(COMPONENTS)}, got {component!r}")
        if self._conn is None or serial not in self.serials():
            raise LedgerError(f"no airframe {serial!r} in ledger {self.path} (known: "
                              f"{', '.join(self.serials()) or 'none'})")
        with self._transaction() as conn:
            before = self._state(conn, serial)
            now = _now()
            last = conn.execute("SELECT COALESCE(MAX(seq), 0) FROM records").fetchone()[0]
            conn.execute("INSERT INTO replacements (serial, component, recorded_utc, damage_before, record_seq) "
                         "VALUES (?, ?, ?, ?, ?)", (serial, component, now, before.damage.to_dict()[component],
                                                    last))
            if component == "battery":
                n = conn.execute("SELECT COUNT(*) FROM replacements WHERE serial = ? AND component = 'battery'",
                                 (serial,)).fetchone()[0]
                old = before.pack
                chem, model = (old.chemistry, old.battery_model) if old is not None else ("nmc", "xu")
                conn.execute("INSERT OR IGNORE INTO packs VALUES (?, ?, ?, ?)", (f"{serial}/battery-{n}", chem,
                                                                               model, now))
                conn.execute("INSERT INTO installs (pack, airframe, recorded_utc) VALUES (?, ?, ?)",
                             (f"{serial}/battery-{n}", serial, now))
            return self._state(conn, serial)

    # ---- reading ---------------------------------------------------------------------------------------------
    def serials(self) -> list[str]:
        if self._conn is None:
            return []
        return [r[0] for r in self._conn.execute("SELECT serial FROM airframes ORDER BY serial")]

    def packs(self) -> list[str]:
        if self._conn is None:
            return []
        return [r[0] for r in self._conn.execute("SELECT serial FROM packs ORDER BY serial")]

    def state(self, serial: str, airframe: str = "", *, at: dt.datetime | str | None = None) -> AirframeState:
        """The accumulated state of ``serial`` as of ``at`` (default now; zero for an airframe never recorded)."""
        if self._conn is None:
            return AirframeState(serial, airframe, Damage(), 0, 0.0, 0.0, 0.0)
        return self._state(self._conn, serial, airframe, at=_utc(at))

    def pack_state(self, serial: str, *, at: dt.datetime | str | None = None) -> PackState:
        """The fade of pack ``serial`` as of ``at`` (default now)."""
        if self._conn is None or serial not in self.packs():
            raise LedgerError(f"no pack {serial!r} in ledger {self.path} (known: {', '.join(self.packs()) or 'none'})")
        return self._pack_state(self._conn, serial, _utc(at))

    def installed(self, airframe: str) -> str | None:
        """The pack installed in ``airframe`` now (None if none is recorded)."""
        return None if self._conn is None else self._installed(self._conn, airframe)

    def installs(self) -> list[dict[str, Any]]:
        """Every recorded installation (swap) of a pack into an airframe, oldest first."""
        if self._conn is None:
            return []
        cur = self._conn.execute("SELECT seq, pack, airframe, recorded_utc FROM installs ORDER BY seq")
        return [dict(zip(("seq", "pack", "airframe", "recorded_utc"), r, strict=True)) for r in cur.fetchall()]

    @staticmethod
    def _installed(conn: sqlite3.Connection, airframe: str) -> str | None:
        """The pack most recently installed in ``airframe`` and not moved elsewhere since."""
        row = conn.execute("SELECT pack, seq FROM installs WHERE airframe = ? ORDER BY seq DESC LIMIT 1",
                           (airframe,)).fetchone()
        if row is None:
            return None
        moved = conn.execute("SELECT 1 FROM installs WHERE pack = ? AND seq > ?", (row[0], row[1])).fetchone()
        return None if moved is not None else str(row[0])  # its pack was moved on: the airframe has none now

    @staticmethod
    def _where(conn: sqlite3.Connection, pack: str) -> str | None:
        row = conn.execute("SELECT airframe FROM installs WHERE pack = ? ORDER BY seq DESC LIMIT 1",
                           (pack,)).fetchone()
        return None if row is None else str(row[0])

    def _pack_records(self, conn: sqlite3.Connection, pack: str) -> list[sqlite3.Row]:
        conn_rows = conn.execute("SELECT recorded_utc, flight_time_s, depth_of_discharge, battery_degradation, "
                                 "start_soc, rest_soc, rest_temperature_c, pack_state FROM records WHERE pack = ? "
                                 "ORDER BY seq", (pack,)).fetchall()
        return conn_rows

    def _pack_state(self, conn: sqlite3.Connection, pack: str, at: str) -> PackState:
        """Xu: L(sum of the flights' f_d + calendar f_d at rest between records and since the last one); BLAST-Lite:
        the last record's state advanced over the rest since."""
        chem, model = conn.execute("SELECT chemistry, battery_model FROM packs WHERE serial = ?", (pack,)).fetchone()
        p = pack_parameters(chem)
        recs = self._pack_records(conn, pack)
        flight = sum(r[3] for r in recs)
        rest = 0.0
        for prev, nxt in zip(recs, [*recs[1:], None][:len(recs)], strict=True):
            end = at if nxt is None else nxt[0]
            idle = _seconds(prev[0], end) - (0.0 if nxt is None else nxt[1])
            if idle > 0:
                rest += float(calendar_degradation(idle, _rest_soc(prev), prev[6], p))
        fade = float(capacity_fade(flight + rest, p))
        blast = None
        if model != "xu" and recs:
            from uavplan.blast import BlastPack

            last = recs[-1]
            bp = BlastPack.from_state(json.loads(last[7]))
            idle = _seconds(last[0], at)
            if idle > 1.0:
                bp.advance([0.0, idle], [_rest_soc(last)] * 2, last[6])
            blast, fade = bp.state(), bp.fade
        return PackState(serial=pack, chemistry=chem, battery_model=model, airframe=self._where(conn, pack) or "",
                         missions=len(recs), flight_degradation=flight, rest_degradation=rest, capacity_fade=fade,
                         equivalent_full_cycles=sum(r[2] for r in recs), at=at, blast_state=blast)

    def _blast_after(self, conn: sqlite3.Connection, pack: str, r: Record, now: str) -> dict[str, Any]:
        """The BLAST-Lite state of ``pack`` after record ``r`` at ``now``: from the previous record's state, the
        rest at its rest SoC, the charge to r's start SoC at CHARGE_C_RATE, then the flight (SoC falling
        linearly by its depth of discharge) at the flight's temperature."""
        from uavplan.blast import BlastPack

        model = conn.execute("SELECT battery_model FROM packs WHERE serial = ?", (pack,)).fetchone()[0]
        recs = self._pack_records(conn, pack)
        tf, s0 = max(r.flight_time_s, 1.0), r.start_soc
        end = s0 - r.depth_of_discharge
        if not recs:
            return BlastPack.new(model).advance([0.0, tf], [s0, end], r.temperature_c).state()
        prev = recs[-1]
        bp = BlastPack.from_state(json.loads(prev[7]))
        low = _rest_soc(prev)
        charge = max(s0 - low, 0.0) / CHARGE_C_RATE * 3600.0
        idle = _seconds(prev[0], now) - tf - charge
        if idle > 1.0:
            bp.advance([0.0, idle], [low, low], prev[6])
        if charge > 1.0:
            bp.advance([0.0, charge], [low, s0], r.rest_temperature_c)
        return bp.advance([0.0, tf], [s0, end], r.temperature_c).state()

    def _state(self, conn: sqlite3.Connection, serial: str, airframe: str = "", at: str | None = None
               ) -> AirframeState:
        row = conn.execute("SELECT airframe FROM airframes WHERE serial = ?", (serial,)).fetchone()
        if row is None:
            return AirframeState(serial, airframe, Damage(), 0, 0.0, 0.0, 0.0)
        at = at or _now()
        since = dict.fromkeys(COMPONENTS, 0)  # a component counts the records after its last replacement
        for comp, seq in conn.execute("SELECT component, MAX(record_seq) FROM replacements WHERE serial = ? "
                                      "GROUP BY component", (serial,)):
            since[comp] = seq
        recs = conn.execute(f"SELECT seq, flight_time_s, arm_cycles, depth_of_discharge, "
                            f"{', '.join(COMPONENTS)} FROM records WHERE serial = ? ORDER BY seq", (serial,)).fetchall()
        totals, counts = dict.fromkeys(COMPONENTS, 0.0), dict.fromkeys(COMPONENTS, 0)
        for rec in recs:
            for k, c in enumerate(COMPONENTS):
                if rec[0] > since[c]:
                    totals[c] += rec[4 + k]
                    counts[c] += 1
        per = {c: totals[c] / counts[c] if counts[c] else 0.0 for c in COMPONENTS}
        installed = self._installed(conn, serial)
        pack = self._pack_state(conn, installed, at) if installed is not None else None
        if pack is not None:  # the battery's fade goes with the pack the airframe flies now
            chem = pack_parameters(pack.chemistry)
            totals["battery"] = pack.capacity_fade / (1.0 - chem.battery_end_of_life_capacity)
        return AirframeState(serial=serial, airframe=row[0], damage=Damage.from_dict(totals), missions=len(recs),
                             flight_time_s=sum(r[1] for r in recs), arm_cycles=sum(r[2] for r in recs),
                             equivalent_full_cycles=sum(r[3] for r in recs), per_mission=Damage.from_dict(per),
                             pack=pack)

    def history(self, serial: str | None = None) -> list[dict[str, Any]]:
        """Every record (of ``serial``, or all), oldest first."""
        if self._conn is None:
            return []
        cur = self._conn.execute("SELECT r.*, a.airframe FROM records r JOIN airframes a USING (serial)"
                                 + (" WHERE serial = ?" if serial else "") + " ORDER BY seq",
                                 (serial,) if serial else ())
        names = [d[0] for d in cur.description]
        return [dict(zip(names, row, strict=True)) for row in cur.fetchall()]

    def integrity_ok(self) -> bool:
        if self._conn is None:
            return True
        return self._conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"


def export_csv(rows: Iterable[dict[str, Any]], path: Path) -> int:
    """Write records as CSV (temporary file, then rename); returns the number of rows."""
    rows = list(rows)
    cols = ["seq", "recorded_utc", "serial", "airframe", "run_id", "source", "site", "vehicle", "mission_hash",
            "flight_time_s", "arm_cycles", "electrical_energy_j", "depth_of_discharge", "f5", *COMPONENTS, "pack",
            "battery_degradation", "start_soc", "rest_soc", "rest_temperature_c", "temperature_c"]
    with atomic_write(path, newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    return len(rows)
