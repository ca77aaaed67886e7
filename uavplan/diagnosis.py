"""Why a mission is infeasible: the binding limit with its number and the setting that would relax it.

The swarm's least-violating candidate says which constraint binds; where a physical bound exists it is computed
here independently of the swarm (a necessary condition, so the number is a floor the setting must reach):

- **yaw turn and rotor torque.** With the planner's yaw profile psi(t) = Psi(s(t / t_f)) (start to goal heading
  through the via points' headings, the leg's turn), the yaw acceleration scales as 1 / t_f^2. At hover thrust
  m g the four rotor drag torques tau_i in [tau_lo, tau_hi] sum to 4 tau_h, so the yaw moment
  M_z = tau_1 - tau_2 + tau_3 - tau_4 is at most 4 min(tau_hi - tau_h, tau_h - tau_lo); I_zz |psi''| <= M_z then
  needs t_f >= sqrt(I_zz max|Psi''_1| / M_max) (Psi''_1 the yaw acceleration flown in t_f = 1 s). That floor holds
  for level flight at hover thrust; a plan that descends while the yaw accelerates (less thrust, more headroom
  below tau_max) can turn a little faster, which the message says.
- otherwise the violated limit of the least-violating candidate, with its figure.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .problem import MissionProblem

if TYPE_CHECKING:
    from .objectives import Evaluator
    from .planner import Solution

FIELDS = {
    "t_max_s": "t_max_s", "tau_max_nm": "tau_max_nm", "safety_radius_m": "safety_radius_m",
    "energy_budget_j": "energy_budget_j", "bounds": "site.bounds", "geofence": "site.geofence",
}


def turn_time_floor_s(problem: MissionProblem, evaluator: Evaluator, n: int = 2001) -> float:
    """The shortest t_f (s) at which the planner's yaw profile fits the rotor torques at hover thrust (see the
    module docstring); 0 when the route does not turn."""
    af = problem.airframe
    space = evaluator.space
    yaw_knots = space.base[:, 3]
    if np.ptp(yaw_knots) == 0.0:
        return 0.0
    tau = np.linspace(0.0, 1.0, n)
    law = evaluator.time_law.derivatives(tau)
    w = [evaluator.path.weights(law[0], k) for k in range(3)]
    p1, p2 = w[1] @ yaw_knots, w[2] @ yaw_knots
    acc_1s = p2 * law[1] ** 2 + p1 * law[2]  # d2 psi / dt2 at t_f = 1 s (Faa di Bruno)
    tau_hi = af.tau_max_nm * (1.0 - evaluator.limit_margin)
    tau_lo = af.tau_max_nm * evaluator.limit_margin
    m_max = 4.0 * min(tau_hi - af.hover_torque_nm, af.hover_torque_nm - tau_lo)
    if m_max <= 0:
        return math.inf
    return math.sqrt(af.izz_kg_m2 * float(np.max(np.abs(acc_1s))) / m_max)


def binding(problem: MissionProblem, evaluator: Evaluator, worst: Solution) -> str:
    """One clause naming the limit that binds and what relaxes it, e.g. "rotor torque needs t_max_s >= 11.8 s for
    this turn of 180 deg (t_max_s is 10.2 s)"."""
    parts = {k: v for k, v in worst.violation_parts.items() if v > 0}
    t_max = float(problem.t_max_s or math.inf)
    turn = float(np.ptp(evaluator.space.route[:, 3]))
    floor = turn_time_floor_s(problem, evaluator)
    af = problem.airframe
    if "torque" in parts and floor > t_max:
        return (f"rotor torque needs t_max_s >= {floor:.1f} s for this turn of {math.degrees(turn):.0f} deg in level "
                f"flight (t_max_s is {t_max:g} s; climbing and descending during the turn may save a little; or a "
                f"larger tau_max_nm than {af.tau_max_nm:g} N m)")
    if not parts:
        return "no violation recorded"
    key = max(parts, key=parts.get)  # type: ignore[arg-type]
    traj = worst.trajectory
    t = np.linspace(0.0, traj.t_f, 2001)
    pos = traj.positions(t)
    if key == "torque":
        return (f"rotor torque leaves [0, tau_max_nm {af.tau_max_nm:g}] N m on the least-violating candidate "
                f"(t_f {traj.t_f:.1f} s): a longer t_max_s (now {t_max:g} s) or a larger tau_max_nm relaxes it")
    if key == "obstacle":
        d = problem.world.signed_distances(pos)
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        name = problem.world.obstacles[int(j)].name
        return (f"obstacle {name!r}: the least-violating candidate keeps {float(d[i, j]):.2f} m, less than "
                f"safety_radius_m {problem.safety_radius_m:g} m: no route found with that clearance (a smaller "
                f"safety_radius_m, a larger site.bounds or a higher site.geofence.ceiling_m may open one)")
    if key.startswith("velocity"):
        return (f"speed along {key[-1]} above v_max_mps {problem.v_max_mps}: a longer t_max_s (now {t_max:g} s) "
                f"relaxes it")
    if key == "bounds":
        ex = float(problem.world.bounds_excess(pos).max())
        return f"the route leaves site.bounds by {ex:.2f} m: a larger site.bounds relaxes it"
    if key == "geofence" and problem.world.geofence is not None:
        fence = problem.world.geofence
        part, gap = fence.binding(pos)
        return (f"the geofence's {fence.describe(part)}: the least-violating candidate keeps {gap:.2f} m, less than "
                f"safety_radius_m {problem.safety_radius_m:g} m (site.geofence relaxes it)")
    if key == "energy_budget":
        return (f"shaft energy {worst.shaft_energy_j:.0f} J on the least-violating candidate above energy_budget_j "
                f"{problem.energy_budget_j:g} J: a larger energy_budget_j relaxes it")
    if key == "separation":
        return "separation from a higher-priority vehicle's plan: another priority or start time relaxes it"
    return f"{key} {parts[key]:.3g}"
