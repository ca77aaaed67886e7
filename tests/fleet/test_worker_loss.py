"""A local worker process killed mid-run: its outstanding plans are re-run and the fleet's plans are the same."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from uavplan import DecompositionPSO, MissionProblem, PlannerSettings, World
from uavplan.fleet.deconflict import plan_fleet
from uavplan.fleet.executors import ProcessExecutor
from uavplan.fleet.site import FLEET_RESOLUTION, build_site
from uavplan.fleet.task import VehicleTask, init_worker

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')

ALGO = DecompositionPSO(n_particles=24, n_subproblems=4)


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setenv("UAVPLAN_CACHE", str(tmp_path / "cache"))


def _crossing(n, iterations=30):
    """n vehicles on a 24 m square, alternately west-east and south-north, through the centre."""
    world = World.of([], (-14.0, -14.0, 0.5), (14.0, 14.0, 8.0))
    specs, settings = [], PlannerSettings(resolution=FLEET_RESOLUTION)
    for k in range(n):
        off = 3.0 * (k // 2) - 3.0
        a, b = ((-11.0, off, 3.0), (11.0, -off, 3.5)) if k % 2 == 0 else ((off, -11.0, 3.5), (-off, 11.0, 3.0))
        prob = MissionProblem(start=a, goal=b, world=world, name=f"v{k}")
        specs.append(VehicleTask(f"v{k}", k, 0, prob, settings, ALGO, iterations, 5))
    return world, specs


def test_a_killed_worker_is_replaced_and_the_plans_equal_an_undisturbed_run():
    world, specs = _crossing(6, iterations=150)  # a wave 0 of a few seconds: the kill lands inside it
    site = build_site(world)
    undisturbed = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, workers=1)
    ex = ProcessExecutor(2, init_worker)
    killed: list[int] = []

    def kill_one_worker_mid_wave() -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not killed:
            pids = ex.worker_pids()
            if ex.report.tasks > 0 and len(pids) == 2:  # wave 0 submitted, both workers running
                time.sleep(0.2)
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
            time.sleep(0.01)

    killer = threading.Thread(target=kill_one_worker_mid_wave)
    killer.start()
    try:
        res = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, executor=ex)
    finally:
        killer.join()
        ex.close()
    assert killed
    rep = res.execution
    assert rep is not None
    lost = f"local pid {killed[0]} (exit code -{int(signal.SIGKILL)})"
    assert rep.workers_lost == [lost], rep.notes
    rerun = rep.tasks_rerun[lost]
    assert rerun and set(rerun) <= {s.id for s in specs}
    assert any("lost during round 0" in n for n in rep.notes)
    assert res.digest() == undisturbed.digest()
    assert res.success == undisturbed.success
