"""Hard sites: the mission files of ``missions/hard/`` planned through the fleet path on several seeds.

    python -m tools.bench.hardsites [--seeds 10] [--quick] [--sites over_wall,grove] [--out DIR]

Every vehicle is either expected to be certified on every seed, or expected infeasible (exit 1) with a message
that names the binding constraint and its number; such a vehicle is then planned again in a relaxed variant
built from that number (its own mission, the setting the message names raised past it), which must be certified:
the exit 1 is shown right by the variant that plans. A vehicle that is certified is also checked against an
independent FCL clearance, the speed limits and the rotor torques by the fleet's own certificate. Writes
``hardsites.md`` and ``hardsites.json`` to DIR (default tools/bench/out).
"""

from __future__ import annotations

import argparse
import json
import math
import re
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[2]
HARD = ROOT / "missions" / "hard"
SITES = ("urban_canyon", "grove", "intersection", "exclusion_zone", "short_hop", "over_wall", "under_bridge",
         "near_wall", "wide_via")
QUICK = ("over_wall", "under_bridge")


@dataclass(frozen=True)
class Infeasible:
    """A vehicle expected to exit 1: the message must match ``pattern`` (its first group a number), and
    ``relax(doc, vehicle, number)`` edits the mission so that the vehicle can fly."""

    pattern: str
    relax: Callable[[dict[str, Any], dict[str, Any], float], None]
    reason: str


def _raise_t_max(doc: dict[str, Any], vehicle: dict[str, Any], number: float) -> None:
    vehicle["t_max_s"] = math.ceil(number)


EXPECTED_INFEASIBLE = {
    ("short_hop", "heavy-turn"): Infeasible(
        r"rotor torque needs t_max_s >= ([0-9.]+) s for this turn", _raise_t_max,
        "a 0.8 kg airframe keeps 2.5 mN m of rotor torque above hover: a half turn needs about 22 s, the default "
        "t_max_s is 10.2 s"),
}


def _load(doc: dict[str, Any], name: str, folder: Path) -> Any:
    from uavplan.fleet.mission import load_mission

    path = folder / f".{name}.yaml"
    try:
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        return load_mission(path)
    finally:
        path.unlink(missing_ok=True)


def plan_site(name: str, seed: int) -> dict[str, Any]:
    """Plan one hard site on one seed; every vehicle's figures and, for an expected exit 1, its relaxed variant."""
    from uavplan.fleet.pipeline import run_mission

    doc = yaml.safe_load((HARD / f"{name}.yaml").read_text())
    t0 = time.perf_counter()
    run = run_mission(_load(doc, name, HARD), seed=seed)
    wall = time.perf_counter() - t0
    data = run.summary().to_json()
    rows = []
    for v in data["vehicles"]:
        expect = EXPECTED_INFEASIBLE.get((name, v["id"]))
        row = {"id": v["id"], "certified": v["certified"], "message": v["message"], "length_m": v["length_m"],
               "plan_time_s": v["plan_time_s"], "attempts": v["attempts"], "min_clearance_m": v["min_clearance_m"],
               "expected": "infeasible" if expect else "certified"}
        if expect is not None:
            m = re.search(expect.pattern, v["message"] or "")
            row["names_binding"] = bool(m) and not v["certified"]
            if m:
                relaxed = yaml.safe_load((HARD / f"{name}.yaml").read_text())
                mine = next(x for x in relaxed["vehicles"] if x["id"] == v["id"])
                relaxed["vehicles"] = [mine]
                expect.relax(relaxed, mine, float(m.group(1)))
                rrun = run_mission(_load(relaxed, f"{name}-relaxed", HARD), seed=seed)
                rp = rrun.result.plans[v["id"]]
                row["relaxed"] = {"edit": {k: mine[k] for k in ("t_max_s",) if k in mine},
                                  "certified": rp.certified, "message": rp.message}
            row["ok"] = bool(row["names_binding"] and row.get("relaxed", {}).get("certified"))
        else:
            row["ok"] = bool(v["certified"])
        rows.append(row)
    return {"site": name, "seed": seed, "wall_s": wall, "success": data["success"], "vehicles": rows,
            "min_separation_margin_m": data["min_separation_margin_m"]}


def _table(results: list[dict[str, Any]]) -> str:
    by: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in results:
        for v in r["vehicles"]:
            by.setdefault((r["site"], v["id"]), []).append(v)
    lines = ["| site | vehicle | expected | as expected | median length m | median plan s | max attempts | note |",
             "|---|---|---|---|---|---|---|---|"]
    for (site, vid), rows in by.items():
        ok = sum(r["ok"] for r in rows)
        lengths = [r["length_m"] for r in rows if r["length_m"] is not None]
        note = ""
        if rows[0]["expected"] == "infeasible":
            relax = rows[0].get("relaxed", {}).get("edit")
            note = f"exit 1 names the limit; relaxed {relax} certified on {sum(bool(r.get('relaxed', {}).get('certified')) for r in rows)}/{len(rows)}"  # noqa: E501
        elif ok < len(rows):
            note = "; ".join(sorted({r["message"] for r in rows if not r["ok"]}))[:200]
        lines.append(f"| {site} | {vid} | {rows[0]['expected']} | {ok}/{len(rows)} | "
                     f"{statistics.median(lengths) if lengths else float('nan'):.2f} | "
                     f"{statistics.median(r['plan_time_s'] for r in rows):.2f} | {max(r['attempts'] for r in rows)} | "
                     f"{note} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tools.bench.hardsites", description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10, help="seeds per site (default 10)")
    ap.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK)}, one seed")
    ap.add_argument("--sites", default=None, help="comma-separated site names (default: all)")
    ap.add_argument("--out", default=str(ROOT / "tools" / "bench" / "out"), help="output folder")
    args = ap.parse_args(argv)
    sites = QUICK if args.quick else tuple(args.sites.split(",")) if args.sites else SITES
    seeds = 1 if args.quick else args.seeds
    results = []
    t0 = time.perf_counter()
    for name in sites:
        for seed in range(seeds):
            r = plan_site(name, seed)
            results.append(r)
            bad = [v["id"] for v in r["vehicles"] if not v["ok"]]
            print(f"{name} seed {seed}: {r['wall_s']:.1f} s" + (f", NOT as expected: {bad}" if bad else ""),
                  flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    table = _table(results)
    n_ok = sum(v["ok"] for r in results for v in r["vehicles"])
    n_all = sum(len(r["vehicles"]) for r in results)
    head = (f"# Hard sites\n\n{len(sites)} sites x {seeds} seeds, {time.perf_counter() - t0:.0f} s: {n_ok}/{n_all} "
            f"vehicle plans as expected.\n\n")
    (out / "hardsites.md").write_text(head + table + "\n")
    (out / "hardsites.json").write_text(json.dumps(results, indent=1, default=float))
    print(head + table)
    return 0 if n_ok == n_all else 1


if __name__ == "__main__":
    sys.exit(main())
