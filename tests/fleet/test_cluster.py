"""Fleet planning on a real Dask LocalCluster (2 worker processes on 127.0.0.1): same plans as this process,
the site sent once, deconfliction waves, and a worker killed mid-run survived."""

from __future__ import annotations

import os
import pickle
import signal
import threading
import time

import numpy as np
import pytest
import trimesh

from uavplan import DecompositionPSO, MissionProblem, PlannerSettings, World
from uavplan.errors import ClusterError
from uavplan.fleet.deconflict import FleetResult, plan_fleet
from uavplan.fleet.executors import DaskExecutor, InlineExecutor, parse_executor
from uavplan.fleet.site import FLEET_RESOLUTION, build_site
from uavplan.fleet.task import VehicleTask
from uavplan.fleet.world import MeshObstacle

pytestmark = pytest.mark.e2e  # plans missions end to end (deselect with -m 'not e2e')

ALGO = DecompositionPSO(n_particles=32, n_subproblems=4)
SETTINGS = PlannerSettings(resolution=FLEET_RESOLUTION)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    path = tmp_path_factory.mktemp("cache")
    old = os.environ.get("UAVPLAN_CACHE")
    os.environ["UAVPLAN_CACHE"] = str(path)
    yield path
    if old is None:
        os.environ.pop("UAVPLAN_CACHE")
    else:
        os.environ["UAVPLAN_CACHE"] = old


@pytest.fixture(scope="module")
def dask_executor(cache):
    ex = DaskExecutor(local_workers=2)
    yield ex
    ex.close()


def _crossing(iterations: int, extra: int = 0):
    """Two vehicles head-on along y = 0 and one crossing them at x = 0 (all at 3 m), around a mesh mast
    (an icosphere, so the site carries a distance surrogate); ``extra`` more vehicles on parallel lanes."""
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.8)
    ball.apply_translation((4.0, 4.0, 3.0))
    world = World.of([MeshObstacle("ball", ball.vertices, ball.faces, pitch_m=0.2)], (-10.0, -6.0, 0.5),
                     (10.0, 6.0, 8.0))
    routes = [((-7.0, 0.0, 3.0), (7.0, 0.0, 3.0)), ((7.0, 0.0, 3.0), (-7.0, 0.0, 3.0)),
              ((0.0, -5.0, 3.0), (0.0, 5.0, 3.0))]
    routes += [((-7.0, -3.0 + 1.5 * k, 5.5), (7.0, -3.0 + 1.5 * k, 5.5)) for k in range(extra)]
    specs = [VehicleTask(f"v{i}", i, len(routes) - i, MissionProblem(start=s, goal=g, world=world, name=f"v{i}"),
                         SETTINGS, ALGO, iterations, 11) for i, (s, g) in enumerate(routes)]
    return world, specs


def _dense_gap(res: FleetResult, specs) -> float:
    """Our own check of the fleet's separation: min over pairs and a 5 ms grid of distance - r_i - r_j."""
    trajs = [(tr, s.problem.safety_radius_m) for s in specs if (tr := res.plans[s.id].trajectory) is not None]
    assert len(trajs) == len(specs)
    t = np.arange(0.0, max(tr.t_f for tr, _ in trajs) + 0.005, 0.005)
    pos = [tr.positions(t) for tr, _ in trajs]
    return min(float(np.min(np.linalg.norm(pos[i] - pos[j], axis=-1))) - trajs[i][1] - trajs[j][1]
               for i in range(len(trajs)) for j in range(i + 1, len(trajs)))


@pytest.fixture(scope="module")
def reference(cache):
    world, specs = _crossing(40)
    site = build_site(world)
    return site, specs, plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, workers=1)


def test_cluster_plans_equal_local_plans_bit_for_bit(reference, dask_executor):
    site, specs, local = reference
    assert local.success and local.conflicts_resolved >= 1  # the crossing needs deconfliction
    on_cluster = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, executor=dask_executor)
    two_procs = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, workers=2)
    for other in (on_cluster, two_procs):
        for vid, p in local.plans.items():
            np.testing.assert_array_equal(other.plans[vid].trajectory.values, p.trajectory.values)
        assert other.digest() == local.digest()
    assert on_cluster.execution.executor == "dask local:2 (2 workers)"
    assert set(on_cluster.execution.computed_on.values()) <= set(dask_executor.client.ncores())
    # the same scheduler reached by address, as --cluster tcp://HOST:PORT does
    address = dask_executor.client.scheduler.address
    with DaskExecutor(address) as by_address:
        remote = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, executor=by_address)
    assert remote.execution.executor == f"dask {address} (2 workers)" and remote.digest() == local.digest()


def test_site_is_sent_once_and_tasks_carry_no_world(reference, dask_executor):
    site, specs, _ = reference
    res = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, executor=dask_executor)
    rep = res.execution
    world_bytes = len(pickle.dumps(site.world, protocol=5))  # the mesh's triangles (its grid comes from the cache)
    grid_bytes = sum(o._grid.nbytes for o in site.world.obstacles if isinstance(o, MeshObstacle))
    assert world_bytes < grid_bytes / 2  # the distance grid is not pickled: workers memory-map it from the cache
    assert rep.site_bytes >= world_bytes and rep.tasks == len(rep.task_payload_bytes) >= len(specs)
    # a task carrying the world would be at least the world's size; a replan's task carries the movers' plans only
    assert max(rep.task_payload_bytes) < world_bytes
    # the one scattered site is held by every worker (a LocalCluster starts with all of them)
    who = dask_executor.client.who_has(dask_executor._site)
    assert set(next(iter(who.values()))) == set(dask_executor.client.ncores())


def test_waves_keep_the_fleet_separated(reference):
    site, specs, local = reference
    # the highest-ranked vehicle keeps its wave-0 plan; everyone who gave way was in a reported conflict
    assert local.plans["v0"].round == 0
    replanned = {vid for vid, p in local.plans.items() if p.round > 0}
    named = {w for m in local.messages for w in m.split() if w in local.plans}
    assert replanned and replanned <= named
    # separation checked again on a grid of our own: r_i + r_j + margin at every instant (1e-9: float noise)
    assert _dense_gap(local, specs) >= 0.5 - 1e-9


def test_a_killed_worker_is_survived_with_the_same_plans(cache, dask_executor):
    world, specs = _crossing(220, extra=3)  # six ~1 s tasks: time to kill a worker while they run
    site = build_site(world)
    box: dict = {}

    def plan() -> None:
        box["res"] = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, executor=dask_executor)

    client = dask_executor.client
    pids = client.run(os.getpid)
    thread = threading.Thread(target=plan)
    thread.start()
    victim = None
    deadline = time.monotonic() + 60.0
    while victim is None and time.monotonic() < deadline and thread.is_alive():
        busy = [w for w, keys in client.processing().items() if any("uavplan-plan" in str(k) for k in keys)]
        if busy:
            victim = busy[0]
            os.kill(pids[victim], signal.SIGKILL)  # abrupt: no goodbye to the scheduler
        time.sleep(0.05)
    thread.join(timeout=240)
    assert victim is not None and not thread.is_alive()
    res = box["res"]
    rep = res.execution
    assert rep.workers_lost == [victim] and rep.tasks_rerun[victim]
    assert all(rep.computed_on[v] != victim for v in rep.tasks_rerun[victim])
    assert any(n.startswith(f"worker {victim} lost during round 0;") for n in rep.notes)
    # and the plans are the ones this process computes on its own
    alone = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, executor=InlineExecutor())
    assert res.success and res.digest() == alone.digest()


def test_local_cluster_listens_on_loopback_only(dask_executor):
    import psutil

    pids = [os.getpid(), *dask_executor.client.run(os.getpid).values()]  # scheduler and nannies live here
    listening = [c.laddr for pid in pids for c in psutil.Process(pid).net_connections("inet")
                 if c.status == psutil.CONN_LISTEN]
    assert len(listening) >= 5  # scheduler, its HTTP endpoint, two nannies, two workers (and their HTTP)
    assert {a.ip for a in listening} == {"127.0.0.1"}


@pytest.mark.parametrize(("workers", "cluster", "match"), [
    (1, "local:0", r"cluster='local:0': local:N needs N >= 1 workers"),
    (1, "local:two", r"cluster='local:two': expected tcp://HOST:PORT .* or local:N"),
    (1, "tcp://127.0.0.1", r"expected tcp://HOST:PORT"),
    (1, "tcp://127.0.0.1:70000", r"expected tcp://HOST:PORT"),
    (2, "local:2", r"workers=2 and cluster='local:2' exclude each other"),
    (0, None, r"workers must be >= 1, got 0"),
])
def test_bad_executor_choices_are_named(workers, cluster, match):
    with pytest.raises(ClusterError, match=match):
        parse_executor(workers, cluster)


def test_no_scheduler_at_the_address_is_a_cluster_error():
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ClusterError, match=rf"cluster='tcp://127.0.0.1:{port}': no Dask scheduler answered within "
                                           r"1 s .*`dask scheduler`"):
        DaskExecutor(f"tcp://127.0.0.1:{port}", connect_timeout_s=1.0)
