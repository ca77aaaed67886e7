"""The last repair pass in waves of independent vehicles: same plans on any worker count, fewer waves than
vehicles, and each wave's vehicles out of each other's reach."""

from __future__ import annotations

import pytest

from uavplan import MissionProblem, PlannerSettings, World
from uavplan.fleet.deconflict import plan_fleet
from uavplan.fleet.site import FLEET_RESOLUTION, build_site
from uavplan.fleet.task import VehicleTask

from .test_worker_loss import ALGO

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')


def _clusters(n_clusters):
    """Pairs of vehicles crossing at right angles, one pair per 16 m cell, the cells 40 m apart in x."""
    world = World.of([], (-8.0 - 40.0 * (n_clusters - 1) / 2 - 4, -12.0, 0.5),
                     (8.0 + 40.0 * (n_clusters - 1) / 2 + 4, 12.0, 8.0))
    specs, settings = [], PlannerSettings(resolution=FLEET_RESOLUTION)
    for c in range(n_clusters):
        cx = 40.0 * (c - (n_clusters - 1) / 2)
        for a, b in (((cx - 8.0, 0.0, 3.0), (cx + 8.0, 0.0, 3.0)), ((cx, -8.0, 3.0), (cx, 8.0, 3.0))):
            k = len(specs)
            prob = MissionProblem(start=a, goal=b, world=world, name=f"v{k}")
            specs.append(VehicleTask(f"v{k}", k, 0, prob, settings, ALGO, 30, 5))
    return world, specs


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("UAVPLAN_CACHE", str(tmp_path / "cache"))


def test_last_pass_waves_give_the_same_plans_with_one_and_two_workers():
    world, specs = _clusters(3)
    site = build_site(world)
    # max_rounds=0: every conflict of wave 0 goes straight to the last pass
    one = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=0, workers=1)
    two = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=0, workers=2)
    assert one.digest() == two.digest()
    assert one.messages == two.messages
    last = [b for b in one.execution.batches if b["context"] == "round 1"]
    replanned = sum(b["tasks"] for b in last)
    assert replanned >= 2  # the crossing vehicles conflict
    assert len(last) < replanned  # some wave plans several vehicles at once
    assert one.success and one.min_separation_m >= 0.0
