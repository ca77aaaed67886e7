"""The planner end to end on the paper mission (Table 2), checked again independently of the certificate."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest

from uavplan import (
    Airframe,
    DecompositionPSO,
    MaxIterations,
    MissionError,
    MissionProblem,
    ParameterError,
    PlannerSettings,
    Status,
    SVRTrajectory,
    minimize,
    vehicle_state,
)
from uavplan.planner import make_evaluator
from uavplan.scenarios import PAPER_OBSTACLES, paper_problem
from uavplan.seeding import inflated_sections, visibility_shortest_path

SAFETY = 0.3
DT = 1e-3


def dense(traj):
    t = np.arange(0.0, traj.t_f, DT)
    return t, traj.flat_outputs(np.append(t, traj.t_f))


def hand_clearance(pos: np.ndarray) -> np.ndarray:
    """Distance to the nearest paper obstacle, from the layout's numbers and textbook formulas."""
    d = []
    for o in PAPER_OBSTACLES:
        if hasattr(o, "center_xy_m"):  # infinite vertical cylinder: horizontal distance minus radius
            d.append(np.hypot(pos[:, 0] - o.center_xy_m[0], pos[:, 1] - o.center_xy_m[1]) - o.radius_m)
        else:  # sphere: Euclidean distance minus radius
            d.append(np.linalg.norm(pos - np.asarray(o.center_m), axis=1) - o.radius_m)
    return np.min(d, axis=0)


def test_paper_plan_is_certified(paper_plan):
    assert paper_plan.success and paper_plan.status is Status.CERTIFIED
    assert paper_plan.message == Status.CERTIFIED.message
    sel = paper_plan.selected
    assert sel is not None and sel.feasible and sel.certificate is not None and sel.certificate.ok
    assert sel.certificate.min_clearance_m >= 0.0 and sel.certificate.reasons == ()


def test_selected_plan_clears_every_obstacle(paper_plan):
    sel = paper_plan.selected
    _, fo = dense(sel.trajectory)
    clear = hand_clearance(fo.pos) - SAFETY
    assert clear.min() >= 0.0
    # the certificate samples on its own grid (spacing <= 1 ms): minima differ by at most |v| dt
    vmax = np.linalg.norm(fo.vel, axis=1).max()
    assert abs(clear.min() - sel.certificate.min_clearance_m) <= vmax * DT
    np.testing.assert_allclose(fo.pos[:, 2], 2.0, atol=1e-9)  # fixed altitude: every knot at z = 2 m
    lo, hi = np.array([-1.0, -1.0, 0.0]), np.array([7.0, 7.0, 4.0])
    assert np.all(fo.pos >= lo) and np.all(fo.pos <= hi)  # flight volume


def test_selected_plan_respects_speed_and_torque_limits(paper_plan):
    sel = paper_plan.selected
    _, fo = dense(sel.trajectory)
    assert np.abs(fo.vel).max(axis=0).max() <= 2.0  # per-axis v_max
    tau = vehicle_state(fo, Airframe()).rotor_torques_nm
    assert tau.min() >= 0.0 and tau.max() <= 0.05  # every rotor within [0, tau_max] at every millisecond


def test_selected_plan_starts_and_ends_at_rest_on_the_mission_poses(paper_plan):
    traj = paper_plan.selected.trajectory
    d = traj.derivatives([0.0, traj.t_f])
    assert np.linalg.norm(d[0, 0, :3] - [0.0, 0.0, 2.0]) < 1e-3
    assert np.linalg.norm(d[0, 1, :3] - [6.0, 6.0, 2.0]) < 1e-3
    assert np.linalg.norm(d[1, :, :3], axis=-1).max() < 1e-3


def test_selected_length_is_above_the_shortest_path_bound(paper_plan):
    """No collision-free path at z = 2 can be shorter than the 2-D shortest path around the obstacles' sections
    grown by the safety radius. The polygons are inscribed (vertices on the true circles), so the polygonal
    shortest path is itself a lower bound."""
    prob = paper_problem()
    polys = inflated_sections(prob.world, 2.0, SAFETY, quad_segs=32, circumscribe=False)
    _, bound = visibility_shortest_path(polys, (0.0, 0.0), (6.0, 6.0))
    assert math.isfinite(bound) and bound > math.hypot(6.0, 6.0)  # the obstacles force a detour
    sel = paper_plan.selected
    _, fo = dense(sel.trajectory)
    chords = np.linalg.norm(np.diff(fo.pos, axis=0), axis=1).sum()  # <= the true arc length
    assert chords >= bound
    # f1 is a trapezoid of the speed on the adaptive law's 64-sample dynamics grid (16 per ramp, 32 between, not
    # even): error ~ h^2 / 12 int |v''| dt with h <= 0.1 s, about 1e-5 relative; the millisecond chord sum falls
    # short of the arc length by ~ kappa^2 ds^2 / 24 ~ 1e-9 relative
    np.testing.assert_allclose(sel.objectives["length"], chords, rtol=5e-5)
    assert sel.objectives["time"] == sel.trajectory.t_f


def test_pareto_set_is_consistent(paper_plan):
    assert len(paper_plan.pareto_set) == 4  # one per subproblem
    for sol in paper_plan.pareto_set:
        assert set(sol.objectives) == {"length", "harshness", "time", "energy", "aging"}
        assert all(np.isfinite(v) and v >= 0 for v in sol.objectives.values())
        # the energy is at least hover energy 4 tau_h^2 t_f (see test_objectives), for every member
        tau_h = Airframe().hover_torque_nm
        assert sol.objectives["energy"] >= 4 * tau_h**2 * sol.objectives["time"] * (1 - 1e-6)


def test_same_seed_same_plan_and_different_seeds_differ(paper_plan, paper_plan_factory):
    again = paper_plan_factory(1)
    np.testing.assert_array_equal(again.selected.x, paper_plan.selected.x)
    assert again.selected.objectives == paper_plan.selected.objectives
    other = paper_plan_factory(2)
    assert not np.array_equal(other.selected.x, paper_plan.selected.x)


def test_bspline_method_is_certified(paper_plan_factory):
    res = paper_plan_factory(1, method="bspline")
    assert res.success and res.selected.certificate.ok
    assert res.settings["path"]["name"] == "bspline"
    _, fo = dense(res.selected.trajectory)
    assert (hand_clearance(fo.pos) - SAFETY).min() >= 0.0


# ---- bad input ------------------------------------------------------------------------------------------------
def paper_like(**kw) -> MissionProblem:
    base = paper_problem()
    args: dict[str, Any] = {"start": base.start, "goal": base.goal, "world": base.world, "fixed_altitude": True}
    args.update(kw)
    return MissionProblem(**args)


def test_negative_mass():
    with pytest.raises(ParameterError, match=r"The 'mass_kg' parameter of Airframe must be a float in the range "
                                             r"\[0\.01, 1000\.0\]\. Got -0\.65 instead\."):
        paper_like(airframe=Airframe(mass_kg=-0.65))


def test_non_increasing_svr_times():
    with pytest.raises(ParameterError, match="times must be strictly increasing"):
        SVRTrajectory().fit([0.0, 1.0, 0.5], np.zeros((3, 4)))


def test_goal_inside_an_obstacle():
    # (2.9, 3.7) is cyl_b's axis: 0.8 m inside its surface, 1.1 m inside the safety envelope
    with pytest.raises(MissionError, match=r"goal \(2\.9, 3\.7, 2\.0\) lies inside obstacle 'cyl_b' "
                                           r"\(clearance -1\.10 m with safety radius 0\.3 m\)"):
        paper_like(goal=(2.9, 3.7, 2.0))


def test_start_within_the_safety_radius_of_an_obstacle():
    # 0.2 m from sphere_e's surface (centre (4.8, 4.3, 2), radius 0.8): outside it, but inside the 0.3 m envelope
    with pytest.raises(MissionError, match=r"start \(4\.8, 5\.3, 2\.0\) lies inside obstacle 'sphere_e' "
                                           r"\(clearance -0\.10 m"):
        paper_like(start=(4.8, 5.3, 2.0), goal=(6.0, 6.0, 2.0))


def test_start_outside_the_flight_volume():
    with pytest.raises(MissionError, match=r"start \(-2\.0, 0\.0, 2\.0\) lies outside the flight volume "
                                           r"\(-1\.0, -1\.0, 0\.0\) \.\. \(7\.0, 7\.0, 4\.0\)"):
        paper_like(start=(-2.0, 0.0, 2.0))


def test_t_max_shorter_than_the_straight_line():
    # 6 m per axis at 2 m/s needs at least 3 s
    with pytest.raises(MissionError, match=r"t_max_s = 2 s is too short: covering 8\.485 m .* needs at least "
                                           r"3\.000 s"):
        paper_like(t_max_s=2.0)


def test_t_max_message_shows_plain_numbers():
    with pytest.raises(MissionError, match=r"per axis \(6\.0, 6\.0, 0\.0\) m"):
        paper_like(t_max_s=2.0)


def test_t_max_too_short_for_the_time_law():
    """3 s covers the line at v_max, but the cruise law peaks at 1 / 0.7 of the mean speed: t_f >= 4.286 s."""
    prob = paper_like(t_max_s=4.0)
    with pytest.raises(MissionError, match=r"t_max_s = 4 s is too short: .* needs t_f >= 4\.286 s"):
        minimize(prob, DecompositionPSO(n_particles=24, n_subproblems=4), MaxIterations(1),
                 planner=PlannerSettings(time_law="cruise"))
    # the adaptive laws' rate follows each candidate's own peak, so only the straight-line bound (3 s) applies;
    # the search box of t_f is [3, 4] s and every candidate's t_f lies in it
    ev = make_evaluator(prob, PlannerSettings())
    assert ev.space.t_f_bounds == (3.0, 4.0)
    x = ev.space.lower + np.random.default_rng(0).random((16, ev.space.n_dims)) * (ev.space.upper - ev.space.lower)
    t_f = ev.evaluate(x).objectives[:, 2]
    assert np.all((t_f >= 3.0) & (t_f <= 4.0))


def test_fixed_altitude_needs_one_altitude():
    with pytest.raises(MissionError, match=r"fixed_altitude needs start and goal at one altitude, got z = 2\.0 m and "
                                           r"3\.0 m"):
        paper_like(goal=(6.0, 6.0, 3.0))


def test_bad_planner_settings_and_seed():
    with pytest.raises(ParameterError, match=r"The 'method' parameter of PlannerSettings must be one of 'svr', "
                                             r"'bspline'\. Got 'rbf' instead\."):
        PlannerSettings(method="rbf")
    with pytest.raises(ParameterError, match=r"The 'seed' parameter of minimize must be an int in the range "
                                             r"\[0, inf\)\. Got -1 instead\."):
        minimize(paper_problem(), DecompositionPSO(n_particles=8, n_subproblems=2), MaxIterations(1), seed=-1)


def test_selected_is_the_best_certified_member_for_the_weighting(paper_plan):
    """Eq. 19 by hand on the normalised objectives (f - ideal) / (nadir - ideal): the selected plan has the
    smallest g among the feasible members that pass the dense certification."""
    from uavplan import OBJECTIVES, certify

    res = paper_plan
    lam = np.asarray(res.problem.weighting.preference)
    alpha = res.problem.weighting.alpha
    span = res.nadir - res.ideal
    assert np.all(span > 0)
    best_g, best = np.inf, None
    for sol in res.pareto_set:
        if not sol.feasible or not certify(sol.trajectory, res.problem).ok:
            continue
        dev = np.abs((np.array([sol.objectives[k] for k in OBJECTIVES]) - res.ideal) / span)
        g = alpha * np.max(lam * dev) + (1 - alpha) * np.sum(lam * dev**2)
        if g < best_g:
            best_g, best = g, sol
    assert best is not None
    np.testing.assert_array_equal(res.selected.x, best.x)


def test_via_point_is_passed_through_and_certified():
    """A via point is a fixed knot of the SVR path: the plan passes through it (exact interpolation)."""
    import dataclasses

    via = (3.5, 0.5, 2.0, 0.0)
    prob = dataclasses.replace(paper_problem(), via=(via,))
    res = minimize(prob, DecompositionPSO(n_particles=24, n_subproblems=4), MaxIterations(30), seed=0)
    assert res.success and res.selected.certificate.ok
    traj = res.selected.trajectory
    t = np.linspace(0.0, traj.t_f, 200001)
    gap = np.linalg.norm(traj.positions(t) - np.asarray(via[:3]), axis=-1).min()
    # the curve passes the knot exactly; the grid spacing (<= 0.1 ms at <= 2 m/s) bounds what sampling misses
    assert gap <= 2.0 * traj.t_f / 200000 * 2.0
    k = int(np.argmin(np.linalg.norm(traj.positions(t) - np.asarray(via[:3]), axis=-1)))
    assert np.linalg.norm(traj.derivatives([t[k]])[1, 0, :3]) > 0.2  # it flies through, it does not stop there


def test_every_document_says_via_points_are_passed_through():
    """Regression: missions/README.md and the mission schema called via points hover stops; the planner passes
    through them (above). One wording everywhere: passed through, not stopped at."""
    from pathlib import Path

    from uavplan.fleet.mission import mission_json_schema

    root = Path(__file__).resolve().parents[2]
    texts = {"missions/README.md": (root / "missions" / "README.md").read_text(),
             "README.md": (root / "README.md").read_text(),
             "schema": json.dumps(mission_json_schema())}
    for name, text in texts.items():
        assert "hover stop" not in text.lower(), name
    schema_via = mission_json_schema()["$defs"]["VehicleSpec"]["properties"]["via"]["description"]
    assert "passes through" in schema_via and "without stopping" in schema_via
    assert "not stopped at" in texts["missions/README.md"] and "not stop at" in texts["README.md"]


def test_via_point_inside_an_obstacle_is_rejected():
    import dataclasses

    with pytest.raises(MissionError, match=r"via\[0\] .* lies inside obstacle 'cyl_a'"):
        dataclasses.replace(paper_problem(), via=((1.8, 1.2, 2.0),))


def test_energy_budget_is_enforced_and_certified():
    """A budget below what the unconstrained plan uses makes the planner find a cheaper one (or none)."""
    import dataclasses

    algo, term = DecompositionPSO(n_particles=24, n_subproblems=4), MaxIterations(30)
    free = minimize(paper_problem(), algo, term, seed=0)
    used = free.selected.certificate.shaft_energy_j
    # the certificate's energy is the trapezoid integral of the rotor shaft power; the swarm's is the same
    # integral on its coarser grid: they agree to the quadrature error
    assert used == pytest.approx(free.selected.shaft_energy_j, rel=2e-3)
    tight = dataclasses.replace(paper_problem(), energy_budget_j=0.9 * used)
    res = minimize(tight, algo, term, seed=0)
    if res.success:
        assert res.selected.certificate.shaft_energy_j <= 0.9 * used
    else:
        assert res.selected is None
    hopeless = dataclasses.replace(paper_problem(), energy_budget_j=1.0)  # 1 J: not even one second of hover
    res = minimize(hopeless, algo, term, seed=0)
    assert not res.success and "energy_budget" in res.message
