"""Dense certification of one trajectory: each hard limit found violated when it is, with the right figure."""

from __future__ import annotations

import numpy as np
import pytest

from uavplan import (
    BSplinePath,
    CruiseTimeLaw,
    LinearTimeLaw,
    MissionProblem,
    Resolution,
    Sphere,
    Trajectory,
    World,
    certify,
)

START, GOAL = np.array([0.0, 0.0, 1.0]), np.array([4.0, 0.0, 1.0])
RHO = 0.3


def line_trajectory(t_f: float, law=None, z_mid: float | None = None) -> Trajectory:
    """The straight line START -> GOAL (a quintic spline through collinear knots is the line itself)."""
    frac = np.linspace(0.0, 1.0, 5)
    vals = np.column_stack([START[None] + frac[:, None] * (GOAL - START)[None], np.zeros(5)])
    if z_mid is not None:
        vals[2, 2] = z_mid
    return Trajectory(BSplinePath(3), law or CruiseTimeLaw(RHO), vals, t_f)


def problem(*obstacles, **kw) -> MissionProblem:
    kw.setdefault("world", World.of(obstacles))
    return MissionProblem(start=tuple(START), goal=tuple(GOAL), **kw)


def test_clean_trajectory_is_certified():
    cert = certify(line_trajectory(12.0), problem(Sphere("ball", (2.0, 1.5, 1.0), 0.5)))
    assert cert.ok and cert.reasons == ()
    # closest approach at the line's point (2, 0, 1): 1.5 - 0.5 - 0.3 (safety radius), sampled exactly there
    assert cert.min_clearance_m == pytest.approx(0.7, abs=1e-9)
    # peak speed along x: D / t_f / (1 - rho), reached on the plateau
    assert cert.max_speed_mps[0] == pytest.approx(4.0 / 12.0 / (1 - RHO), rel=1e-9)
    assert cert.max_speed_mps[1] == pytest.approx(0.0, abs=1e-12)
    assert cert.boundary_position_error_m < 1e-9 and cert.boundary_velocity_error_mps == 0.0


def test_grazing_an_obstacle_fails_with_the_exact_clearance():
    # the line passes 0.75 m from the centre: 0.25 m from the surface, 0.05 m inside the 0.3 m safety radius
    cert = certify(line_trajectory(12.0), problem(Sphere("ball", (2.0, 0.75, 1.0), 0.5)))
    assert not cert.ok
    assert cert.min_clearance_m == pytest.approx(-0.05, abs=1e-9)
    assert cert.reasons == ("clearance -0.0500 m below the safety radius 0.3 m",)


def test_too_fast_fails_on_the_speed_limit():
    t_f = 2.5  # peak 4 / 2.5 / 0.7 = 2.29 m/s > 2 m/s
    cert = certify(line_trajectory(t_f), problem())
    assert not cert.ok
    assert cert.max_speed_mps[0] == pytest.approx(4.0 / t_f / (1 - RHO), rel=1e-9)
    assert any(r.startswith("speed along x 2.2857 m/s above the limit 2.0 m/s") for r in cert.reasons)
    # 4 m rest to rest in 2.5 s needs peak accelerations ~ 6.7 m/s^2, beyond thrust/weight 1.31
    assert cert.max_rotor_torque_nm > 0.05 or cert.min_rotor_torque_nm < 0.0
    assert any("rotor torque range" in r for r in cert.reasons)


def test_leaving_the_flight_volume_fails():
    world = World.of([], (-1.0, -1.0, 0.0), (5.0, 1.0, 1.5))
    traj = line_trajectory(12.0, z_mid=2.0)
    cert = certify(traj, problem(world=world))
    z = traj.flat_outputs(np.linspace(0.0, 12.0, 12001)).pos[:, 2]
    assert cert.max_bounds_excess_m == pytest.approx(z.max() - 1.5, abs=1e-6)  # grid within 1 ms of the peak
    assert any(r.startswith("leaves the flight volume by") for r in cert.reasons)


def test_linear_law_is_not_held_to_rest_unless_asked():
    traj = line_trajectory(12.0, law=LinearTimeLaw())  # flies through the ends at speed
    assert certify(traj, problem()).ok
    cert = certify(traj, problem(), rest_to_rest=True)
    assert not cert.ok and cert.boundary_velocity_error_mps > 0.1


def test_sample_spacing_is_refined_for_fast_flight():
    cert = certify(line_trajectory(3.0), problem(), resolution=Resolution(dt_s=0.05, max_spacing_m=0.01))
    assert cert.max_sample_spacing_m <= 0.01  # resampled finer than asked dt
    assert cert.dt_s < 0.05
