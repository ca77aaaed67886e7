"""A constraint the project does not have, defined and registered here alone: the swarm avoids it, the certificate
refuses a plan that breaks it, and the infeasibility message names it (no other file knows about it)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from uavplan import Box, DecompositionPSO, MaxIterations, MissionProblem, PlannerSettings, World, certify, minimize
from uavplan.checks import CheckResult
from uavplan.planner import Status
from uavplan.problem import Constraint, DenseTrace, Infeasibility, SwarmSamples


class AltitudeBand(Constraint):
    """The vehicle's centre between ``low_m`` and ``high_m`` (ENU z) at every instant."""

    name = "altitude band"
    columns = ("altitude_band",)
    docs = ("Below or above the altitude band.",)

    def __init__(self, low_m: float, high_m: float) -> None:
        self.low_m, self.high_m = low_m, high_m

    def penalty(self, samples: SwarmSamples, prepared: Any) -> np.ndarray:
        z, m = samples.positions[2], samples.clearance_margin_m
        out = np.maximum(self.low_m + m - z, 0.0) + np.maximum(z - (self.high_m - m), 0.0)
        return out.mean(axis=-1)[:, None]

    def check(self, trace: DenseTrace) -> CheckResult:
        z = trace.positions_m[:, 2]
        margin = float(min(z.min() - self.low_m, self.high_m - z.max()))
        reason = None if margin >= 0 else f"leaves the altitude band [{self.low_m}, {self.high_m}] m by {-margin:.3f} m"
        return CheckResult(self.name, margin >= 0, margin, None, reason, z.size)

    def explain(self, why: Infeasibility) -> str:
        return f"the altitude band [{self.low_m}, {self.high_m}] m cannot be kept (the start or goal lies outside it)"


SWARM = DecompositionPSO(n_particles=24, n_subproblems=4)


def _problem(*constraints: Constraint, start_z: float = 1.0) -> MissionProblem:
    # a wall 1.5 m high and 9 m wide across the route: a short hop over it, or a long way round its ends
    wall = Box("wall", center_m=(5.0, 0.0, 0.75), size_m=(0.4, 9.0, 1.5))
    world = World.of([wall], bounds_min_m=(-1.0, -8.0, 0.0), bounds_max_m=(11.0, 8.0, 6.0))
    return MissionProblem(start=(0.0, 0.0, start_z), goal=(10.0, 0.0, 1.0), world=world, name="band",
                          constraints=constraints)


@pytest.fixture(scope="module")
def free_and_banded():
    planner = PlannerSettings(time_law="cruise")
    free = minimize(_problem(), SWARM, MaxIterations(30), seed=3, planner=planner)
    banded = minimize(_problem(AltitudeBand(0.5, 1.6)), SWARM, MaxIterations(30), seed=3, planner=planner)
    return free, banded


def test_the_swarm_keeps_the_band_and_the_certificate_reports_it(free_and_banded):
    free, banded = free_and_banded
    assert free.success and banded.success
    t_free = np.linspace(0.0, free.selected.trajectory.t_f, 4001)
    assert free.selected.trajectory.positions(t_free)[:, 2].max() > 1.6  # unconstrained, it hops over the wall
    # the penalty columns follow from the registry: the band's column comes after the built-in ones
    assert list(banded.selected.violation_parts)[-1] == "altitude_band"
    check = banded.selected.certificate.check("altitude band")
    assert check is not None and check.ok and check.margin_m >= 0.0
    z = banded.selected.trajectory.positions(np.linspace(0.0, banded.selected.trajectory.t_f, 4001))[:, 2]
    assert z.min() >= 0.5 and z.max() <= 1.6  # an independent look at the flown altitude


def test_the_certificate_refuses_a_plan_that_leaves_the_band(free_and_banded):
    free, _ = free_and_banded
    traj = free.selected.trajectory
    z_max = float(traj.positions(np.linspace(0.0, traj.t_f, 4001))[:, 2].max())
    band = AltitudeBand(0.5, z_max - 0.2)  # 0.2 m below the unconstrained plan's highest point
    cert = certify(traj, _problem(band))
    assert not cert.ok
    assert cert.check("altitude band") is not None and not cert.check("altitude band").ok
    assert any(r.startswith(f"leaves the altitude band [0.5, {z_max - 0.2}] m by 0.2") for r in cert.reasons)
    assert certify(traj, _problem()).ok  # the same plan without the band is certified


def test_an_infeasible_band_is_named_in_the_message():
    res = minimize(_problem(AltitudeBand(3.0, 4.0)), SWARM, MaxIterations(5), seed=0,
                   planner=PlannerSettings(time_law="cruise"))
    assert res.status is Status.INFEASIBLE
    assert "the altitude band [3.0, 4.0] m cannot be kept" in res.message
    assert "altitude_band" in res.message  # the least-violating candidate's figures name the column
