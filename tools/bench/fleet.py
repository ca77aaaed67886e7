"""Fleet benchmark on generated sites: plan, deconflict and certify N vehicles among mesh obstacles, certify
their exports as flown and write them (MAVLink files and the MCAP archive), as ``uavplan-fleet plan`` does.

    python -m tools.bench fleet                 # 10 vehicles, 20 meshes of ~5,000 triangles, 3 runs
    python -m tools.bench fleet --vehicles 100 --runs 1 --json out.json
    python -m tools.bench fleet --growth 10,100,500,1000 --runs 1   # wall time against fleet size, and its exponent
    python -m tools.bench fleet --scaling       # the growth table: 1/10/50 vehicles, 1k/10k/100k triangles

Sites are seeded: buildings (boxes refined to the triangle budget) and trees (icospheres) on a 120 m square,
vehicles on crossing routes between opposite edges, in one common time window, of any size up to the edges'
3,136 endpoint slots (:func:`generate_vehicles`), planned at a mission file's default settings. Times are
wall-clock medians with the split by phase; CPU time (this process and its workers) per vehicle is the figure to
compare between machines.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import statistics
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from uavplan import DecompositionPSO, MissionProblem, Obstacle
from uavplan.aging import Damage
from uavplan.fleet.deconflict import FleetResult, plan_fleet
from uavplan.fleet.mission import Mission, PlannerSpec, adapter
from uavplan.fleet.outputs import Archive, DeliveryContext, MavlinkExports
from uavplan.fleet.run import Delivery, FleetRun
from uavplan.fleet.site import Site, build_site
from uavplan.fleet.task import VehicleTask
from uavplan.fleet.world import build_meshes
from uavplan.obstacles import World

HALF = 60.0


def _mesh_with_triangles(kind: str, size: np.ndarray, n_tri: int) -> trimesh.Trimesh:
    if kind == "tree":
        sub = int(np.clip(np.round(np.log(max(n_tri, 20) / 20) / np.log(4)), 1, 7))
        m = trimesh.creation.icosphere(subdivisions=sub, radius=float(size[0]))
        m.apply_translation((0, 0, float(size[0]) + 2.0))
        return m
    m = trimesh.creation.box(size)
    m.apply_translation((0, 0, size[2] / 2))
    while abs(len(m.faces) * 4 - n_tri) < abs(len(m.faces) - n_tri):  # the subdivision level nearest n_tri
        m = m.subdivide()
    return m


def generate_site(seed: int, n_meshes: int, tri_per_mesh: int, pitch_m: float, workers: int = 1) -> World:
    rng = np.random.default_rng(seed)
    obstacles: list[tuple[str, np.ndarray, np.ndarray]] = []
    centres: list[np.ndarray] = []
    while len(obstacles) < n_meshes:
        c = rng.uniform(-HALF + 12, HALF - 12, 2)
        if any(np.linalg.norm(c - o) < 12.0 for o in centres):
            continue
        centres.append(c)
        kind = "tree" if rng.random() < 0.35 else "building"
        size = (np.array([rng.uniform(1.5, 3.0)] * 3) if kind == "tree"
                else np.array([rng.uniform(5, 12), rng.uniform(5, 12), rng.uniform(6, 25)]))
        m = _mesh_with_triangles(kind, size, tri_per_mesh)
        m.apply_transform(trimesh.transformations.rotation_matrix(rng.uniform(0, np.pi), (0, 0, 1)))
        m.apply_translation((c[0], c[1], 0.0))
        obstacles.append((f"{kind}{len(obstacles)}", m.vertices, m.faces))
    meshes: list[Obstacle] = list(build_meshes(obstacles, pitch_m=pitch_m, workers=workers))
    return World.of(meshes, (-HALF - 5, -HALF - 5, 0.0), (HALF + 5, HALF + 5, 35.0))


SPACING_M = 2.0  # least distance between any two starts (and any two goals)
ALTITUDE_M = (3.0, 30.0)  # the layers of starts and goals (m above ground)


class FleetTooLarge(ValueError):
    """The generated site cannot hold the fleet asked for at the spacing asked for."""


def edge_slots(spacing_m: float = SPACING_M, altitude_m: tuple[float, float] = ALTITUDE_M) -> np.ndarray:
    """(n, 2) positions (u along an edge, z) of the endpoint slots on one edge of the square, ``spacing_m``
    apart along the edge and in altitude: u in [-HALF + 5, HALF - 5], z in ``altitude_m`` (m)."""
    u = np.arange(-HALF + 5, HALF - 5 + 1e-9, spacing_m)
    z = np.arange(altitude_m[0], altitude_m[1] + 1e-9, spacing_m)
    uu, zz = np.meshgrid(u, z, indexing="ij")
    return np.column_stack([uu.ravel(), zz.ravel()])


def _on_edge(side: int, u: float) -> tuple[float, float]:
    """(x, y) of the point at ``u`` along edge ``side`` (0: west x = -HALF, 1: east, 2: south y = -HALF, 3: north)."""
    return ((-HALF, u), (HALF, u), (u, -HALF), (u, HALF))[side]


def generate_vehicles(seed: int, n: int, site: Site, *, algorithm: DecompositionPSO | None = None,
                      iterations: int | None = None, spacing_m: float = SPACING_M,
                      altitude_m: tuple[float, float] = ALTITUDE_M) -> list[VehicleTask]:
    """``n`` vehicles on crossing routes between opposite edges of the generated site's square, all in one
    common time window (every plan starts at t = 0): vehicle i starts on edge i % 4 (west, east, south, north)
    and ends on the opposite one, both endpoints drawn at random from a lattice of slots ``spacing_m`` apart
    (:func:`edge_slots`), so that no two starts (and no two goals) are closer than ``spacing_m``. Planned at a
    mission file's default settings (its ``planner`` section left out) unless ``algorithm`` or ``iterations``
    say otherwise.

    Every slot is drawn at most once (an endpoint inside an obstacle retires its slot), so the generator ends
    after at most as many draws as there are slots; a fleet the site cannot hold raises :class:`FleetTooLarge`
    with the capacity, before any draw if ``n`` exceeds the slots of the four edges.
    """
    slots = edge_slots(spacing_m, altitude_m)
    capacity = 4 * len(slots)
    if n > capacity:
        raise FleetTooLarge(f"generate_vehicles: {n} vehicles do not fit: the four edges hold {capacity} starts "
                            f"{spacing_m} m apart at {altitude_m[0]}-{altitude_m[1]} m; ask for at most {capacity} "
                            f"or a smaller spacing")
    rng = np.random.default_rng(seed + 1000)
    # free slots per edge, in a seeded random order: starts and goals are drawn separately
    free_start = [list(rng.permutation(len(slots))) for _ in range(4)]
    free_goal = [list(rng.permutation(len(slots))) for _ in range(4)]
    opposite = (1, 0, 3, 2)
    spec = PlannerSpec()
    algo = algorithm if algorithm is not None else adapter.algorithm(spec)
    iterations = spec.iterations if iterations is None else iterations
    planner = adapter.planner_settings(spec, site.resolution)
    specs: list[VehicleTask] = []
    i = 0
    while len(specs) < n:
        open_sides = [s for s in range(4) if free_start[s] and free_goal[opposite[s]]]
        if not open_sides:
            raise FleetTooLarge(f"generate_vehicles: placed {len(specs)} of {n} vehicles; every free edge slot "
                                f"({spacing_m} m apart) is taken or inside an obstacle")
        side = i % 4 if (i % 4) in open_sides else open_sides[i % len(open_sides)]
        i += 1
        (us, zs), (ug, zg) = slots[free_start[side].pop()], slots[free_goal[opposite[side]].pop()]
        start = (*_on_edge(side, float(us)), float(zs), 0.0)
        goal = (*_on_edge(opposite[side], float(ug)), float(zg), 0.0)
        vid = f"uav{len(specs)}"
        try:
            prob = MissionProblem(start=start, goal=goal, world=site.world, name=vid, checks=site.checks)
        except Exception:  # noqa: BLE001 - an endpoint inside an obstacle: both slots are retired, draw again
            continue
        specs.append(VehicleTask(vid, len(specs), 0, prob, planner, algo, iterations, seed))
    return specs


def bench_mission(site: Site, tasks: list[VehicleTask], name: str = "bench") -> Mission:
    """A mission document for a generated fleet (what the outputs need of a mission: the site's frame and
    bounds, the vehicles' ids and endpoints); the generated meshes are the site's, not files."""
    lo, hi = site.world.bounds_min_m, site.world.bounds_max_m
    return Mission.model_validate({
        "version": 1,
        "site": {"name": name, "origin": {"latitude_deg": 46.6167, "longitude_deg": 14.2650, "altitude_amsl_m": 446.0},
                 "bounds": {"min_enu_m": list(lo), "max_enu_m": list(hi)}},
        "vehicles": [{"id": t.id, "start": {"position_m": list(t.problem.start[:3])},
                      "goal": {"position_m": list(t.problem.goal[:3])}} for t in tasks]})


def bench_run(site: Site, tasks: list[VehicleTask], result: FleetResult, seed: int = 0, workers: int = 1) -> FleetRun:
    """The generated fleet's plans as a run the outputs (archive, Zenoh) can deliver."""
    mission = bench_mission(site, tasks)
    return FleetRun(mission, site, tasks, result, seed, workers, {t.id: Damage() for t in tasks},
                    {t.id: mission.identity(t.id) for t in tasks})


def _cpu_s() -> float:
    """CPU time of this process and of its finished children (the workers of a closed pool), s."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


START = datetime(2027, 1, 1, 12, 0, tzinfo=UTC)
"""The mission clock's t = 0 of the benchmark's exports."""


def one_run(seed: int, n_vehicles: int, n_meshes: int, tri: int, workers: int, pitch: float, *,
            deliver: bool = True) -> dict[str, Any]:
    """One fleet through the pipeline: site, planning and deconfliction and the plans' certificates, the exports
    certified as flown, the MAVLink files and the archive (with ``deliver``); wall and CPU time per phase."""
    t0, c0 = time.perf_counter(), _cpu_s()
    world = generate_site(seed, n_meshes, tri, pitch, workers)
    t_build = time.perf_counter() - t0  # mesh surrogates are built (or read from cache) here
    site = build_site(world)
    specs = generate_vehicles(seed, n_vehicles, site)
    c1 = _cpu_s()
    res = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, workers=workers)
    phases = {k: v for k, v in res.timings_s.items() if k not in ("surrogate_build", "total")}
    cpu = {"site": c1 - c0, "planning_deconfliction_certification": _cpu_s() - c1}
    mission_files = None
    if deliver and res.success:
        run = bench_run(site, specs, res, workers=workers)
        t2, c2 = time.perf_counter(), _cpu_s()
        flights = run.flights(START)
        phases["flown_certification"], cpu["flown_certification"] = time.perf_counter() - t2, _cpu_s() - c2
        mission_files = sum(v.mission_file for v in flights.vehicles.values())
        with tempfile.TemporaryDirectory(prefix="uavplan-bench-out-") as folder:
            ctx = DeliveryContext(run, run.summary(flights), flights, Path(folder), None, False, None, Delivery())
            for output in (MavlinkExports(), Archive()):
                t3, c3 = time.perf_counter(), _cpu_s()
                output.write(ctx)
                phases[output.name], cpu[output.name] = time.perf_counter() - t3, _cpu_s() - c3
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "surrogate_build_s": t_build, **phases, "cpu_s": sum(cpu.values()), "cpu_by_phase_s": cpu,
            "cpu_per_vehicle_s": sum(cpu.values()) / n_vehicles, "success": res.success,
            "certified": sum(p.certified for p in res.plans.values()), "vehicles": n_vehicles,
            "triangles": site.n_triangles, "conflicts_resolved": res.conflicts_resolved,
            "min_separation_margin_m": res.min_separation_m, "mission_files": mission_files,
            "objectives": {vid: p.objectives for vid, p in res.plans.items()}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--vehicles", type=int, default=10)
    ap.add_argument("--meshes", type=int, default=20)
    ap.add_argument("--triangles", type=int, default=5000, help="triangles per mesh (about)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--pitch", type=float, default=0.15, help="surrogate grid pitch (m)")
    ap.add_argument("--scaling", action="store_true")
    ap.add_argument("--warm-cache", action="store_true", help="keep the surrogate cache between runs")
    ap.add_argument("--growth", type=str, default=None, help="fleet sizes, e.g. 10,100,500,1000: wall time against "
                                                             "size and the exponent of its growth")
    ap.add_argument("--plan-only", action="store_true", help="stop after planning (no flown certificate, no outputs)")
    ap.add_argument("--json", type=Path, default=None, help="write every run's figures to this file")
    args = ap.parse_args(argv)
    import os

    if not args.warm_cache:  # cold surrogate builds: a fresh cache folder for this benchmark
        os.environ["UAVPLAN_CACHE"] = tempfile.mkdtemp(prefix="uavplan-bench-")
    configs = [(args.vehicles, args.meshes, args.triangles)]
    if args.scaling:
        configs = [(1, 20, 5000), (10, 20, 5000), (50, 20, 5000), (10, 20, 50), (10, 20, 500), (10, 20, 20000)]
    if args.growth:
        configs = [(int(n), args.meshes, args.triangles) for n in args.growth.split(",")]
    print("vehicles | triangles/site | runs | median wall s | CPU s/vehicle | planning | deconfl. | certif. | "
          "flown cert. | exports | archive | certified | mission files | conflicts | min sep m")
    rows = []
    for nv, nm, tri in configs:
        try:
            runs = [one_run(s, nv, nm, tri, args.workers, args.pitch, deliver=not args.plan_only)
                    for s in range(args.runs)]
        except FleetTooLarge as e:
            print(f"bench fleet: {e}", file=sys.stderr)
            return 2
        rows.append({"vehicles": nv, "triangles": tri, "runs": runs})
        keys = ("wall_s", "cpu_per_vehicle_s", "planning", "deconfliction", "certification", "flown_certification",
                "exports", "archive")
        med = {k: statistics.median(r.get(k, math.nan) for r in runs) for k in keys}
        files = [r["mission_files"] for r in runs if r["mission_files"] is not None]
        print(f"{nv:8d} | {runs[0]['triangles']:14,d} | {len(runs):4d} | {med['wall_s']:13.2f} | "
              f"{med['cpu_per_vehicle_s']:13.3f} | {med['planning']:8.2f} | {med['deconfliction']:8.2f} | "
              f"{med['certification']:7.2f} | {med['flown_certification']:11.2f} | {med['exports']:7.2f} | "
              f"{med['archive']:7.2f} | {min(r['certified'] for r in runs):4d}/{nv:<4d} | "
              f"{min(files) if files else '-'} | {statistics.median(r['conflicts_resolved'] for r in runs):9.0f} | "
              f"{min(r['min_separation_margin_m'] for r in runs):.3f}")
        sys.stdout.flush()
    if len(rows) > 1:  # the growth of wall time with fleet size: a least-squares exponent on log-log
        n = np.log([r["vehicles"] for r in rows])
        w = np.log([statistics.median(x["wall_s"] for x in r["runs"]) for r in rows])
        sizes = ", ".join(str(r["vehicles"]) for r in rows)
        print(f"wall time grows as vehicles^{np.polyfit(n, w, 1)[0]:.2f} over {sizes}")
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
