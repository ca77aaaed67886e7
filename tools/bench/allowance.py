"""The autopilot model's allowance against ``uavplan-fleet simulate``'s flights: a grid of waypoint missions
(single corners, arcs through dense waypoints, zigzags, stops and holds, at several speeds and accelerations)
flown by the simulator's waypoint navigator under rotorpy, each sample's deviation from the nominal flight
against the allowance that applies there (:meth:`uavplan.autopilot.FlownPath.allowance_at`).

    python -m tools.bench flown --allowance [--out DIR]

A mission the model does not hold for (an excursion beyond the acceptance radius: the certificate refuses it) is
flown too and counted apart: the simulator's navigator is expected to misbehave there. Written to
``allowance.json`` and ``allowance.md`` in DIR.
"""

from __future__ import annotations

import json
import math
import tempfile
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
ORIGIN = (47.0, 8.5, 400.0)
START = datetime(2026, 5, 1, 9, 30, tzinfo=UTC)
ALTITUDE_M = 3.0


def _corner(theta_deg: float) -> Array:
    th = math.radians(theta_deg)
    return np.array([[-8.0, 0, ALTITUDE_M], [0.0, 0, ALTITUDE_M], [8 * math.cos(th), 8 * math.sin(th), ALTITUDE_M]])


def _arc(radius_m: float, spacing_m: float, theta_deg: float = 90.0) -> Array:
    th = math.radians(theta_deg)
    ang = np.linspace(0.0, th, max(1, int(radius_m * th / spacing_m)) + 1)
    pts = np.column_stack([radius_m * np.sin(ang), radius_m * (1 - np.cos(ang)), np.full(ang.size, ALTITUDE_M)])
    return np.vstack([[-8.0, 0, ALTITUDE_M], pts, pts[-1] + 8 * np.array([math.cos(th), math.sin(th), 0.0])])


def _zigzag(n: int, amplitude_m: float, step_m: float) -> Array:
    x = np.arange(n + 1) * step_m
    y = np.where(np.arange(n + 1) % 2 == 0, 0.0, amplitude_m)
    return np.vstack([[-8.0, 0, ALTITUDE_M], np.column_stack([x, y, np.full(n + 1, ALTITUDE_M)]),
                      [x[-1] + 8.0, 0, ALTITUDE_M]])


def cases() -> list[tuple[str, Array, float, float, float]]:
    """(name, waypoints (K, 3), leg speed m/s, acceleration m/s^2, hold at the middle waypoint s)."""
    out = []
    for a in (1.0, 2.0, 3.0):
        for v in (0.5, 1.0, 1.5, 2.0):
            out += [("corner 10 deg", _corner(10), v, a, 0.0), ("corner 30 deg", _corner(30), v, a, 0.0),
                    ("corner 60 deg", _corner(60), v, a, 0.0), ("corner 90 deg", _corner(90), v, a, 0.0),
                    ("corner 90 deg, hold 1 s", _corner(90), v, a, 1.0)]
            if a == 2.0:
                out += [("arc r 3 m every 0.3 m", _arc(3.0, 0.3), v, a, 0.0),
                        ("arc r 6 m every 0.5 m", _arc(6.0, 0.5), v, a, 0.0),
                        ("arc r 6 m every 2 m", _arc(6.0, 2.0), v, a, 0.0),
                        ("zigzag 0.4 m every 2 m", _zigzag(6, 0.4, 2.0), v, a, 0.0),
                        ("zigzag 0.3 m every 1 m", _zigzag(8, 0.3, 1.0), v, a, 0.0),
                        ("straight 16 m", _corner(0), v, a, 0.0)]
    return out


def fly_case(wp: Array, v: float, a: float, hold_s: float, folder: Path) -> dict[str, Any]:
    """Fly one mission in the simulator; its model's verdict and the worst sample against its allowance."""
    from uavplan import TABLE1
    from uavplan.autopilot import AutopilotModel, WaypointMission, fly
    from uavplan.fleet.simulate import CONTROL_DT_S, Navigator, _deviation, fly_reference
    from uavplan.frames import Origin
    from uavplan.io.mavlink import MissionStart, mission_items, write_waypoints

    model = AutopilotModel(acceleration_mps2=a)
    k = len(wp)
    holds = np.zeros(k)
    holds[k // 2] = hold_s
    mission = WaypointMission(wp, np.full(k - 1, v), np.zeros(k), holds)
    climb = model.climb_time_s(ALTITUDE_M)
    launch = -float(math.ceil(climb + model.settle_s))
    origin = Origin(*ORIGIN)
    items = mission_items(mission, origin, acceptance_radius_m=model.acceptance_radius_m,
                          start=MissionStart(START, launch, climb), firmware="ardupilot")
    path = folder / "case.waypoints"
    write_waypoints(path, items, origin)
    nav = Navigator(path, origin, model, launch, START.timestamp())
    nominal = fly(nav.mission, model, launch_s=launch)
    times = launch + CONTROL_DT_S * np.arange(int((nominal.t_f + 3.0 - launch) / CONTROL_DT_S))
    pos, _ = fly_reference(TABLE1, nav, times, nav.points[0])
    dev, excess, allow = _deviation(pos, times, nominal, model.timing_allowance_s)
    worst = int(np.argmax(excess))
    return {"holds": nominal.turn_excursion_m <= nominal.excursion_limit_m + 1e-9,
            "turn_excursion_m": nominal.turn_excursion_m, "max_deviation_m": float(dev.max()),
            "worst_excess_m": float(excess[worst]), "allowance_there_m": float(allow[worst]),
            "largest_allowance_m": nominal.spatial_allowance_m}


def run(out: Path) -> dict[str, Any]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, wp, v, a, hold in cases():
            r = fly_case(wp, v, a, hold, Path(tmp))
            rows.append({"case": name, "speed_mps": v, "acceleration_mps2": a, **r})
            print(f"{name:28s} v {v:.1f} a {a:.0f}: model holds {r['holds']!s:5s} dev {r['max_deviation_m']:.3f} "
                  f"worst beyond allowance {r['worst_excess_m']:+.3f} m (allowance there {r['allowance_there_m']:.3f}, "
                  f"largest {r['largest_allowance_m']:.3f})", flush=True)
    held = [r for r in rows if r["holds"]]
    summary = {"cases": len(rows), "model_holds": len(held),
               "worst_excess_m": max((r["worst_excess_m"] for r in held), default=None),
               "within_allowance": sum(r["worst_excess_m"] <= 0 for r in held),
               "refused_and_diverged": sum(r["max_deviation_m"] > 1.0 for r in rows if not r["holds"])}
    out.mkdir(parents=True, exist_ok=True)
    (out / "allowance.json").write_text(json.dumps({"summary": summary, "rows": rows}, indent=2))
    lines = ["# The autopilot model's allowance against simulated flights (`python -m tools.bench flown --allowance`)",
             "", f"{summary['cases']} missions; the model holds for {summary['model_holds']}, of which "
                 f"{summary['within_allowance']} stay within their allowance at every sample (worst: "
                 f"{summary['worst_excess_m']:+.3f} m beyond it); of the rest (refused by the certificate), "
                 f"{summary['refused_and_diverged']} stray more than 1 m in the simulator.", "",
             "| case | speed m/s | accel. m/s^2 | model holds | max dev. m | worst beyond allowance m | "
             "allowance there m |",
             "|---|---|---|---|---|---|---|"]
    lines += [f"| {r['case']} | {r['speed_mps']:.1f} | {r['acceleration_mps2']:.0f} | {r['holds']} | "
              f"{r['max_deviation_m']:.3f} | {r['worst_excess_m']:+.3f} | {r['allowance_there_m']:.3f} |" for r in rows]
    (out / "allowance.md").write_text("\n".join(lines) + "\n")
    print(lines[2])
    return summary
