"""Hard sites (missions/hard, benchmarked by tools/bench/hardsites on 10 seeds): a quick subset, and the short-hop
and infeasibility regressions of issue 13."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from uavplan import Airframe, DecompositionPSO, MaxIterations, MissionProblem, World, minimize

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')

ROOT = Path(__file__).resolve().parents[2]


def test_the_search_box_of_a_short_hop_is_sized_to_the_hop_not_the_site():
    """Regression: a 2.6 m hop on a 200 x 110 x 40 m site searched its waypoints in the whole site (and looped
    17.7 m with t_max 20 s). The box now grows by half the route + 2 m + two safety radii, and reaches out to
    hold the obstacles near it."""
    from uavplan import Box

    world = World.of([], (-100, -55, 0), (100, 55, 40))
    hop = MissionProblem(start=(0, 0, 5, 0), goal=(2.6, 0, 5, math.pi), world=world, t_max_s=20.0)
    lo, hi = hop.waypoint_bounds()
    grow = 0.5 * 2.6 + 2.0 + 0.6
    np.testing.assert_allclose(lo, [-grow, -grow, 5 - grow])
    np.testing.assert_allclose(hi, [2.6 + grow, grow, 5 + grow])
    near = World.of([Box("shed", (1.3, 6.0, 2.0), (4.0, 3.0, 4.0))], (-100, -55, 0), (100, 55, 40))
    lo2, hi2 = MissionProblem(start=(0, 0, 5, 0), goal=(2.6, 0, 5, 0), world=near).waypoint_bounds()
    assert hi2[1] == pytest.approx(7.5 + 0.3 + 1.0) and lo2[2] == 0.0  # the shed with its clearance, to the ground
    res = minimize(hop, DecompositionPSO(n_particles=24, n_subproblems=4), MaxIterations(40), seed=0)
    assert res.success
    p = res.selected.trajectory.positions(np.linspace(0.0, res.selected.trajectory.t_f, 2001))
    assert np.all((p >= lo - 1e-9) & (p <= hi + 1e-9))


def test_an_infeasible_turn_names_t_max_and_the_number_and_the_relaxed_variant_plans():
    """Regression: a heavy airframe's half turn in the default time was refused with "torque 0.000828", which does
    not say that t_max binds or what to change. The message now names t_max_s and the floor it must reach; a
    mission with t_max_s raised past it plans."""
    heavy = Airframe(mass_kg=0.8, name="heavy")  # 2.5 mN m of rotor torque above hover
    world = World.of([], (-20, -20, 0), (20, 20, 20))
    turn = dict(start=(0, 0, 5, 0), goal=(2.6, 0, 5, -math.pi), world=world, airframe=heavy)
    res = minimize(MissionProblem(**turn), DecompositionPSO(n_particles=24, n_subproblems=4), MaxIterations(40),
                   seed=0)
    assert not res.success
    m = re.search(r"rotor torque needs t_max_s >= ([0-9.]+) s for this turn of 180 deg in level flight \(t_max_s is "
                  r"10.2 s", res.message)
    assert m, res.message
    floor = float(m.group(1))
    # the floor by hand: yaw flown as pi s(tau), |s''| peaks at 1 / (1 - rho) max R' / rho with the degree-7
    # smoothstep's max R' = 35 / 16 (rho = 0.3); the yaw moment at hover thrust is at most 4 (0.99 tau_max - tau_h)
    m_max = 4 * (0.99 * 0.05 - heavy.hover_torque_nm)
    s2 = (1 / 0.7) * (35 / 16) / 0.3
    assert floor == pytest.approx(math.sqrt(heavy.izz_kg_m2 * math.pi * s2 / m_max), rel=0.03)
    relaxed = minimize(MissionProblem(**turn, t_max_s=math.ceil(floor)), DecompositionPSO(n_particles=24,
                       n_subproblems=4), MaxIterations(40), seed=0)
    assert relaxed.success, relaxed.message


def test_an_infeasible_vehicle_is_escalated_and_every_attempt_reported(tmp_path):
    """Regression: an infeasible swarm result was never retried. Now four attempts (new seed, more iterations, a
    wider search) run before exit 1, and summary.json lists each."""
    import yaml

    doc = yaml.safe_load((ROOT / "missions" / "paper.yaml").read_text())
    doc["obstacles"] = [{"name": "wall", "box": {"center_m": [3.0, 3.0, 2.0], "size_m": [0.5, 30.0, 10.0],
                                                  "yaw_deg": 45.0}}]
    doc["planner"] = {"particles": 16, "subproblems": 4, "iterations": 10}
    (tmp_path / "walled.yaml").write_text(yaml.safe_dump(doc))
    proc = subprocess.run([sys.executable, "-m", "uavplan.fleet.cli", "plan", str(tmp_path / "walled.yaml"), "-o",
                           str(tmp_path / "out"), "--no-publish"], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path)
    assert proc.returncode == 1
    v = json.loads((tmp_path / "out" / "summary.json").read_text())["vehicles"][0]
    log = v["attempt_log"]
    assert [a["attempt"] for a in log] == [1, 2, 3, 4] and v["attempts"] == 4
    assert [a["iterations"] for a in log] == [10, 20, 20, 30] and log[3]["particles"] == 24
    assert log[2]["search_scale"] == 3.0 and log[2]["waypoints"] == log[0]["waypoints"] + 2
    assert all(a["status"] == "INFEASIBLE" for a in log)
    assert "after 4 attempts" in v["message"] and "obstacle 'wall'" in v["message"]


@pytest.mark.parametrize("site", ["over_wall", "under_bridge"])
def test_quick_hard_sites_plan_as_expected(site, tmp_path, monkeypatch):
    """The quick subset of tools/bench/hardsites: over a wall spanning the site (the only way is over; 3 of 10
    seeds used to exit 1) and under a bridge whose deck reaches the fence's ceiling."""
    from tools.bench.hardsites import plan_site

    monkeypatch.setenv("UAVPLAN_CACHE", str(tmp_path))
    r = plan_site(site, 0)
    assert all(v["ok"] for v in r["vehicles"]), r["vehicles"]
    assert r["success"]
