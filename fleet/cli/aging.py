"""``uavplan-fleet aging``: damage per component, state of health of airframes and packs, remaining life and
history from the aging ledger; a forecast of a run's missions on a schedule (``--forecast``) and the assignment
of airframes and packs to a day's missions by wear (``--assign``)."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from uavplan.aging import (
    CHEMISTRIES,
    GROUPS,
    AgingParameters,
    Damage,
    DutyCycle,
    assign_by_wear,
    capacity_fade,
    cycle_degradation,
    degradation_at_fade,
)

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
    age.add_argument("--json", action="store_true", help="print the state (or the forecast) as JSON")
    age.add_argument("--forecast", default=None, metavar="RUN_DIR",
                     help="fly that run's missions (its summary.json) on a schedule and print each pack's and "
                          "airframe's state of health over time, from their state in the ledger")
    age.add_argument("--days", type=_positive, default=365.0, help="forecast horizon, days (default 365)")
    age.add_argument("--flights-per-day", type=_positive, default=6.0, help="flights of each mission a day "
                                                                           "(default 6)")
    age.add_argument("--temperature-c", type=float, default=25.0, help="pack temperature in flight and at rest, "
                                                                       "degC (default 25)")
    age.add_argument("--rest-soc", type=float, default=None, help="state of charge the packs rest at between "
                     "flights, in [0, 1] (default: their post-flight SoC; charged at 1C just before each flight)")
    age.add_argument("--chemistry", choices=CHEMISTRIES, default=None,
                     help="battery coefficients of packs the ledger does not know (default nmc)")
    age.add_argument("--assign", default=None, metavar="RUN_DIR",
                     help="choose which airframe and pack fly each mission of that run so that the most worn ages "
                          "least (airframes and packs from the ledger, or --airframes / --packs)")
    age.add_argument("--airframes", default=None, metavar="A,B,...", help="airframe serials for --assign")
    age.add_argument("--packs", default=None, metavar="P,Q,...", help="pack serials for --assign")
    age.add_argument("--mission", default=None, metavar="FILE.yaml", help="the run's mission file: with --write")
    age.add_argument("--write", default=None, metavar="OUT.yaml",
                     help="write the mission file with each vehicle's assigned serial and pack (input to 'plan')")
    age.set_defaults(run=run)


def _positive(text: str) -> float:
    v = float(text)
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return v


def run(args: argparse.Namespace) -> int:
    if args.rest_soc is not None and not 0.0 <= args.rest_soc <= 1.0:
        raise LedgerError(f"--rest-soc: must be in [0, 1], got {args.rest_soc:g}")
    if not -60.0 <= args.temperature_c <= 80.0:
        raise LedgerError(f"--temperature-c: must be in [-60, 80] degC, got {args.temperature_c:g}")
    if args.forecast is not None:
        return forecast_command(Path(args.forecast), state=args.state, days=args.days,
                                flights_per_day=args.flights_per_day, temperature_c=args.temperature_c,
                                rest_soc=args.rest_soc, chemistry=args.chemistry or "nmc", as_json=args.json)
    if args.assign is not None:
        return assign_command(Path(args.assign), state=args.state, airframes=args.airframes, packs=args.packs,
                              mission=args.mission, write=args.write, as_json=args.json)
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
                for s in states], "packs": [ledger.pack_state(k).to_dict() for k in ledger.packs()]}, indent=2))
            return EXIT_OK
        if not states:
            console.print(f"no airframe recorded in {ledger.path if ledger.path.exists() else folder} yet "
                          f"(record missions with 'uavplan-fleet plan FILE --commit')")
            return EXIT_OK
        t = Table(title=f"aging ledger {ledger.path}", caption="damage: life used, the worst of four for arms "
                  "and bearings (its rotor after the value)", show_edge=False)
        for col in ("serial", "airframe", "missions", "flight h", *GROUPS, "SoH %", "pack", "pack SoH %",
                    "remaining missions", "limited by"):
            t.add_column(col, justify="left" if col in ("serial", "airframe", "limited by", "pack") else "right")
        for s in states:
            rem = s.remaining_missions()
            lim = min(rem, key=rem.__getitem__)
            cells = []
            for g in GROUPS:
                k, v = _group(s, g)
                cells.append(f"{_pct(v)}" + (f" {k[-1]}" if g in ("arm", "bearing") else ""))
            t.add_row(s.serial, s.airframe, str(s.missions), f"{s.flight_time_s / 3600:.3f}", *cells,
                      f"{100 * s.state_of_health:.3f}", s.pack.serial if s.pack else "-",
                      f"{100 * s.pack.state_of_health:.2f}" if s.pack else "-", _missions(rem[lim]), lim)
        console.print(t)
        if serial is None and ledger.packs():
            pt = Table(title="battery packs", caption="fade: Xu et al.'s curve of the flights' and the rest's "
                       "degradation, or the pack's BLAST-Lite state; as of now", show_edge=False)
            for col in ("pack", "chemistry", "model", "in airframe", "missions", "equiv. full cycles",
                        "fade %", "SoH %"):
                pt.add_column(col, justify="right" if col in ("missions", "equiv. full cycles", "fade %", "SoH %")
                              else "left")
            for ps in (ledger.pack_state(k) for k in ledger.packs()):
                pt.add_row(ps.serial, ps.chemistry, ps.battery_model, ps.airframe or "-", str(ps.missions),
                           f"{ps.equivalent_full_cycles:.2f}", f"{100 * ps.capacity_fade:.3f}",
                           f"{100 * ps.state_of_health:.3f}")
            console.print(pt)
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


# ---- forecast and assignment -------------------------------------------------------------------------------------
AIRFRAME_PARTS = ("arm1", "arm2", "arm3", "arm4", "bearing1", "bearing2", "bearing3", "bearing4", "exposure")
"""The components that stay with the airframe (its state of health is 1 - the worst of them)."""


def run_missions(run_dir: Path) -> list[dict[str, Any]]:
    """Each certified vehicle of a run folder's summary.json: id, serial, flight time, depth of discharge,
    battery f_d and the airframe's damage per component of one flight."""
    path = run_dir / "summary.json"
    try:
        summary = json.loads(path.read_text())
    except FileNotFoundError:
        raise LedgerError(f"{path}: not found: give the output folder of 'uavplan-fleet plan'") from None
    except (OSError, ValueError) as exc:
        raise LedgerError(f"{path}: cannot be read as a run summary ({exc})") from None
    out = []
    for v in summary.get("vehicles", []) if isinstance(summary, dict) else []:
        a = v.get("aging_increment") if isinstance(v, dict) else None
        if not a:
            continue
        p = AgingParameters()
        dod = float(a["depth_of_discharge"])
        f_d = a.get("battery_degradation")
        if f_d is None:  # a summary from before packs: the flight's cycle at 25 degC
            f_d = float(cycle_degradation(dod, p.start_soc - dod / 2, 25.0, p))
        out.append({"vehicle": v["id"], "serial": v["serial"], "flight_time_s": float(a["flight_time_s"]),
                    "dod": dod, "battery_degradation": float(f_d),
                    "damage": {k: float(a["damage"][k]) for k in AIRFRAME_PARTS}})
    if not out:
        raise LedgerError(f"{path}: no certified vehicle with its aging figures: nothing to forecast or assign")
    return out


def _pack_of(ledger: Ledger, serial: str, chemistry: str) -> tuple[str, str, float]:
    """(pack serial, chemistry, Xu f_d now) of the pack ``serial`` flies (a new one if the ledger has none)."""
    pack = ledger.installed(serial) or f"{serial}/battery"
    if pack in ledger.packs():
        st = ledger.pack_state(pack)
        return pack, st.chemistry, st.degradation
    return pack, chemistry, 0.0


def forecast(missions: list[dict[str, Any]], ledger: Ledger, *, days: float, flights_per_day: float,
             temperature_c: float, rest_soc: float | None, chemistry: str = "nmc") -> dict[str, Any]:
    """Each mission's pack and airframe flown ``flights_per_day`` times a day for ``days``, from their ledger
    state: pack fade L(f0 + d f_day) (Xu, :class:`uavplan.aging.DutyCycle` at ``temperature_c``, resting at
    ``rest_soc``), airframe damage D0 + d n D_mission per component (the run's environment)."""
    marks = [days * k / 12 for k in (1, 3, 6, 12)]  # months 1, 3, 6 and 12 of a year
    packs, airframes = [], []
    for m in missions:
        pack, chem, f0 = _pack_of(ledger, m["serial"], chemistry)
        p = AgingParameters.for_chemistry(chem)
        duty = DutyCycle(dod=min(m["dod"], 1.0), flight_time_s=m["flight_time_s"], flights_per_day=flights_per_day,
                         temperature_c=temperature_c, rest_soc=rest_soc)
        f_day = duty.daily_degradation(p)
        fade = capacity_fade(f0 + np.asarray(marks) * f_day, p)
        f_eol = degradation_at_fade(1.0 - p.battery_end_of_life_capacity, p)
        eol = max(f_eol - f0, 0.0) / f_day if f_day > 0 else math.inf
        packs.append({"pack": pack, "airframe": m["serial"], "vehicle": m["vehicle"], "chemistry": chem,
                      "capacity_fade_pct": 100 * float(capacity_fade(f0 + days * f_day, p)),
                      "state_of_health_pct": 100 * (1 - float(capacity_fade(f0 + days * f_day, p))),
                      "end_of_life_day": eol if math.isfinite(eol) else None,
                      "series": [{"day": d, "capacity_fade_pct": 100 * float(x)} for d, x in zip(marks, fade,
                                                                                                 strict=True)]})
        now = ledger.state(m["serial"]).damage.to_dict()
        rate = {k: flights_per_day * m["damage"][k] for k in AIRFRAME_PARTS}
        after = {k: now[k] + days * rate[k] for k in AIRFRAME_PARTS}
        worst = max(after, key=after.__getitem__)
        eol_af = min(((1.0 - now[k]) / rate[k] for k in AIRFRAME_PARTS if rate[k] > 0), default=math.inf)
        airframes.append({"serial": m["serial"], "vehicle": m["vehicle"],
                          "state_of_health_pct": 100 * (1 - after[worst]), "worst_component": worst,
                          "end_of_life_day": eol_af if math.isfinite(eol_af) else None,
                          "series": [{"day": d, "state_of_health_pct": 100 * (1 - max(now[k] + d * rate[k]
                                                                                     for k in AIRFRAME_PARTS))}
                                     for d in marks]})
    return {"days": days, "flights_per_day": flights_per_day, "temperature_c": temperature_c, "rest_soc": rest_soc,
            "packs": packs, "airframes": airframes}


def forecast_command(run_dir: Path, *, state: str | None, days: float, flights_per_day: float, temperature_c: float,
                     rest_soc: float | None, chemistry: str, as_json: bool) -> int:
    from rich.console import Console
    from rich.table import Table

    missions = run_missions(run_dir)
    with Ledger(state_dir(state), create=False) as ledger:
        fc = forecast(missions, ledger, days=days, flights_per_day=flights_per_day, temperature_c=temperature_c,
                      rest_soc=rest_soc, chemistry=chemistry)
    if as_json:
        print(json.dumps(fc, indent=2))
        return EXIT_OK
    console = Console(width=160)
    rest = "its post-flight SoC" if rest_soc is None else f"SoC {rest_soc:g}"
    t = Table(title=f"forecast: {run_dir}'s missions, {flights_per_day:g} flights a day at {temperature_c:g} degC, "
                    f"packs resting at {rest}", caption="pack: capacity fade % (Xu et al.'s curve); end of life: "
              "80 % capacity (packs), a component's whole life (airframes)", show_edge=False)
    marks = [s["day"] for s in fc["packs"][0]["series"]]
    for col in ("vehicle", "pack", *(f"day {d:g}" for d in marks), "replace on day"):
        t.add_column(col, justify="left" if col in ("vehicle", "pack") else "right")
    for pk in fc["packs"]:
        eol = pk["end_of_life_day"]
        t.add_row(pk["vehicle"], pk["pack"], *(f"{s['capacity_fade_pct']:.2f}" for s in pk["series"]),
                  "-" if eol is None else f"{eol:.0f}")
    console.print(t)
    a = Table(title="airframes: state of health % (1 - the worst arm, bearing or exposure damage)", show_edge=False)
    for col in ("vehicle", "airframe", *(f"day {d:g}" for d in marks), "worst", "end of life day"):
        a.add_column(col, justify="left" if col in ("vehicle", "airframe", "worst") else "right")
    for af in fc["airframes"]:
        eol = af["end_of_life_day"]
        a.add_row(af["vehicle"], af["serial"], *(f"{s['state_of_health_pct']:.4f}" for s in af["series"]),
                  af["worst_component"], "-" if eol is None else f"{eol:.3g}")
    console.print(a)
    return EXIT_OK


def assignment(missions: list[dict[str, Any]], airframes: dict[str, dict[str, float]],
               packs: dict[str, tuple[float, AgingParameters]]) -> list[dict[str, Any]]:
    """Airframe, then pack, for each mission by :func:`uavplan.aging.assign_by_wear`: airframes by their loss
    after the flight, max over parts of (damage now + the mission's), packs by their fade after it, L(f + df).
    ``airframes``: serial -> damage per part now; ``packs``: serial -> (Xu f_d now, parameters)."""
    af_names, pk_names = list(airframes), list(packs)
    if len(missions) > len(af_names) or len(missions) > len(pk_names):
        raise LedgerError(f"{len(missions)} missions need as many airframes and packs; got {len(af_names)} "
                          f"airframes and {len(pk_names)} packs")
    c_af = np.array([[max(airframes[a].get(k, 0.0) + m["damage"][k] for k in AIRFRAME_PARTS) for a in af_names]
                     for m in missions])
    c_pk = np.array([[float(capacity_fade(packs[k][0] + m["battery_degradation"], packs[k][1])) for k in pk_names]
                     for m in missions])
    ja, jp = assign_by_wear(c_af), assign_by_wear(c_pk)
    out = []
    for i, m in enumerate(missions):
        a, k = af_names[ja[i]], pk_names[jp[i]]
        out.append({"vehicle": m["vehicle"], "airframe": a, "pack": k,
                    "airframe_loss_before_pct": 100 * max(airframes[a].get(x, 0.0) for x in AIRFRAME_PARTS),
                    "airframe_loss_after_pct": 100 * c_af[i, ja[i]],
                    "pack_fade_before_pct": 100 * float(capacity_fade(packs[k][0], packs[k][1])),
                    "pack_fade_after_pct": 100 * c_pk[i, jp[i]]})
    return out


def assign_command(run_dir: Path, *, state: str | None, airframes: str | None, packs: str | None,
                   mission: str | None, write: str | None, as_json: bool) -> int:
    from rich.console import Console
    from rich.table import Table

    missions = run_missions(run_dir)
    with Ledger(state_dir(state), create=False) as ledger:
        af_names = airframes.split(",") if airframes else ledger.serials()
        pk_names = packs.split(",") if packs else ledger.packs()
        af = {a: ledger.state(a).damage.to_dict() for a in af_names}
        pk: dict[str, tuple[float, AgingParameters]] = {}
        for k in pk_names:
            if k in ledger.packs():
                st = ledger.pack_state(k)
                pk[k] = (st.degradation, AgingParameters.for_chemistry(st.chemistry))
            else:
                pk[k] = (0.0, AgingParameters())
    rows = assignment(missions, af, pk)
    if write is not None:
        if mission is None:
            raise LedgerError("--write needs --mission FILE.yaml (the run's mission file)")
        import yaml

        doc = yaml.safe_load(Path(mission).read_text())
        by_id = {r["vehicle"]: r for r in rows}
        for v in doc.get("vehicles", []):
            if v.get("id") in by_id:
                v["serial"], v["pack"] = by_id[v["id"]]["airframe"], by_id[v["id"]]["pack"]
        from uavplan.io.atomic import atomic_write

        with atomic_write(Path(write)) as fh:
            fh.write(f"# {mission} with airframes and packs assigned by wear from the ledger (uavplan-fleet aging "
                     f"--assign {run_dir})\n")
            yaml.safe_dump(doc, fh, sort_keys=False)
    if as_json:
        print(json.dumps({"assignment": rows}, indent=2))
        return EXIT_OK
    console = Console(width=140)
    t = Table(title="assignment by wear: the most worn airframe and pack age least (largest loss after the "
                    "day minimised, then the total)", show_edge=False)
    for col in ("vehicle", "airframe", "airframe loss % now -> after", "pack", "pack fade % now -> after"):
        t.add_column(col)
    for r in rows:
        t.add_row(r["vehicle"], r["airframe"],
                  f"{r['airframe_loss_before_pct']:.4f} -> {r['airframe_loss_after_pct']:.4f}", r["pack"],
                  f"{r['pack_fade_before_pct']:.3f} -> {r['pack_fade_after_pct']:.3f}")
    console.print(t)
    if write is not None:
        console.print(f"wrote {write}: plan it with 'uavplan-fleet plan {write}'")
    return EXIT_OK
