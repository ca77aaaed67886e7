"""The certificate's separation from other vehicles' plans: measured nearest first from bounds of the movers'
tabulations, the same margin as every mover measured at every sample."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from uavplan import MissionProblem, World
from uavplan.certificate import certify
from uavplan.problem import MovingObstacle
from uavplan.trajectory import AdaptiveTimeLaw, SVRPath, Trajectory


def _line(a, b, t_f: float) -> Trajectory:
    knots = np.linspace(np.append(a, 0.0), np.append(b, 0.0), 5)
    return Trajectory(SVRPath(3), AdaptiveTimeLaw(0.3, (0.0,) * 8), knots, t_f)


def _every_mover(traj: Trajectory, problem: MissionProblem, t: np.ndarray) -> float:
    """The margin from every mover at every sample, and from its approach to the goal after t_f (10 ms)."""
    p = traj.positions(t)
    out = np.inf
    for mo in problem.moving_obstacles:
        out = min(out, float((np.linalg.norm(p - mo.positions(t), axis=-1) - mo.separation_m).min()))
        out = min(out, float(mo.suffix_min_distance(problem.goal[:3], [traj.t_f])[0]) - mo.separation_m)
    return out


@pytest.mark.parametrize("seed", range(4))
def test_separation_margin_equals_every_mover_measured(seed):
    """Thirty other vehicles: crossing the route at about the same time, crossing it much later or earlier, far
    away, and flying through the goal after this vehicle has landed there: the certificate's separation margin
    equals the smallest over every mover and sample."""
    rng = np.random.default_rng(seed)
    world = World.of([], (-40.0, -40.0, 0.0), (80.0, 40.0, 20.0))
    start, goal = np.array([0.0, 0.0, 5.0]), np.array([40.0, 0.0, 5.0])
    traj = _line(start, goal, 12.0)
    movers = []
    for k in range(30):
        kind = k % 3
        if kind == 0:  # across the route
            x = rng.uniform(5.0, 35.0)
            a, b = (x, -30.0, rng.uniform(3.0, 7.0)), (x + rng.uniform(-5, 5), 30.0, rng.uniform(3.0, 7.0))
        elif kind == 1:  # far away
            a, b = (rng.uniform(-30, 70), 35.0, 15.0), (rng.uniform(-30, 70), 38.0, 15.0)
        else:  # through the goal, after this vehicle has arrived
            a, b = goal + (0.0, -25.0, rng.uniform(-1, 1)), goal + (0.0, 25.0, rng.uniform(-1, 1))
        movers.append(MovingObstacle(f"m{k}", _line(np.asarray(a), np.asarray(b), rng.uniform(6.0, 40.0)),
                                     rng.uniform(0.6, 1.5)))
    problem = MissionProblem(start=(*start, 0.0), goal=(*goal, 0.0), world=world, name="crossings",
                             moving_obstacles=tuple(movers))
    cert = certify(traj, problem)
    got = cert.check("separation")
    t = np.linspace(0.0, traj.t_f, int(np.ceil(traj.t_f / 1e-3)) + 1)
    want = _every_mover(traj, problem, t)
    assert got.margin_m == want
    assert got.ok == (want >= 0)
    # and with only the far movers (nobody near: the bounds keep growing until the nearest is measured)
    far = replace(problem, moving_obstacles=tuple(movers[1::3]))
    assert certify(traj, far).check("separation").margin_m == _every_mover(traj, far, t)
