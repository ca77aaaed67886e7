"""Built-in scenarios: the seed paper's Table 2 mission with the obstacle layout published in missions/."""

from __future__ import annotations

from .obstacles import Sphere, VerticalCylinder, World
from .problem import MissionProblem, Weighting

PAPER_OBSTACLES = (
    VerticalCylinder("cyl_a", (1.8, 1.2), 0.7),
    VerticalCylinder("cyl_b", (2.9, 3.7), 0.8),
    VerticalCylinder("cyl_c", (5.7, 1.7), 0.6),
    VerticalCylinder("cyl_d", (0.6, 2.6), 0.6),
    Sphere("sphere_e", (4.8, 4.3, 2.0), 0.8),
)
"""The paper's Fig. 2 positions are not in its text; this layout blocks the straight line and its 2-D
shortest path around the inflated obstacles (9.4766 m) is close to the paper's 9.4748 m."""


def paper_problem(weighting: Weighting | None = None) -> MissionProblem:
    """Table 2 scenario: (0, 0, 2) to (6, 6, 2) m at fixed altitude, v_max 2 m/s per axis, Table 1 airframe,
    safety radius 0.3 m, flight volume x, y in [-1, 7] m, z in [0, 4] m."""
    return MissionProblem(
        start=(0.0, 0.0, 2.0, 0.0), goal=(6.0, 6.0, 2.0, 0.0),
        world=World.of(PAPER_OBSTACLES, (-1.0, -1.0, 0.0), (7.0, 7.0, 4.0)),
        safety_radius_m=0.3, v_max_mps=(2.0, 2.0, 2.0), fixed_altitude=True,
        weighting=weighting or Weighting(), name="paper",
    )


def corridor_problem(weighting: Weighting | None = None) -> MissionProblem:
    """A long route: (0, 0, 2) to (60, 0, 2) m at fixed altitude past vertical cylinders of radius 1 m at
    (20, 0.4) and (40, -0.4), v_max 2 m/s per axis, safety radius 0.3 m, flight volume x in [-2, 62] m,
    y in [-6, 6] m, z in [0, 4] m. Long enough that the time law's ramps, not the path, decide t_f."""
    return MissionProblem(
        start=(0.0, 0.0, 2.0, 0.0), goal=(60.0, 0.0, 2.0, 0.0),
        world=World.of((VerticalCylinder("cyl_20", (20.0, 0.4), 1.0), VerticalCylinder("cyl_40", (40.0, -0.4), 1.0)),
                       (-2.0, -6.0, 0.0), (62.0, 6.0, 4.0)),
        safety_radius_m=0.3, v_max_mps=(2.0, 2.0, 2.0), fixed_altitude=True,
        weighting=weighting or Weighting(), name="corridor",
    )
