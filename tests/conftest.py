"""Shared fixtures of the uavplan test suite: a seeded generator, the Table 1 airframe, one small paper plan."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from uavplan import TABLE1, Airframe, DecompositionPSO, MaxIterations, PlannerSettings, minimize
from uavplan.scenarios import paper_problem

# A small swarm: enough to find a certified plan of the paper mission, small enough for a fast suite.
SMALL_SWARM: dict[str, Any] = {"n_particles": 24, "n_subproblems": 4}
SMALL_ITERATIONS = 30


@pytest.fixture(autouse=True, scope="session")
def _private_state_dir(tmp_path_factory: pytest.TempPathFactory) -> None:
    """No test reads or writes the user's own aging ledger (subprocesses inherit the variable)."""
    import os

    os.environ["UAVPLAN_STATE_DIR"] = str(tmp_path_factory.mktemp("uavplan-state"))


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240611)


@pytest.fixture(scope="session")
def airframe() -> Airframe:
    return TABLE1


def plan_paper(seed: int, method: str = "svr"):
    return minimize(paper_problem(), DecompositionPSO(**SMALL_SWARM), MaxIterations(SMALL_ITERATIONS), seed=seed,
                    planner=PlannerSettings(method=method))


@pytest.fixture(scope="session")
def paper_plan():
    """The paper mission (Table 2) planned once with a small swarm, seed 1."""
    return plan_paper(1)


@pytest.fixture(scope="session")
def paper_plan_factory():
    return plan_paper


def pytest_configure(config: pytest.Config) -> None:
    # osqp 1.x announces a future default change on every solve; it does not concern these tests
    config.addinivalue_line("filterwarnings", "ignore:The default value of raise_error:PendingDeprecationWarning")
