"""``uavplan-fleet aging``: damage per component, remaining life and history from the aging ledger."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from uavplan.aging import GROUPS, Damage

from ..errors import LedgerError
from ..ledger import AirframeState, Ledger, export_csv, state_dir
from .common import EXIT_OK, STATE_HELP, Parser


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    age = sub.add_parser("aging", help="show the aging ledger: damage per component, remaining life, history",
                         description="Accumulated damage per airframe (serial) from the aging ledger, remaining "
                                     "life estimates and, for one airframe, its history of missions.")
    age.add_argument("serial", nargs="?", default=None, help="one airframe's serial (default: every airframe)")
    age.add_argument("--state", default=None, metavar="DIR", help=STATE_HELP)
    age.add_argument("--export", default=None, metavar="FILE.csv", help="write every record (or the airframe's) "
                                                                        "as CSV")
    age.add_argument("--replace", default=None, metavar="COMPONENT",
                     help="record that a part (arm1..4, bearing1..4, battery, exposure) was replaced: its damage "
                          "restarts from zero")
    age.add_argument("--json", action="store_true", help="print the state as JSON")
    age.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    return aging_command(args.serial, state=args.state, export=args.export, replace=args.replace, as_json=args.json)


def _pct(x: float) -> str:
    return f"{100 * x:.3g} %"


def _missions(x: float) -> str:
    return "-" if not math.isfinite(x) else f"{x:.3g}"


def _group(state: AirframeState, group: str) -> tuple[str, float]:
    d = state.damage.to_dict()
    keys = [k for k in d if k.startswith(group)]
    k = max(keys, key=d.__getitem__)
    return k, d[k]


def aging_command(serial: str | None, *, state: str | None = None, export: str | None = None,
                  replace: str | None = None, as_json: bool = False) -> int:
    from rich.console import Console
    from rich.table import Table

    folder = state_dir(state)
    console = Console(width=140)
    with Ledger(folder, create=False) as ledger:
        known = ledger.serials()
        if serial is not None and serial not in known:
            raise LedgerError(f"no airframe {serial!r} in ledger {ledger.path} (known: {', '.join(known) or 'none'})")
        if replace is not None:
            if serial is None:
                raise LedgerError("--replace needs the airframe's serial")
            with Ledger(folder) as writable:
                st = writable.replace_part(serial, replace)
            console.print(f"recorded the replacement of {replace} on {serial}: its damage restarts from 0 "
                          f"(worst now {st.damage.worst[0]} {_pct(st.damage.worst[1])})")
        serials = [serial] if serial is not None else known
        states = [ledger.state(s) for s in serials]
        if export is not None:
            n = export_csv(ledger.history(serial), Path(export))
            console.print(f"wrote {n} records to {export}")
        if as_json:
            print(json.dumps({"ledger": str(ledger.path), "airframes": [
                {**s.to_dict(), "remaining_missions": {k: (v if math.isfinite(v) else None)
                                                       for k, v in s.remaining_missions().items()}}
                for s in states]}, indent=2))
            return EXIT_OK
        if not states:
            console.print(f"no airframe recorded in {ledger.path if ledger.path.exists() else folder} yet "
                          f"(record missions with 'uavplan-fleet plan FILE --commit')")
            return EXIT_OK
        t = Table(title=f"aging ledger {ledger.path}", caption="damage: life used, the worst of four for arms "
                  "and bearings (its rotor after the value)", show_edge=False)
        for col in ("serial", "airframe", "missions", "flight h", *GROUPS,
                    "remaining missions", "limited by"):
            t.add_column(col, justify="left" if col in ("serial", "airframe", "limited by") else "right")
        for s in states:
            rem = s.remaining_missions()
            lim = min(rem, key=rem.__getitem__)
            cells = []
            for g in GROUPS:
                k, v = _group(s, g)
                cells.append(f"{_pct(v)}" + (f" {k[-1]}" if g in ("arm", "bearing") else ""))
            t.add_row(s.serial, s.airframe, str(s.missions), f"{s.flight_time_s / 3600:.3f}", *cells,
                      _missions(rem[lim]), lim)
        console.print(t)
        if serial is not None:
            s = states[0]
            rem = s.remaining_missions()
            comp = Table(title=f"{serial}: per component", show_edge=False)
            for col in ("component", "damage", "per mission", "remaining missions", "remaining flight h"):
                comp.add_column(col, justify="left" if col == "component" else "right")
            per = s.per_mission.to_dict()
            hours_per_mission = s.flight_time_s / max(s.missions, 1) / 3600
            for k, v in s.damage.to_dict().items():
                comp.add_row(k, _pct(v), f"{per[k]:.3e}", _missions(rem[k]),
                             _missions(rem[k] * hours_per_mission))
            console.print(comp)
            console.print(f"battery: {s.equivalent_full_cycles:.3f} equivalent full cycles; arm stress cycles "
                          f"(worst arm, ground-air-ground included) {s.arm_cycles:.0f}")
            hist = Table(title=f"{serial}: history", show_edge=False)
            for col in ("#", "recorded (UTC)", "run", "source", "site", "vehicle", "flight s", "f5", "worst"):
                hist.add_column(col)
            for r in ledger.history(serial):
                worst, value = Damage.from_dict(r).worst
                hist.add_row(str(r["seq"]), r["recorded_utc"][:19], r["run_id"][:12], r["source"], r["site"],
                             r["vehicle"], f"{r['flight_time_s']:.2f}", f"{r['f5']:.4f}", f"{worst} {value:.3e}")
            console.print(hist)
    return EXIT_OK
