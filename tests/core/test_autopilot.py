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


def test_corner_cut_enters_the_spatial_allowance():
    wp = np.array([[0.0, 0.0, 5.0], [5.0, 0.0, 5.0], [5.0, 5.0, 5.0]])
    path = fly(WaypointMission(wp, np.array([1.0, 1.0]), np.zeros(3), np.zeros(3)), MODEL)
    assert path.spatial_allowance_m == pytest.approx(0.35 + 0.5 * math.sin(math.pi / 4))


def _problem(world: World) -> MissionProblem:
    return MissionProblem(start=(0.0, 0.0, 5.0), goal=(20.0, 0.0, 5.0), world=world, safety_radius_m=0.3)


@pytest.mark.parametrize(("allowance", "ok"), [(0.0, True), (0.15, False)])
def test_certificate_inflates_the_safety_radius_by_the_allowance(allowance, ok):
    # a sphere whose surface the leg passes 0.35 m from: 0.3 m safety radius plus 0.1 m allowance do not fit
    world = World.of([Sphere("ball", (10.0, 1.35, 5.0), 1.0)], (-5.0, -5.0, 0.0), (25.0, 5.0, 10.0))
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
    # a right-angle turn at (10, 0): its cut (0.5 sin 45 deg = 0.35 m) applies within 0.5 m of the corner only; a
    # ball beside the first leg 0.5 m from it keeps 0.5 - 0.3 - 0.15 = 0.05 m and passes, where the uniform
    # inflation would have failed it
    wp = np.array([[0.0, 0.0, 5.0], [10.0, 0.0, 5.0], [10.0, 10.0, 5.0]])
    path = fly(WaypointMission(wp, np.array([1.0, 1.0]), np.zeros(3), np.zeros(3)),
               AutopilotModel(mission_tracking_allowance_m=0.15))
    world = World.of([Sphere("ball", (4.0, -1.5, 5.0), 1.0)], (-5.0, -5.0, 0.0), (15.0, 15.0, 10.0))
    problem = MissionProblem(start=(0.0, 0.0, 5.0), goal=(10.0, 10.0, 5.0), world=world, safety_radius_m=0.3)
    cert = certify_flown(path, problem)
    assert cert.ok and cert.min_clearance_m == pytest.approx(0.05, abs=2e-3)
    # the same ball beside the corner is judged with the cut: 0.5 - 0.3 - 0.15 - 0.354 < 0
    near = World.of([Sphere("ball", (10.0, -1.5, 5.0), 1.0)], (-5.0, -5.0, 0.0), (15.0, 15.0, 10.0))
    assert not certify_flown(path, MissionProblem(start=(0.0, 0.0, 5.0), goal=(10.0, 10.0, 5.0), world=near,
                                                  safety_radius_m=0.3)).ok
