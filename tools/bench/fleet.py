"""Fleet benchmark on generated sites: plan, deconflict and certify N vehicles among mesh obstacles.

    python -m tools.bench fleet                 # 10 vehicles, 20 meshes of ~5,000 triangles, 3 runs
    python -m tools.bench fleet --scaling       # the growth table: 1/10/50 vehicles, 1k/10k/100k triangles

Sites are seeded: buildings (boxes refined to the triangle budget) and trees (icospheres) on a 120 m square,
vehicles on crossing routes between opposite edges. Times are wall-clock medians with the split by phase.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from typing import Any

import numpy as np
import trimesh

from uavplan import DecompositionPSO, MissionProblem, Obstacle, PlannerSettings
from uavplan.aging import Damage
from uavplan.fleet.deconflict import FleetResult, plan_fleet
from uavplan.fleet.mission import Mission
from uavplan.fleet.pipeline import FleetRun
from uavplan.fleet.site import FLEET_RESOLUTION, Site, build_site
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


def generate_vehicles(seed: int, n: int, site: Site) -> list[VehicleTask]:
    rng = np.random.default_rng(seed + 1000)
    specs: list[VehicleTask] = []
    algo = DecompositionPSO()
    i = 0
    while len(specs) < n:
        side = i % 4
        u, w = rng.uniform(-HALF + 5, HALF - 5, 2)
        z0, z1 = rng.uniform(4, 12, 2)
        pts = [((-HALF, u), (HALF, w)), ((HALF, u), (-HALF, w)), ((u, -HALF), (w, HALF)), ((u, HALF), (w, -HALF))]
        (sx, sy), (gx, gy) = pts[side]
        i += 1
        start, goal = (sx, sy, z0, 0.0), (gx, gy, z1, 0.0)
        if any(np.linalg.norm(np.subtract(start[:3], s.problem.start[:3])) < 3 or
               np.linalg.norm(np.subtract(goal[:3], s.problem.goal[:3])) < 3 for s in specs):
            continue
        try:
            prob = MissionProblem(start=start, goal=goal, world=site.world, name=f"uav{len(specs)}",
                                  checks=site.checks)
        except Exception:  # noqa: BLE001 - an endpoint inside an obstacle: draw again
            continue
        specs.append(VehicleTask(f"uav{len(specs)}", len(specs), 0, prob,  # samples: the core's route rule
                                 PlannerSettings(n_waypoints=4, resolution=FLEET_RESOLUTION), algo, 100, seed))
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


def one_run(seed: int, n_vehicles: int, n_meshes: int, tri: int, workers: int, pitch: float) -> dict[str, Any]:
    t0 = time.perf_counter()
    world = generate_site(seed, n_meshes, tri, pitch, workers)
    t_build = time.perf_counter() - t0  # mesh surrogates are built (or read from cache) here
    site = build_site(world)
    specs = generate_vehicles(seed, n_vehicles, site)
    t1 = time.perf_counter()
    res = plan_fleet(site, specs, separation_margin_m=0.5, max_rounds=3, workers=workers)
    wall = time.perf_counter() - t1 + t_build
    return {"wall_s": wall, "surrogate_build_s": t_build, **{k: v for k, v in res.timings_s.items()
                                                              if k != "surrogate_build"},
            "success": res.success, "certified": sum(p.certified for p in res.plans.values()),
            "vehicles": n_vehicles, "triangles": site.n_triangles, "conflicts_resolved": res.conflicts_resolved,
            "min_separation_margin_m": res.min_separation_m}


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
    args = ap.parse_args(argv)
    import os

    if not args.warm_cache:  # cold surrogate builds: a fresh cache folder for this benchmark
        os.environ["UAVPLAN_CACHE"] = tempfile.mkdtemp(prefix="uavplan-bench-")
    configs = [(args.vehicles, args.meshes, args.triangles)]
    if args.scaling:
        configs = [(1, 20, 5000), (10, 20, 5000), (50, 20, 5000), (10, 20, 50), (10, 20, 500), (10, 20, 20000)]
    print("vehicles | triangles/site | runs | median wall s | surrogate | planning | deconfl. | certif. | "
          "certified | conflicts | min sep m")
    for nv, nm, tri in configs:
        runs = [one_run(s, nv, nm, tri, args.workers, args.pitch) for s in range(args.runs)]
        med = {k: statistics.median(r[k] for r in runs) for k in ("wall_s", "surrogate_build_s", "planning",
                                                                 "deconfliction", "certification")}
        print(f"{nv:8d} | {runs[0]['triangles']:14,d} | {len(runs):4d} | {med['wall_s']:13.2f} | "
              f"{med['surrogate_build_s']:9.2f} | {med['planning']:8.2f} | {med['deconfliction']:8.2f} | "
              f"{med['certification']:7.2f} | {min(r['certified'] for r in runs):4d}/{nv:<4d} | "
              f"{statistics.median(r['conflicts_resolved'] for r in runs):9.0f} | "
              f"{min(r['min_separation_margin_m'] for r in runs):.3f}")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
