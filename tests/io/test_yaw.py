"""Yaw is an angle on the circle: goals at 180 and -180 degrees are one heading, a leg turns the shorter way unless
the mission asks for a direction, and every export carries the turn that was planned and certified."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavplan import DecompositionPSO, MaxIterations, MissionProblem, World, certify, minimize
from uavplan.autopilot import AutopilotModel, timed_mission
from uavplan.frames import Origin
from uavplan.io.mavlink import mission_items, write_setpoints
from uavplan.io.messages import plan_payload
from uavplan.waypoints import plan_waypoints

SWARM = DecompositionPSO(n_particles=24, n_subproblems=4)


def _hop(goal_yaw: float, turn: str | None = None, length_m: float = 6.0) -> MissionProblem:
    return MissionProblem(start=(0.0, 0.0, 2.0, 0.0), goal=(length_m, 0.0, 2.0, goal_yaw),
                          world=World.of([], (-3.0, -3.0, 0.0), (length_m + 3.0, 3.0, 4.0)), t_max_s=30.0,
                          yaw_turns=() if turn is None else (turn,))


def _net_turn(traj) -> float:
    yaw = traj.derivatives([0.0, traj.t_f])[0, :, 3]
    return float(yaw[1] - yaw[0])


@pytest.mark.parametrize(("goal_deg", "turn_deg"), [(180.0, 180.0), (-180.0, 180.0), (200.0, -160.0), (360.0, 0.0)])
def test_a_half_turn_or_more_plans_whichever_way_the_angle_is_written(goal_deg, turn_deg):
    """Regression: start yaw 0, goal yaw 180 deg was always infeasible ("boundary 6.28"): the route's yaw was
    unwrapped to -pi but the boundary term compared it with the raw goal +pi. The turn is the shorter one; a half
    turn goes counter-clockwise."""
    res = minimize(_hop(math.radians(goal_deg)), SWARM, MaxIterations(30), seed=0)
    assert res.success, res.message
    assert abs(_net_turn(res.selected.trajectory) - math.radians(turn_deg)) < 1e-3


def test_turn_angle_is_the_shorter_way_unless_a_direction_is_asked():
    from uavplan.problem import turn_angle, wrap_angle

    assert turn_angle(0.0, math.pi) == pytest.approx(math.pi)  # a tie goes counter-clockwise
    assert turn_angle(0.0, -math.pi) == pytest.approx(math.pi)
    assert turn_angle(math.radians(170), math.radians(-170)) == pytest.approx(math.radians(20))
    assert turn_angle(0.0, math.radians(-90), "counterclockwise") == pytest.approx(math.radians(270))
    assert turn_angle(0.0, math.radians(90), "clockwise") == pytest.approx(math.radians(-270))
    assert turn_angle(0.0, 2 * math.pi, "clockwise") == pytest.approx(0.0)
    np.testing.assert_allclose(wrap_angle([math.pi, -math.pi, 3 * math.pi, 0.1]), [math.pi, math.pi, math.pi, 0.1])


def test_a_one_way_turn_is_planned_certified_and_exported_that_way(tmp_path):
    """0 deg to -90 deg counter-clockwise is a 270 deg left turn: the plan turns +3 pi / 2; a trajectory that turns
    the short way is refused by the certificate; every export shows the left turn (heading steps < 180 deg)."""
    from uavplan.problem import wrap_angle

    problem = _hop(math.radians(-90.0), "counterclockwise")
    res = minimize(problem, SWARM, MaxIterations(30), seed=1)
    assert res.success, res.message
    traj = res.selected.trajectory
    assert _net_turn(traj) == pytest.approx(1.5 * math.pi, abs=1e-3)
    short = minimize(_hop(math.radians(-90.0)), SWARM, MaxIterations(30), seed=1).selected.trajectory
    assert _net_turn(short) == pytest.approx(-0.5 * math.pi, abs=1e-3)
    refused = certify(short, problem)
    assert not refused.ok and any("boundary yaw error" in r for r in refused.reasons)

    def replayed_turn(headings_rad: np.ndarray) -> float:  # how an autopilot turns through them: shorter way each
        return float(np.sum(wrap_angle(np.diff(headings_rad))))

    wp, times, yaw_kept = plan_waypoints(traj, 0.25)
    model = AutopilotModel()
    items = mission_items(timed_mission(wp, times, yaw_kept, problem.v_max_mps, model), Origin(46.6, 14.2, 446.0),
                          acceptance_radius_m=model.acceptance_radius_m)
    heading_ned = np.radians([it.params[3] for it in items if it.command in (16, 22)])
    assert np.all(np.abs(wrap_angle(np.diff(heading_ned))) < math.pi - 1e-6)
    assert replayed_turn(-heading_ned) == pytest.approx(1.5 * math.pi, abs=1e-2)  # NED heading is clockwise
    payload = plan_payload(site="s", mission_id="m", vehicle="v", airframe="table1", objectives={}, trajectory=traj,
                           origin=Origin(46.6, 14.2, 446.0), mission_items=items, certified=True)
    yaw = np.array([s[4] for s in payload["samples"]])
    assert np.all((yaw > -math.pi) & (yaw <= math.pi))
    assert replayed_turn(yaw) == pytest.approx(1.5 * math.pi, abs=1e-2)
    from pymavlink import mavutil

    write_setpoints(tmp_path / "v.tlog", traj, Origin(46.6, 14.2, 446.0), start_at_us=1_777_627_800_000_000,
                    target_system=1, rate_hz=20.0)
    log = mavutil.mavlink_connection(str(tmp_path / "v.tlog"))
    ned = []
    while (m := log.recv_match(type="SET_POSITION_TARGET_LOCAL_NED")) is not None:
        ned.append(m.yaw)
    assert replayed_turn(-np.asarray(ned)) == pytest.approx(1.5 * math.pi, abs=1e-2)
