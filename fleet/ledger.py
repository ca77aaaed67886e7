"""The aging ledger: accumulated damage per airframe (serial) across missions, in one SQLite file.

Where it lives: ``--state DIR``, else ``$UAVPLAN_STATE_DIR``, else the user's data directory
(``platformdirs.user_data_dir("uavplan")``, e.g. ``~/.local/share/uavplan``); the file is ``ledger.sqlite3``.
Planning only reads it (and does not create it); ``plan --commit`` and ``replay --commit`` write it.

One row per (run id, serial) in ``records``: the mission's damage per component, flight time, cycles and energy.
A mission (every vehicle of one run) is recorded in one transaction (``BEGIN IMMEDIATE``, WAL journal,
``synchronous=FULL``), so a process killed at any point leaves the ledger before or after the whole mission. A
run recorded twice counts once; a flown record (``source = 'flight'``, from a flight log) replaces the planned one
of the same run and is never replaced by it. Replacing a part (``replacements``) restarts that component's sum.
The state of an airframe is computed from its records, never stored beside them, so it cannot drift from them.
"""

from __future__ import annotations

import csv
import datetime as dt
import os
import sqlite3
import time
import urllib.parse
from collections.abc import Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavplan.aging import COMPONENTS, Damage
from uavplan.io.atomic import atomic_write

from .errors import LedgerError

SCHEMA_VERSION = 1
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
    UNIQUE (run_id, serial));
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

    @classmethod
    def from_assessment(cls, assessment: Any, **kw: Any) -> Record:
        """From a :class:`uavplan.aging.AgingAssessment` (or its ``to_dict()``)."""
        a = assessment if isinstance(assessment, dict) else assessment.to_dict()
        return cls(damage=Damage.from_dict(a["damage"]), flight_time_s=float(a["flight_time_s"]),
                   arm_cycles=float(max(a["arm_cycles"])), electrical_energy_j=float(a["electrical_energy_j"]),
                   depth_of_discharge=float(a["depth_of_discharge"]), f5=float(a["f5"]), **kw)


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

    def remaining_missions(self, limit: float = 1.0) -> dict[str, float]:
        """Missions like the average so far until each component reaches ``limit`` (inf if it does not age)."""
        d, r = self.damage.to_dict(), self.per_mission.to_dict()
        return {k: (max(limit - d[k], 0.0) / r[k] if r[k] > 0 else float("inf")) for k in d}

    def to_dict(self) -> dict[str, Any]:
        return {"serial": self.serial, "airframe": self.airframe, "damage": self.damage.to_dict(),
                "missions": self.missions, "flight_time_s": self.flight_time_s, "arm_cycles": self.arm_cycles,
                "equivalent_full_cycles": self.equivalent_full_cycles}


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
        if row is not None and int(row[0]) != SCHEMA_VERSION:
            conn.close()
            raise LedgerError(f"ledger {self.path}: schema version {row[0]}, this uavplan reads {SCHEMA_VERSION}")
        self._conn = conn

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
    def commit(self, records: Sequence[Record]) -> dict[str, AirframeState]:
        """Record one mission (all its vehicles) atomically; returns each serial's state after it. Records of a
        (run id, serial) already present change nothing, except that a flight record replaces a planned one."""
        for r in records:
            if r.source not in SOURCES:
                raise LedgerError(f"record source must be one of {SOURCES}, got {r.source!r}")
        if self._conn is None:
            raise LedgerError(f"ledger {self.path}: opened read-only and does not exist")
        cols = ("run_id", "serial", "source", "recorded_utc", "site", "vehicle", "mission_hash", "flight_time_s",
                "arm_cycles", "electrical_energy_j", "depth_of_discharge", "f5", *COMPONENTS)
        update = ", ".join(f"{c} = excluded.{c}" for c in cols[2:])
        sql = (f"INSERT INTO records ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))}) "
               f"ON CONFLICT (run_id, serial) DO UPDATE SET {update} "
               f"WHERE excluded.source = 'flight' AND records.source = 'plan'")
        now = _now()
        with self._transaction() as conn:
            for r in records:
                conn.execute("INSERT OR IGNORE INTO airframes VALUES (?, ?, ?)", (r.serial, r.airframe, now))
                d = r.damage.to_dict()
                conn.execute(sql, (r.run_id, r.serial, r.source, now, r.site, r.vehicle, r.mission_hash,
                                   r.flight_time_s, r.arm_cycles, r.electrical_energy_j, r.depth_of_discharge, r.f5,
                                   *(d[c] for c in COMPONENTS)))
            return {s: self._state(conn, s) for s in dict.fromkeys(r.serial for r in records)}

    def replace_part(self, serial: str, component: str) -> AirframeState:
        """Record that ``component`` of ``serial`` was replaced: its damage restarts from zero."""
        if component not in COMPONENTS:
            raise LedgerError(f"component must be one of {', '.join(COMPONENTS)}, got {component!r}")
        if self._conn is None or serial not in self.serials():
            raise LedgerError(f"no airframe {serial!r} in ledger {self.path} (known: "
                              f"{', '.join(self.serials()) or 'none'})")
        with self._transaction() as conn:
            before = self._state(conn, serial)
            last = conn.execute("SELECT COALESCE(MAX(seq), 0) FROM records").fetchone()[0]
            conn.execute("INSERT INTO replacements (serial, component, recorded_utc, damage_before, record_seq) "
                         "VALUES (?, ?, ?, ?, ?)", (serial, component, _now(), before.damage.to_dict()[component],
                                                    last))
            return self._state(conn, serial)

    # ---- reading ---------------------------------------------------------------------------------------------
    def serials(self) -> list[str]:
        if self._conn is None:
            return []
        return [r[0] for r in self._conn.execute("SELECT serial FROM airframes ORDER BY serial")]

    def state(self, serial: str, airframe: str = "") -> AirframeState:
        """The accumulated state of ``serial`` (zero for an airframe never recorded)."""
        if self._conn is None:
            return AirframeState(serial, airframe, Damage(), 0, 0.0, 0.0, 0.0)
        return self._state(self._conn, serial, airframe)

    def _state(self, conn: sqlite3.Connection, serial: str, airframe: str = "") -> AirframeState:
        row = conn.execute("SELECT airframe FROM airframes WHERE serial = ?", (serial,)).fetchone()
        if row is None:
            return AirframeState(serial, airframe, Damage(), 0, 0.0, 0.0, 0.0)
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
        return AirframeState(serial=serial, airframe=row[0], damage=Damage.from_dict(totals), missions=len(recs),
                             flight_time_s=sum(r[1] for r in recs), arm_cycles=sum(r[2] for r in recs),
                             equivalent_full_cycles=sum(r[3] for r in recs), per_mission=Damage.from_dict(per))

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
            "flight_time_s", "arm_cycles", "electrical_energy_j", "depth_of_discharge", "f5", *COMPONENTS]
    with atomic_write(path, newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)
    return len(rows)
