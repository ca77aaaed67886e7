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
- otherwise the violated limit of the least-violating candidate, with its figure: the clause of the constraint
  that owns its largest penalty column (:meth:`uavplan.problem.Constraint.explain`).
"""

from __future__ import annotations

import math

import numpy as np

from .constraints import column_owner
from .objectives import Evaluator
from .problem import Infeasibility, MissionProblem
from .trajectory import AdaptiveLaws, CruiseTimeLaw, Trajectory


def turn_time_floor_s(problem: MissionProblem, evaluator: Evaluator, n: int = 2001) -> float:
    """The shortest t_f (s) at which the planner's yaw profile fits the rotor torques at hover thrust (see the
    module docstring); 0 when the route does not turn."""
    af = problem.airframe
    space = evaluator.space
    yaw_knots = space.base[:, 3]
    if np.ptp(yaw_knots) == 0.0:
        return 0.0
    tau = np.linspace(0.0, 1.0, n)
    # the adaptive laws: their gentlest unwarped members (the cruise law at ramp fractions up to 1/2) stand in
    laws = ([CruiseTimeLaw(r) for r in (0.2, 0.3, 0.4, 0.5)] if isinstance(evaluator.time_law, AdaptiveLaws)
            else [evaluator.time_law])
    acc_peak = math.inf
    for tl in laws:
        law = tl.derivatives(tau)
        w = [evaluator.path.weights(law[0], k) for k in range(3)]
        p1, p2 = w[1] @ yaw_knots, w[2] @ yaw_knots
        acc_1s = p2 * law[1] ** 2 + p1 * law[2]  # d2 psi / dt2 at t_f = 1 s (Faa di Bruno)
        acc_peak = min(acc_peak, float(np.max(np.abs(acc_1s))))
    tau_hi = af.tau_max_nm * (1.0 - evaluator.limit_margin)
    tau_lo = af.tau_max_nm * evaluator.limit_margin
    m_max = 4.0 * min(tau_hi - af.hover_torque_nm, af.hover_torque_nm - tau_lo)
    if m_max <= 0:
        return math.inf
    return math.sqrt(af.izz_kg_m2 * acc_peak / m_max)


def binding(problem: MissionProblem, evaluator: Evaluator, trajectory: Trajectory, parts: dict[str, float],
            shaft_energy_j: float) -> str:
    """One clause naming the limit that binds and what relaxes it, e.g. "rotor torque needs t_max_s >= 11.8 s for
    this turn of 180 deg (t_max_s is 10.2 s)": a violated constraint's physical bound where one proves the mission
    infeasible, else the clause of the constraint with the largest mean violation of ``trajectory`` (the
    least-violating candidate; ``parts`` its violation by penalty column)."""
    violated = {k: v for k, v in parts.items() if v > 0}
    if not violated:
        return "no violation recorded"
    floor = turn_time_floor_s(problem, evaluator)
    owners = {k: column_owner(evaluator.constraints, k) for k in violated}

    def why(column: str) -> Infeasibility:
        return Infeasibility(problem, trajectory, parts, column, shaft_energy_j, floor, evaluator.clearance_margin_m)

    for column, owner in owners.items():
        clause = owner.decisive(why(column))
        if clause is not None:
            return clause
    key = max(violated, key=violated.__getitem__)
    return owners[key].explain(why(key))
