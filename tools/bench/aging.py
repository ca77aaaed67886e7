"""Aging figures: battery fade over a year against BLAST-Lite's NMC and NCA cell models (built on
``uavplan-fleet aging --forecast``), a fleet-year of 10 airframes and 14 packs assigned by wear against
round-robin, life used per component and mission, the swarm's f5 surrogate against the exact figure, and the
cost of f5 in the swarm.

    python -m tools.bench aging [--sections fit,blast,fleet,missions,swarm] [--seeds 5]
        [--missions missions/site.yaml missions/paper.yaml]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from uavplan import DecompositionPSO, MaxIterations, minimize
from uavplan.aging import GROUPS, PhysicalAging
from uavplan.airframe import Airframe
from uavplan.fleet.mission import load_mission
from uavplan.fleet.pipeline import run_mission
from uavplan.objectives import Evaluator
from uavplan.scenarios import paper_problem
from uavplan.trajectory import CruiseTimeLaw, SVRPath

ROOT = Path(__file__).resolve().parents[2]
Array = NDArray[np.float64]


def _group_max(damage: dict[str, float], g: str) -> float:
    return max(v for k, v in damage.items() if k.startswith(g))


def mission_table(path: Path, seed: int | None) -> list[dict[str, Any]]:
    mission = load_mission(path)
    run = run_mission(mission, seed=seed, workers=2)
    rows = []
    for spec in run.tasks:
        plan = run.result.plans[spec.id]
        a = plan.certificate.aging if plan.certificate is not None else None
        if a is None:
            continue
        d = a.damage.to_dict()
        rows.append({"mission": path.name, "vehicle": spec.id, "t_f": a.flight_time_s, "f5": a.f5,
                     "f5_surrogate": plan.objectives["aging"], "dod": a.depth_of_discharge,
                     "cycles": max(a.arm_cycles), **{g: _group_max(d, g) for g in GROUPS}})
    return rows


# ---- the year against BLAST-Lite -------------------------------------------------------------------------------
MONTHS = (1, 3, 12)
DAYS_PER_MONTH = 365.0 / 12


def plan_run(mission: Path, out: Path) -> Path:
    """Plan ``mission`` with the command line into ``out`` (its summary.json is what --forecast reads)."""
    proc = subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "plan", str(mission), "-o", str(out),
                           "--no-publish", "--state", str(out.parent / "state-none")], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"planning {mission} failed: {proc.stderr.strip().splitlines()[-1:]}")
    return out


def deep_run(base: Path, out: Path, dods: dict[str, float]) -> Path:
    """A run folder whose vehicles fly ``base``'s first vehicle's mission deeper: depth of discharge ``dod`` at
    the same electrical power, so flight time dod x pack energy / power; the airframe's time-driven damage
    (bearings, exposure) scaled by the flight time, the arms' ground-air-ground cycle unchanged."""
    src = json.loads((base / "summary.json").read_text())
    v0 = src["vehicles"][0]
    a0 = v0["aging_increment"]
    power = a0["electrical_energy_j"] / a0["flight_time_s"]
    vehicles = []
    for name, dod in dods.items():
        tf = dod * PhysicalAging().parameters.pack_energy_j / power
        k = tf / a0["flight_time_s"]
        dmg = {c: (x * k if c.startswith(("bearing", "exposure")) else x) for c, x in a0["damage"].items()}
        vehicles.append({**v0, "id": name, "serial": f"{src['site']}/{name}", "t_f_s": tf,
                         "aging_increment": {**a0, "flight_time_s": tf, "depth_of_discharge": dod,
                                             "electrical_energy_j": dod * PhysicalAging().parameters.pack_energy_j,
                                             "damage": dmg, "battery_degradation": None}})
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps({**src, "vehicles": vehicles}))
    return out


def forecast_json(run_dir: Path, temperature_c: float, days: float = 365.0, flights_per_day: float = 6.0
                  ) -> dict[str, Any]:
    """What ``uavplan-fleet aging --forecast RUN_DIR --json`` prints (its own functions, in process), for packs
    and airframes new (an empty ledger)."""
    from uavplan.fleet.cli.aging import forecast, run_missions
    from uavplan.fleet.ledger import Ledger

    with Ledger(run_dir.parent / "state-none", create=False) as ledger:
        return forecast(run_missions(run_dir), ledger, days=days, flights_per_day=flights_per_day,
                        temperature_c=temperature_c, rest_soc=None)


def blast_year(dod: float, flight_time_s: float, temperature_c: float, flights_per_day: float = 6.0) -> Array:
    """BLAST-Lite's NMC and NCA models (``uavplan.blast.GRAPHITE_NMC_NCA``) on the same schedule: each flight
    from full charge down by ``dod`` over ``flight_time_s``, rest at the post-flight SoC, a 1C charge just before
    the next flight; one day repeated for a year by BLAST-Lite's own simulation. Fade % (models, MONTHS)."""
    from uavplan.blast import GRAPHITE_NMC_NCA, BlastPack

    period, charge = 86400.0 / flights_per_day, dod * 3600.0
    t, soc = [], []
    for k in range(int(flights_per_day)):
        o = k * period
        t += [o, o + flight_time_s, o + period - charge]
        soc += [1.0, 1.0 - dod, 1.0 - dod]
    t.append(86400.0)
    soc.append(1.0)
    days = np.array(MONTHS) * DAYS_PER_MONTH
    return np.array([100 * BlastPack.new(m).simulate(np.array(t), np.array(soc), temperature_c, 1.0).fade_at(days)
                     for m in GRAPHITE_NMC_NCA])


def blast_comparison(site: Path, work: Path) -> None:
    from uavplan import blast

    if not blast.available():
        print("BLAST-Lite is not installed (pip install --no-deps blast-lite==1.1.1 h5pyd geopy): comparison skipped")
        return
    deep = deep_run(site, work / "deep", {"deep": 0.8})
    print("\n## A year of flights: uavplan's pack fade against BLAST-Lite's NMC and NCA models\n")
    print("Six flights a day, the pack charged at 1C before each flight and resting at its post-flight state of "
          "charge, cell temperature = air temperature; uavplan: `uavplan-fleet aging --forecast RUN_DIR --json` "
          "(NMC coefficients, Xu et al.'s curve); BLAST-Lite 1.1.1: its 10 NMC and NCA models on graphite or "
          "graphite-silicon anodes, same schedule.\n")
    print("| mission | temperature | months | uavplan fade % | BLAST-Lite median [min - max] % | inside |")
    print("|---|---|---|---|---|---|")
    inside, twelve = [], {}
    dod1 = json.loads((site / "summary.json").read_text())["vehicles"][0]["aging_increment"]["depth_of_discharge"]
    labels = (f"site uav1 (DoD {100 * dod1:.1f} %)", "deep (DoD 80 %)")
    for label, run in zip(labels, (site, deep), strict=True):
        for temp in (25.0, 35.0):
            fc = forecast_json(run, temp)
            pk = fc["packs"][0]
            series = {round(x["day"] / DAYS_PER_MONTH): x["capacity_fade_pct"] for x in pk["series"]}
            ref = json.loads((run / "summary.json").read_text())["vehicles"][0]["aging_increment"]
            b = blast_year(ref["depth_of_discharge"], ref["flight_time_s"], temp)
            for j, mo in enumerate(MONTHS):
                ours, col = series[mo], b[:, j]
                ok = bool(col.min() <= ours <= col.max())
                if mo == 12:
                    inside.append(ok)
                    twelve[(label, temp)] = (ours, float(np.median(col)))
                print(f"| {label} | {temp:g} C | {mo} | {ours:.2f} | {np.median(col):.2f} [{col.min():.2f} - "
                      f"{col.max():.2f}] | {'yes' if ok else 'no'} |")
    print(f"\n12-month fade inside BLAST-Lite's spread: {sum(inside)} of {len(inside)} cases")
    for label in labels:
        o25, m25 = twelve[(label, 25.0)]
        o35, m35 = twelve[(label, 35.0)]
        print(f"temperature sensitivity 25 -> 35 C, {label}: uavplan x {o35 / o25:.2f}, BLAST-Lite median "
              f"x {m35 / m25:.2f}")
    # the five site missions ranked by battery wear
    fc = forecast_json(site, 25.0)
    ours = [p["capacity_fade_pct"] for p in fc["packs"]]
    vs = json.loads((site / "summary.json").read_text())["vehicles"]
    theirs = [float(np.median(blast_year(v["aging_increment"]["depth_of_discharge"],
                                         v["aging_increment"]["flight_time_s"], 25.0)[:, -1])) for v in vs]
    order_ours = [vs[i]["id"] for i in np.argsort(ours)]
    order_theirs = [vs[i]["id"] for i in np.argsort(theirs)]
    print(f"site missions by 12-month fade at 25 C, least first: uavplan {order_ours}, BLAST-Lite median "
          f"{order_theirs}: {'same order' if order_ours == order_theirs else 'different order'}")
    print("  " + ", ".join(f"{v['id']}: DoD {100 * v['aging_increment']['depth_of_discharge']:.2f} %, uavplan "
                           f"{o:.2f} %, BLAST-Lite {t:.2f} %" for v, o, t in zip(vs, ours, theirs, strict=True)))


def nmc_fit() -> None:
    """Re-derive the NMC coefficients (``uavplan.aging.BATTERY_CHEMISTRIES["nmc"]``): Schmalstieg et al. 2014's
    Sanyo UR18650E fit (its OCV table as BLAST-Lite carries it) re-expressed in Xu et al.'s form by least
    squares, printed beside the shipped values."""
    from scipy.optimize import least_squares

    from uavplan import blast
    from uavplan.aging import BATTERY_CHEMISTRIES

    if not blast.available():
        print("BLAST-Lite is not installed: the NMC fit (it reads the cell's OCV table from it) is skipped")
        return
    volt = blast.model_class("Nmc111_Gr_Sanyo2Ah_Battery")().calc_voltage
    t_ref, ea_r = 298.15, 6976.0

    def fade(f: Array, a: float, b: float) -> Array:
        return np.asarray(1 - a * np.exp(-b * f) - (1 - a) * np.exp(-f))

    alpha = (7.543 * volt(0.5) - 23.75) * 1e6 * np.exp(-ea_r / t_ref)  # per day^0.75, 25 C, 50 % SoC
    t_cal = np.linspace(0, 2 * 365, 60)[1:]
    depths = np.array([0.05, 0.1, 0.2, 0.35, 0.5, 0.65, 0.8, 1.0])
    curves = []
    for d in depths:  # cycle loss beta sqrt(Ah) at 35 C, window centred on 50 % SoC, up to 35 % loss
        v_rms = np.sqrt(np.mean(volt(np.linspace(0.5 - d / 2, 0.5 + d / 2, 201)) ** 2))
        beta = 7.348e-3 * (v_rms - 3.667) ** 2 + 7.6e-4 + 4.081e-3 * d
        q = np.linspace(0, (0.35 / beta) ** 2, 40)[1:]
        curves.append((q / (2 * 2.15 * d), beta * np.sqrt(q)))

    def residual(th: Array) -> Array:
        a, b, kt = th[0], np.exp(th[1]), np.exp(th[2])
        r = [fade(kt * t_cal * 86400, a, b) - alpha * t_cal**0.75]
        r += [fade(np.exp(c) * n, a, b) - loss for (n, loss), c in zip(curves, th[3:], strict=True)]
        return np.concatenate(r)

    th0 = np.r_[0.06, np.log(121.0), np.log(1.15e-10), np.log(1e-4 * depths**2)]
    fit = least_squares(residual, th0, bounds=(np.r_[0, 0, -40, [-30] * depths.size],
                                               np.r_[0.5, 10, -10, [0] * depths.size]))
    a, b, kt = fit.x[0], float(np.exp(fit.x[1])), float(np.exp(fit.x[2]))
    per_cycle = np.exp(fit.x[3:]) / np.exp(ea_r * (1 / t_ref - 1 / 308.15))  # at 25 C

    def sd(k: Array) -> Array:
        return np.asarray(np.log(1 / (k[0] * depths ** k[1] + k[2])) - np.log(per_cycle))

    s_fit = least_squares(sd, [1e4, -1.8, -5e3], x_scale=[1e4, 1, 1e3])
    sig = np.linspace(0.1, 1.0, 91)
    ratio = np.log((7.543 * volt(sig) - 23.75) / (7.543 * volt(0.5) - 23.75))
    k_soc = float(np.sum((sig - 0.5) * ratio) / np.sum((sig - 0.5) ** 2))
    shipped = BATTERY_CHEMISTRIES["nmc"]
    print("\n## NMC coefficients: Schmalstieg et al. 2014 in Xu et al.'s form (least squares)\n")
    print(f"fade curves: RMS {100 * np.sqrt(np.mean(fit.fun**2)):.2f} %, largest {100 * np.abs(fit.fun).max():.2f} % "
          f"of capacity; S_delta within {100 * np.abs(np.expm1(sd(s_fit.x))).max():.0f} %; k_sigma within "
          f"{100 * np.abs(np.expm1(k_soc * (sig - 0.5) - ratio)).max():.0f} %")
    for name, value in (("battery_alpha_sei", a), ("battery_beta_sei", b), ("battery_calendar_per_s", kt),
                        ("battery_kd1", s_fit.x[0]), ("battery_kd2", s_fit.x[1]), ("battery_kd3", s_fit.x[2]),
                        ("battery_k_soc", k_soc), ("battery_k_temperature", ea_r / t_ref**2)):
        print(f"  {name:24s} fitted {value: .4g}   shipped {shipped[name]: .4g}")


# ---- a fleet-year: assignment by wear against round-robin -----------------------------------------------------------
def fleet_year(runs: dict[str, Path], work: Path, *, airframes: int = 10, packs: int = 14, rounds_per_day: int = 3,
               days: int = 365) -> None:
    """The bundled missions (site's five vehicles, the paper's one) and two deeper ones (the site's uav1 mission
    flown to 50 % and 80 % depth) flown ``rounds_per_day`` times a day by a fleet of ``airframes`` airframes and
    ``packs`` packs, for ``days``: each round either round-robin (the next airframes and packs in turn) or by
    wear (``uavplan-fleet aging --assign``'s rule: the largest state-of-health loss after the round minimised,
    then the total). Packs rest between rounds at their post-flight SoC, 25 C (Xu, NMC). Printed: the worst
    airframe's and the worst pack's state-of-health loss at the end of the year, for a new fleet and for a fleet
    of mixed ages (unit k of n starts with k / (n - 1) x 2 years of the fleet's average wear)."""
    from uavplan.aging import AgingParameters, calendar_degradation, capacity_fade, cycle_degradation
    from uavplan.fleet.cli.aging import AIRFRAME_PARTS, assignment, run_missions

    deep = deep_run(runs["site"], work / "deeper", {"deep50": 0.5, "deep80": 0.8})
    missions = run_missions(runs["site"]) + run_missions(runs["paper"]) + run_missions(deep)
    p = AgingParameters()
    for m in missions:  # the flight's f_d at 25 C (the runs' own figures are at their sites' temperatures)
        dod = m["dod"]
        m["battery_degradation"] = float(cycle_degradation(dod, 1 - dod / 2, 25.0, p)
                                         + calendar_degradation(m["flight_time_s"] + dod * 3600, 1 - dod / 2, 25.0,
                                                                p))
    n_m = len(missions)
    period = 86400.0 / rounds_per_day
    dmg = np.array([[m["damage"][k] for k in AIRFRAME_PARTS] for m in missions])  # (M, parts) per flight

    def simulate(policy: str, af0: Array, f0: Array) -> tuple[Array, Array]:
        af, f = af0.copy(), f0.copy()
        rest_soc = np.full(packs, 1.0 - float(np.mean([m["dod"] for m in missions])))  # as after a typical flight
        ka = kp = 0
        for _ in range(days * rounds_per_day):
            if policy == "round-robin":
                ja = (ka + np.arange(n_m)) % airframes
                jp = (kp + np.arange(n_m)) % packs
                ka, kp = (ka + n_m) % airframes, (kp + n_m) % packs
            else:
                rows = assignment(missions, {str(i): dict(zip(AIRFRAME_PARTS, af[i], strict=True))
                                             for i in range(airframes)},
                                  {str(i): (float(f[i]), p) for i in range(packs)})
                ja = np.array([int(r["airframe"]) for r in rows])
                jp = np.array([int(r["pack"]) for r in rows])
            af[ja] += dmg
            f[jp] += [m["battery_degradation"] for m in missions]
            rest_soc[jp] = [1 - m["dod"] for m in missions]
            f += calendar_degradation(period, rest_soc, 25.0, p)  # every pack rests most of the round
        return af.max(axis=1), np.asarray(capacity_fade(f, p))

    rr_af, rr_pk = simulate("round-robin", np.zeros((airframes, len(AIRFRAME_PARTS))), np.zeros(packs))
    names = ", ".join(m["vehicle"] for m in missions)
    print(f"\n## A fleet-year: {airframes} airframes, {packs} packs, {n_m} missions ({names}) x {rounds_per_day} "
          f"rounds a day, {days} days\n")
    print("| fleet | policy | worst airframe SoH loss % at year end (of which this year) | worst pack SoH loss % "
          "(fade) at year end (of which this year) |")
    print("|---|---|---|---|")
    results = {}
    for fleet in ("new", "mixed ages"):
        if fleet == "new":
            af0, f0 = np.zeros((airframes, len(AIRFRAME_PARTS))), np.zeros(packs)
        else:  # k / (n - 1) x 2 years of the new fleet's round-robin average
            age_a = 2 * np.arange(airframes)[:, None] / (airframes - 1)
            per_part_year = dmg.sum(axis=0) * rounds_per_day * days / airframes
            af0 = age_a * per_part_year[None, :]
            f_year = float(np.mean([float(x) for x in rr_f(rr_pk, p)]))
            f0 = 2 * np.arange(packs) / (packs - 1) * f_year
        a_start, k_start = af0.max(axis=1), np.asarray(capacity_fade(f0, p))
        for policy in ("round-robin", "by wear"):
            a, k = simulate(policy, af0, f0)
            ia, ik = int(np.argmax(a)), int(np.argmax(k))
            results[(fleet, policy)] = (100 * a.max(), 100 * k.max(), 100 * (a[ia] - a_start[ia]),
                                        100 * (k[ik] - k_start[ik]))
            print(f"| {fleet} | {policy} | {100 * a.max():.3f} ({100 * (a[ia] - a_start[ia]):.3f}) | "
                  f"{100 * k.max():.3f} ({100 * (k[ik] - k_start[ik]):.3f}) |")
    print()
    for fleet in ("new", "mixed ages"):
        (ra, rp, ra_y, rp_y), (wa, wp, wa_y, wp_y) = results[(fleet, "round-robin")], results[(fleet, "by wear")]
        print(f"{fleet} fleet, by wear / round-robin at year end: worst airframe {wa / ra:.3f} "
              f"({100 * (1 - wa / ra):.1f} % less), worst pack {wp / rp:.3f} ({100 * (1 - wp / rp):.1f} % less); "
              f"the worst one's loss this year: airframe {wa_y / ra_y:.3f}, pack {wp_y / rp_y:.3f}")


def rr_f(fade: Array, p: Any) -> list[float]:
    """f_d of each fade (the inverse of Xu's curve)."""
    from uavplan.aging import degradation_at_fade

    return [degradation_at_fade(float(x), p) for x in fade]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5, help="seeds of the paper mission for surrogate vs exact")
    ap.add_argument("--missions", nargs="*", default=[str(ROOT / "missions" / "site.yaml"),
                                                      str(ROOT / "missions" / "paper.yaml")])
    ap.add_argument("--sections", default="fit,blast,fleet,missions,swarm",
                    help="comma-separated: fit (the NMC coefficients re-derived), blast (the year against "
                         "BLAST-Lite), fleet (assignment by wear), "
                         "missions (life per component), swarm (surrogate and cost of f5)")
    args = ap.parse_args(argv)
    os.environ.setdefault("UAVPLAN_STATE_DIR", tempfile.mkdtemp())  # a fresh airframe, whatever the ledger says
    sections = set(args.sections.split(","))
    if "fit" in sections:
        nmc_fit()
    if sections & {"blast", "fleet"}:
        work = Path(tempfile.mkdtemp(prefix="uavplan-aging-"))
        runs = {name: plan_run(ROOT / "missions" / f"{name}.yaml", work / name) for name in ("site", "paper")}
        if "blast" in sections:
            blast_comparison(runs["site"], work)
        if "fleet" in sections:
            fleet_year(runs, work)
    if "missions" not in sections and "swarm" not in sections:
        return 0
    rows = [r for m in args.missions for r in mission_table(Path(m), None)] if "missions" in sections or \
        "swarm" in sections else []
    print("life used per mission (life fraction; arm and bearing: the worst of four) and missions to the end of "
          "life of the limiting component")
    print(f"{'mission':12s} {'vehicle':8s} {'t_f s':>7s} {'f5':>7s} {'DoD':>7s} {'cycles':>6s} "
          + " ".join(f"{g:>10s}" for g in GROUPS) + f" {'missions':>9s} limited by")
    for r in rows:
        lim = max(GROUPS, key=lambda g: r[g])  # noqa: B023
        print(f"{r['mission']:12s} {r['vehicle']:8s} {r['t_f']:7.2f} {r['f5']:7.4f} {r['dod']:7.4f} "
              f"{r['cycles']:6.0f} " + " ".join(f"{r[g]:10.3e}" for g in GROUPS) + f" {1 / r[lim]:9.3g} {lim}")
    if "swarm" not in sections:
        return 0
    rel = [abs(r["f5_surrogate"] / r["f5"] - 1) for r in rows]
    # the paper mission over several seeds, default swarm
    for seed in range(args.seeds):
        res = minimize(paper_problem(), DecompositionPSO(), MaxIterations(100), seed=seed)
        s = res.selected
        if s is not None and s.certificate is not None and s.certificate.aging is not None:
            rel.append(abs(s.objectives["aging"] / s.certificate.aging.f5 - 1))
    if rel:
        print(f"surrogate f5 vs exact (rainflow on the dense grid) on {len(rel)} selected plans: median "
              f"{statistics.median(rel):.2e}, max {max(rel):.2e} relative")
    # the cost of f5 in one swarm evaluation: the same random swarm evaluated with the model and with f5 = 0,
    # interleaved so that the machine's load hits both alike
    evs = []
    for aging in (None, _NoAging()):
        problem = paper_problem() if aging is None else replace(paper_problem(), aging=aging)
        evs.append(Evaluator(problem, SVRPath(3), CruiseTimeLaw(0.3), n_waypoints=3, n_samples=96))
    x = evs[0].space.lower + np.random.default_rng(0).random((48, evs[0].space.n_dims)) * (
        evs[0].space.upper - evs[0].space.lower)
    times: list[list[float]] = [[], []]
    for _ in range(15):
        for k, ev in enumerate(evs):
            t0 = time.perf_counter()
            for _ in range(20):
                ev.evaluate(x)
            times[k].append((time.perf_counter() - t0) / 20)
    share = statistics.median(1 - b / a for a, b in zip(*times, strict=True))
    print(f"one swarm evaluation (48 particles x 96 samples, paper mission): {1e3 * statistics.median(times[0]):.2f}"
          f" ms median with f5, {1e3 * statistics.median(times[1]):.2f} ms with f5 = 0: f5 costs {share:.0%} of it "
          f"(median of 15 paired runs)")
    return 0


class _NoAging(PhysicalAging):
    def objective(self, rotor_thrusts_n: Array, dt_weights_s: Array, airframe: Airframe) -> Array:
        return np.zeros(dt_weights_s.shape[0])


if __name__ == "__main__":
    raise SystemExit(main())
