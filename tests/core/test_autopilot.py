"""The autopilot model of a flown waypoint mission, against closed-form kinematics, and its certificate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavplan import MissionProblem, Sphere, World
from uavplan.autopilot import AutopilotModel, WaypointMission, certify_flown, fly, timed_mission
from uavplan.errors import ParameterError

MODEL = AutopilotModel()


def _line(length: float, speed: float) -> WaypointMission:
    wp = np.array([[0.0, 0.0, 5.0], [length, 0.0, 5.0]])
    return WaypointMission(wp, np.array([speed]), np.zeros(2), np.zeros(2))


def test_one_leg_is_a_trapezoid():
    # rest to rest over L at v with acceleration a: L / v + v / a (reached cruise), the climb likewise
    path = fly(_line(20.0, 1.5), MODEL, launch_s=-10.0)
    a = MODEL.acceleration_mps2
    assert path.waypoint_times_s[-1] == pytest.approx(20.0 / 1.5 + 1.5 / a, abs=1e-9)
    assert MODEL.climb_time_s(5.0) == pytest.approx(5.0 / 1.0 + 1.0 / a, abs=1e-12)
    # halfway through the leg the vehicle is at the midpoint (the profile is symmetric)
    np.testing.assert_allclose(path.positions(0.5 * path.waypoint_times_s[-1]), [10.0, 0.0, 5.0], atol=1e-9)
    # on the ground before the launch, at the start while the delay runs, on the ground after touchdown
    np.testing.assert_allclose(path.positions(-11.0), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(path.positions(-0.1), [0.0, 0.0, 5.0], atol=1e-12)
    np.testing.assert_allclose(path.positions(path.t_f + 1.0), [20.0, 0.0, 0.0], atol=1e-9)
    assert path.t_f == pytest.approx(path.waypoint_times_s[-1] + 5.0 / MODEL.landing_speed_mps
                                     + MODEL.landing_speed_mps / a, abs=1e-9)


def test_a_short_leg_never_reaches_its_speed():
    # 0.5 m at 2 m/s with a = 2: a triangle, peak sqrt(a L) = 1 m/s, time 2 sqrt(L / a) = 1 s
    path = fly(_line(0.5, 2.0), MODEL, launch_s=-10.0)
    assert path.waypoint_times_s[-1] == pytest.approx(1.0, abs=1e-9)


def test_timed_mission_passes_every_waypoint_at_its_time(rng):
    pts = np.cumsum(rng.uniform(1.0, 4.0, (8, 3)) * [1, 1, 0.1], axis=0)
    dist = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    times = np.concatenate([[0.0], np.cumsum(dist / rng.uniform(0.6, 1.2, 7))])
    mission = timed_mission(pts, times, np.zeros(8), (2.0, 2.0, 2.0), MODEL)
    path = fly(mission, MODEL)
    np.testing.assert_allclose(path.waypoint_times_s, times, atol=1e-6)
    np.testing.assert_allclose(path.positions(times), pts, atol=1e-6)
    # and no commanded speed exceeds the per-axis limits
    d = np.abs(np.diff(pts, axis=0)) / dist[:, None]
    assert np.all(d * mission.speeds_mps[:, None] <= 2.0 + 1e-9)


def test_timed_mission_is_late_only_where_the_speed_limit_binds():
    pts = np.array([[0.0, 0.0, 5.0], [10.0, 0.0, 5.0], [20.0, 0.0, 5.0]])
    times = np.array([0.0, 2.0, 20.0])  # the first leg would need 5 m/s
    mission = timed_mission(pts, times, np.zeros(3), (2.0, 2.0, 2.0), MODEL)
    assert mission.speeds_mps[0] == pytest.approx(2.0)
    path = fly(mission, MODEL)
    assert path.waypoint_times_s[1] == pytest.approx(10.0 / 2.0 + 2.0 / 2.0 / 2.0, abs=1e-9)  # ramp: v / (2a) late
    assert path.waypoint_times_s[2] == pytest.approx(20.0, abs=1e-6)  # and catches up with the plan's clock


def _peak(w: float, z: float) -> float:
    """The largest lag (m per m/s) of a linear loop of natural frequency w and damping z after a velocity step:
    its impulse response e^(-z w t) sin(wd t) / wd at its first maximum, tan(wd t) = wd / (z w)."""
    wd = w * math.sqrt(1 - z * z)
    t = math.atan2(wd, z * w) / wd
    return math.exp(-z * w * t) * math.sin(wd * t) / wd


def _turn(theta_deg: float, speed: float, first_m: float = 20.0) -> WaypointMission:
    th = math.radians(theta_deg)
    wp = np.array([[0.0, 0.0, 5.0], [first_m, 0.0, 5.0], [first_m + 10 * math.cos(th), 10 * math.sin(th), 5.0]])
    return WaypointMission(wp, np.array([speed, speed]), np.zeros(3), np.zeros(3))


def test_a_turn_widens_the_allowance_by_the_loops_lag():
    # a 45 deg turn passed at 1 m/s changes the velocity by 2 sin(22.5 deg) m/s; the loop lags by that times its
    # peak response, more than the corner cut 0.5 sin(22.5 deg)
    path = fly(_turn(45.0, 1.0), MODEL)
    dv = 2 * math.sin(math.radians(22.5))
    lag = dv * _peak(MODEL.loop_frequency_radps, MODEL.loop_damping)
    assert MODEL.response_peak_s == pytest.approx(_peak(1.41, 0.4), rel=1e-6)
    assert path.turn_excursion_m == pytest.approx(lag, rel=1e-3)  # sampled every 20 ms
    after = path.allowance_at_arc(np.linspace(path.arc_m[2], path.arc_m[3] - 1.0, 500))
    assert after.max() == pytest.approx(0.15 + lag, rel=1e-3)
    # before the turn (beyond the start's overshoot and the acceptance radius) only the straight-leg allowance
    corner = path.arc_m[2]
    assert path.allowance_at_arc(corner - 2.0) == pytest.approx(0.15)
    assert float(path.allowance_at_arc(corner + 1.0)) > 0.15 + 0.5 * lag
    # a slow leg needs less room: the lag is linear in the pass speed
    slow = fly(_turn(45.0, 0.5), MODEL)
    assert slow.turn_excursion_m == pytest.approx(0.5 * lag, rel=1e-3)


def test_a_curve_through_dense_waypoints_lags_by_its_centripetal_acceleration():
    # 90 deg of a 6 m circle through waypoints 0.1 m apart at 1 m/s: the excursions of the many small turns add
    # up; a linear loop's steady lag behind a circle is a_c / w^2 (a_c = u^2 / r), which the model may not
    # undercut; it may exceed it by the negative lobes of the loop's response, which it counts as positive: each
    # lobe is r = exp(-z pi / sqrt(1 - z^2)) of the one before, so |h| integrates to (1 + r) / (1 - r) times h
    ang = np.linspace(0.0, math.pi / 2, 95)
    arc = np.column_stack([6 * np.sin(ang), 6 * (1 - np.cos(ang)), np.full(ang.size, 5.0)])
    wp = np.vstack([[-20.0, 0.0, 5.0], arc, arc[-1] + [0.0, 20.0, 0.0]])
    path = fly(WaypointMission(wp, np.full(len(wp) - 1, 1.0), np.zeros(len(wp)), np.zeros(len(wp))), MODEL)
    steady = 1.0 / 6.0 / MODEL.loop_frequency_radps ** 2
    z = MODEL.loop_damping
    r = math.exp(-z * math.pi / math.sqrt(1 - z * z))
    assert steady <= path.turn_excursion_m <= (1 + r) / (1 - r) * steady * 1.01  # 1 %: the 20 ms sampling


def test_a_turn_the_navigator_cannot_sequence_is_refused_and_timed_missions_slow_before_it():
    # 90 deg at 1.5 m/s: a lag of 2.1 x 0.43 = 0.9 m, beyond the 0.5 m acceptance radius
    world = World.of([], (-5.0, -5.0, 0.0), (40.0, 20.0, 10.0))
    problem = MissionProblem(start=(0.0, 0.0, 5.0), goal=(20.0, 10.0, 5.0), world=world, safety_radius_m=0.3)
    cert = certify_flown(fly(_turn(90.0, 1.5), MODEL), problem)
    assert not cert.ok and "more than the acceptance radius 0.5 m" in cert.reasons[0]
    assert min(cert.segment_margins_m) < 0
    # timed to the same waypoints, the leg into the turn is slowed so that the turn alone stays within it
    wm = _turn(90.0, 1.5)
    timed = timed_mission(wm.waypoints_m, np.array([0.0, 20 / 1.5, 30 / 1.5]), np.zeros(3), (2.0, 2.0, 2.0), MODEL)
    assert timed.speeds_mps[0] <= MODEL.max_turn_speed_change_mps / (2 * math.sin(math.pi / 4)) + 1e-9
    assert fly(timed, MODEL).turn_excursion_m <= MODEL.acceptance_radius_m + 1e-9


def test_a_stop_overshoots_by_the_brakes_lag():
    # the last waypoint, reached from 1.5 m/s: min(u tau, a tau^2) beyond it, not before its acceptance radius
    path = fly(_line(20.0, 1.5), MODEL)
    tau = _peak(1.41, 0.4)
    over = min(1.5 * tau, 2.0 * tau * tau)
    goal = path.arc_m[2]
    assert path.allowance_at_arc(goal) == pytest.approx(0.15 + over)
    assert path.allowance_at_arc(goal - 0.6) == pytest.approx(0.15)


def test_a_hold_at_the_start_delays_the_mission():
    held = WaypointMission(np.array([[0.0, 0.0, 5.0], [20.0, 0.0, 5.0]]), np.array([1.5]), np.zeros(2),
                           np.array([3.0, 0.0]))
    a, b = fly(_line(20.0, 1.5), MODEL, launch_s=-10.0), fly(held, MODEL, launch_s=-10.0)
    assert b.waypoint_times_s[0] == pytest.approx(3.0)
    np.testing.assert_allclose(b.waypoint_times_s - 3.0, a.waypoint_times_s, atol=1e-9)
    np.testing.assert_allclose(b.positions(np.array([2.9])), [[0.0, 0.0, 5.0]], atol=1e-12)  # still waiting


def _problem(world: World) -> MissionProblem:
    return MissionProblem(start=(0.0, 0.0, 5.0), goal=(20.0, 0.0, 5.0), world=world, safety_radius_m=0.3)


@pytest.mark.parametrize(("allowance", "ok"), [(0.0, True), (0.15, False)])
def test_certificate_inflates_the_safety_radius_by_the_allowance(allowance, ok):
    # a sphere whose surface the leg passes 0.35 m from (mid-leg: beyond the start's and the goal's overshoots):
    # 0.3 m safety radius plus 0.15 m allowance do not fit
    world = World.of([Sphere("ball", (14.0, 1.35, 5.0), 1.0)], (-5.0, -5.0, 0.0), (25.0, 5.0, 10.0))
    model = AutopilotModel(mission_tracking_allowance_m=allowance)
    cert = certify_flown(fly(_line(20.0, 1.5), model), _problem(world))
    assert cert.ok is ok
    assert cert.min_clearance_m == pytest.approx(0.35 - 0.3 - allowance, abs=2e-3)  # samples 1.75 cm apart
    if not ok:
        assert cert.binding == "ball" and "safety radius 0.45" in cert.reasons[0]


def test_certificate_checks_the_climb_and_the_commanded_speeds():
    # a ball under the start: the take-off climbs through it
    world = World.of([Sphere("ball", (0.0, 0.0, 2.0), 0.5)], (-5.0, -5.0, 0.0), (25.0, 5.0, 10.0))
    cert = certify_flown(fly(_line(20.0, 1.5), MODEL), _problem(world))
    assert not cert.ok and cert.binding == "ball"
    fast = certify_flown(fly(_line(20.0, 2.5), MODEL), _problem(World.of([], (-5, -5, 0), (25, 5, 10))))
    assert not fast.ok and "along x 2.500 m/s above the limit 2.0" in fast.reasons[0]


def test_model_ranges_are_declared():
    with pytest.raises(ParameterError, match="acceleration_mps2"):
        AutopilotModel(acceleration_mps2=0.0)


def test_a_corner_cut_counts_only_near_its_corner():
    # a right-angle turn at (10, 0) passed at 0.3 m/s: its cut (0.5 sin 45 deg = 0.35 m) applies within 0.5 m of
    # the corner only; a ball beside the first leg 0.5 m from it keeps 0.5 - 0.3 - 0.15 = 0.05 m and passes,
    # where an inflation by the cut everywhere would have failed it
    wp = np.array([[0.0, 0.0, 5.0], [10.0, 0.0, 5.0], [10.0, 10.0, 5.0]])
    path = fly(WaypointMission(wp, np.array([0.3, 0.3]), np.zeros(3), np.zeros(3)), MODEL)
    world = World.of([Sphere("ball", (6.0, -1.5, 5.0), 1.0)], (-5.0, -5.0, 0.0), (15.0, 15.0, 10.0))
    problem = MissionProblem(start=(0.0, 0.0, 5.0), goal=(10.0, 10.0, 5.0), world=world, safety_radius_m=0.3)
    cert = certify_flown(path, problem)
    assert cert.ok and cert.min_clearance_m == pytest.approx(0.05, abs=2e-3)
    # the same ball beside the corner is judged with the cut: 0.5 - 0.3 - 0.15 - 0.354 < 0
    near = World.of([Sphere("ball", (10.0, -1.5, 5.0), 1.0)], (-5.0, -5.0, 0.0), (15.0, 15.0, 10.0))
    assert not certify_flown(path, MissionProblem(start=(0.0, 0.0, 5.0), goal=(10.0, 10.0, 5.0), world=near,
                                                  safety_radius_m=0.3)).ok


def test_the_flight_volume_holds_between_the_take_off_and_landing_columns():
    # a volume whose floor is 1.5 m above the ground: the columns cross it, the flight between stays in it
    world = World.of([], (-5.0, -5.0, 1.5), (25.0, 5.0, 10.0))
    cert = certify_flown(fly(_line(20.0, 1.5), MODEL), _problem(world))
    assert cert.ok, cert.reasons
    low = WaypointMission(np.array([[0.0, 0.0, 5.0], [10.0, 0.0, 1.0], [20.0, 0.0, 5.0]]), np.array([1.0, 1.0]),
                          np.zeros(3), np.zeros(3))
    below = certify_flown(fly(low, MODEL), _problem(world))
    assert not below.ok and "leaves the flight volume by 0.500 m" in below.reasons[0]
    # an obstacle in the landing column is found (and one in the take-off column: the test above)
    post = World.of([Sphere("post", (20.0, 0.0, 1.0), 0.5)], (-5.0, -5.0, 1.5), (25.0, 5.0, 10.0))
    landing = certify_flown(fly(_line(20.0, 1.5), MODEL), _problem(post))
    assert not landing.ok and landing.binding == "post" and landing.segment_margins_m[-1] < 0


def test_a_stop_leaves_room_for_a_jerk_limited_brake():
    # entering the last leg at 2 m/s: braking at a = 2 from 2 m/s takes 1 m, and each of the S-curve's changes of
    # acceleration a / j = 0.5 s at about 2 m/s: 2 m in all; a 1.5 m leg is 0.5 m short
    wp = np.array([[0.0, 0.0, 5.0], [20.0, 0.0, 5.0], [21.5, 0.0, 5.0]])
    fast = WaypointMission(wp, np.array([2.0, 2.0]), np.zeros(3), np.zeros(3))
    path = fly(fast, MODEL)
    assert path.brake_shortfall_m[-1] == pytest.approx(2.0 ** 2 / (2 * 2.0) + 2.0 * 2.0 / 4.0 - 1.5, abs=1e-9)
    world = World.of([], (-5.0, -5.0, 0.0), (30.0, 5.0, 10.0))
    problem = MissionProblem(start=(0.0, 0.0, 5.0), goal=(21.5, 0.0, 5.0), world=world, safety_radius_m=0.3)
    cert = certify_flown(path, problem)
    assert not cert.ok and any("needs 0.50 m more than its leg" in r for r in cert.reasons)
    # timed to the same waypoints, the leg before enters the last one no faster than its brake fits: u with
    # u^2 / (2 a) + u a / j = 1.5 m, 1.56 m/s
    timed = timed_mission(wp, np.array([0.0, 10.5, 11.3]), np.zeros(3), (2.0, 2.0, 2.0), MODEL)
    entry = 2.0 * (-0.5 + math.sqrt(0.25 + 1.5))
    assert timed.speeds_mps[0] == pytest.approx(entry, rel=1e-6)
    flown = fly(timed, MODEL)
    assert flown.brake_shortfall_m[-1] <= 1e-6 and certify_flown(flown, problem).ok


def test_no_leg_slows_down_more_than_the_timing_allowance_covers():
    # from 1.5 m/s to 0.1 m/s: a jerk-limited autopilot sheds the speed a / j = 0.5 s late, 0.7 m ahead of the
    # model, which a 1 s timing allowance covers at 0.1 m/s for 0.1 m only; the slowest it may fly is
    # 1.5 x 0.5 / (1 + 0.5) = 0.5 m/s
    assert MODEL.slowest_after_mps(1.5) == pytest.approx(0.5)
    wp = np.array([[0.0, 0.0, 5.0], [20.0, 0.0, 5.0], [22.0, 0.0, 5.0], [30.0, 0.0, 5.0]])
    world = World.of([], (-5.0, -5.0, 0.0), (35.0, 5.0, 10.0))
    problem = MissionProblem(start=(0.0, 0.0, 5.0), goal=(30.0, 0.0, 5.0), world=world, safety_radius_m=0.3)
    creep = WaypointMission(wp, np.array([1.5, 0.1, 1.0]), np.zeros(4), np.zeros(4))
    cert = certify_flown(fly(creep, MODEL), problem)
    assert not cert.ok and any("slows down to 0.10 m/s" in r for r in cert.reasons)
    # a plan that creeps over those 2 m for 20 s: the mission is early there rather than ahead of its model
    timed = timed_mission(wp, np.array([0.0, 20 / 1.5 + 0.375, 34.0, 42.0]), np.zeros(4), (2.0, 2.0, 2.0), MODEL)
    assert timed.speeds_mps[1] == pytest.approx(0.5, abs=0.02)
    assert certify_flown(fly(timed, MODEL), problem).ok
