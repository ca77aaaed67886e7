"""The benchmark suite: the seed paper's scenario and seeded generated sites.

Site i of a suite combines, by its index: route short (7-10 m) or long (20-28 m), open or cluttered, and
obstacles made of vertical cylinders, boxes, triangle meshes, or all three; the last four sites are 3-D
(obstacles of finite height under a 6 m ceiling, altitude free, so the vehicle may fly over). Every obstacle is
drawn near the straight line so that it matters; a draw that puts an endpoint within reach of an obstacle or
disconnects start from goal is drawn again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh

from uavplan.errors import MissionError
from uavplan.obstacles import Box, Obstacle, VerticalCylinder, World
from uavplan.problem import MissionProblem
from uavplan.scenarios import corridor_problem, paper_problem
from uavplan.seeding import shortest_path_bounds

SAFETY_RADIUS_M = 0.3
KINDS = ("cylinders", "boxes", "meshes", "mixed")


@dataclass(frozen=True)
class BenchProblem:
    """One problem of the suite and what is known of it before planning."""

    name: str
    problem: MissionProblem
    tags: dict[str, str]
    lower_bound_m: float | None  # the 2-D shortest path around the inflated obstacles (fixed altitude only)
    upper_bound_m: float | None
    straight_m: float


def _bounds(problem: MissionProblem) -> tuple[float | None, float | None]:
    if not problem.fixed_altitude:
        return None, None
    lo, hi = shortest_path_bounds(problem.world, problem.start[:2], problem.goal[:2], problem.start[2],
                                  problem.safety_radius_m)
    return lo, hi


def paper() -> BenchProblem:
    p = paper_problem()
    lb, ub = _bounds(p)
    return BenchProblem("paper", p, {"obstacles": "cylinders+sphere", "route": "short", "density": "cluttered",
                                     "dims": "2-D"}, lb, ub, p.straight_distance_m)


def _mesh(rng: np.random.Generator, centre: np.ndarray, z_top: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed triangle mesh standing on the ground up to z_top: a prism, a tapered tower or a rock."""
    shape = rng.integers(3)
    r = rng.uniform(0.4, 1.0)
    if shape == 0:
        m = trimesh.creation.cylinder(radius=r, height=z_top, sections=int(rng.integers(5, 9)))
        m.apply_translation((0, 0, z_top / 2))
    elif shape == 1:
        ang = np.linspace(0.0, 2 * np.pi, 9)[:-1]
        ring = np.column_stack([np.cos(ang), np.sin(ang)])
        pts = np.vstack([np.column_stack([1.2 * r * ring, np.zeros(8)]),
                         np.column_stack([0.6 * r * ring, np.full(8, z_top)])])
        m = trimesh.Trimesh(pts).convex_hull  # a tapered tower
    else:
        m = trimesh.creation.icosphere(subdivisions=2, radius=r)
        m.apply_scale((1.0, rng.uniform(0.6, 1.4), z_top / (2 * r)))
        m.apply_translation((0, 0, z_top / 2))
    m.apply_transform(trimesh.transformations.rotation_matrix(rng.uniform(0, np.pi), (0, 0, 1)))
    m.apply_translation((centre[0], centre[1], 0.0))
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)


def generated(index: int, seed: int = 0, *, pitch_m: float = 0.15) -> BenchProblem:
    """Generated site ``index`` (0..19 covers every combination; the last four of each 20 are 3-D)."""
    from uavplan.fleet.world import build_meshes

    rng = np.random.default_rng([seed, index])
    long = index % 2 == 1
    cluttered = (index // 2) % 2 == 1
    three_d = index % 20 >= 16
    kind = "mixed" if three_d else KINDS[(index // 4) % 4]
    length = rng.uniform(20.0, 28.0) if long else rng.uniform(7.0, 10.0)
    theta = rng.uniform(0.0, 0.5 * np.pi)
    z0 = 2.0
    start = np.array([0.0, 0.0, z0])
    goal = np.array([length * math.cos(theta), length * math.sin(theta), z0])
    if three_d:
        start[2], goal[2] = rng.uniform(1.2, 2.0), rng.uniform(1.2, 2.0)
    ceiling = 6.0 if three_d else 4.0
    lo = np.minimum(start, goal) - 3.0
    hi = np.maximum(start, goal) + 3.0
    lo[2], hi[2] = 0.0, ceiling
    n_obs = (14 if long else 6) if cluttered else (5 if long else 2)
    axis = (goal - start)[:2] / length
    normal = np.array([-axis[1], axis[0]])
    prims: list[Obstacle] = []
    mesh_items: list[tuple[str, np.ndarray, np.ndarray]] = []
    centres: list[tuple[np.ndarray, float]] = []
    attempts = 0
    while len(prims) + len(mesh_items) < n_obs:
        attempts += 1
        if attempts > 2000:
            raise RuntimeError(f"site {index}: could not place {n_obs} obstacles")
        f = rng.uniform(0.12, 0.88)
        c = start[:2] + f * length * axis + normal * rng.normal(0.0, 0.8 if cluttered else 0.5) * (2 if long else 1)
        which = kind if kind != "mixed" else KINDS[int(rng.integers(3))]
        size = rng.uniform(0.4, 1.0)
        if np.linalg.norm(c - start[:2]) < size * 1.5 + 1.2 or np.linalg.norm(c - goal[:2]) < size * 1.5 + 1.2:
            continue
        if any(np.linalg.norm(c - oc) < size + orad + 0.15 for oc, orad in centres):  # keep some gaps open
            continue
        top = rng.uniform(2.6, 4.4) if three_d else math.inf
        name = f"{which[:-1]}{len(prims) + len(mesh_items)}"
        if which == "cylinders":
            prims.append(VerticalCylinder(name, tuple(c), size, 0.0 if three_d else -math.inf, top))
            rad = size
        elif which == "boxes":
            sx, sy = rng.uniform(0.6, 2.0, 2)
            h = top if three_d else 8.0
            prims.append(Box(name, (c[0], c[1], h / 2 if three_d else 2.0), (sx, sy, h), rng.uniform(0, np.pi)))
            rad = 0.5 * math.hypot(sx, sy)
        else:
            v, fc = _mesh(rng, c, top if three_d else ceiling + 0.5)
            mesh_items.append((name, v, fc))
            rad = float(np.max(np.linalg.norm(v[:, :2] - c, axis=1)))
        centres.append((c, rad))
    meshes = build_meshes(mesh_items, pitch_m=pitch_m) if mesh_items else []
    world = World.of([*prims, *meshes], tuple(lo), tuple(hi))
    tags = {"obstacles": kind, "route": "long" if long else "short", "density": "cluttered" if cluttered else "open",
            "dims": "3-D" if three_d else "2-D"}
    try:
        problem = MissionProblem(start=(*start, 0.0), goal=(*goal, 0.0), world=world,
                                 safety_radius_m=SAFETY_RADIUS_M, fixed_altitude=not three_d, name=f"site{index:02d}")
    except MissionError:  # an endpoint within reach of an obstacle: draw the site again
        return generated(index, seed + 1000, pitch_m=pitch_m)
    lb, ub = _bounds(problem)
    if lb is not None and not math.isfinite(lb):
        return generated(index, seed + 1000, pitch_m=pitch_m)  # start and goal disconnected: draw again
    return BenchProblem(problem.name, problem, tags, lb, ub, problem.straight_distance_m)


def corridor() -> BenchProblem:
    """The 60 m corridor of shared/reference/limits.md: a long route where the time law decides t_f."""
    p = corridor_problem()
    lb, ub = _bounds(p)
    return BenchProblem("corridor", p, {"obstacles": "cylinders", "route": "long", "density": "open",
                                        "dims": "2-D"}, lb, ub, p.straight_distance_m)


def suite(n_sites: int = 20, seed: int = 0) -> list[BenchProblem]:
    return [paper(), corridor(), *(generated(i, seed) for i in range(n_sites))]


def quick_suite() -> list[BenchProblem]:
    """The paper scenario and one cluttered short site with meshes (CI smoke test)."""
    return [paper(), generated(10, 0)]
