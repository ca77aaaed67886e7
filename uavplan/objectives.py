"""Objectives f1..f5 (eq. 3-9) and constraint violations (eq. 10-17) of candidate trajectories, for a whole
swarm in one vectorised evaluation.

The decision vector of a candidate is its N intermediate waypoints (x, y [, z] [, yaw] each, as the problem
frees them) followed by t_f (s). Start and goal are fixed knots.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import MissionError
from .flatness import state_components
from .problem import MissionProblem
from .trajectory import PathModel, SVRPath, TimeLaw, Trajectory, apply_weights, compose

Array = NDArray[np.float64]
MOVER_DT_S = 0.02
VIOLATIONS = ("obstacle", "velocity_x", "velocity_y", "velocity_z", "torque", "bounds", "boundary", "separation",
              "energy_budget", "geofence")


@dataclass(frozen=True)
class Evaluation:
    """Figures of B candidates.

    objectives : (B, 5) f1 length m, f2 harshness, f3 t_f s, f4 energy N^2 m^2 s, f5 aging (life fraction).
    relaxed : (B, 5) the same with z1 = f1 (1 + beta <v_t>).
    violation : (B,) <v_t> (eq. 17); exactly 0 for a candidate that meets every sampled constraint.
    parts : (B, 10) the mean violations in the order of ``VIOLATIONS``.
    body_torque_integral : (B,) integral of |M|^2 dt over the three body torques (N^2 m^2 s).
    shaft_energy_j : (B,) integral of the four rotors' shaft power (J).
    min_clearance_m : (B,) smallest sampled obstacle distance minus the safety radius.
    """

    objectives: Array
    relaxed: Array
    violation: Array
    parts: Array
    body_torque_integral: Array
    shaft_energy_j: Array
    min_clearance_m: Array

    @property
    def feasible(self) -> NDArray[np.bool_]:
        return self.violation == 0.0

    def __len__(self) -> int:
        return int(self.objectives.shape[0])


class DecisionSpace:
    """Maps decision vectors (B, n) to knot values (B, N + 2, 4) and t_f (B,)."""

    def __init__(self, problem: MissionProblem, n_waypoints: int, t_f_min_s: float, peak_rate: float = 1.0, *,
                 search_scale: float = 1.0, search_include: Array | None = None) -> None:
        self.problem, self.n_waypoints = problem, n_waypoints
        route = problem.route_unwrapped  # yaw continuous, each leg turning the way the mission asks
        self.route = route
        k = len(problem.via)
        n_knots = n_waypoints + k + 2
        # via points are fixed knots spread evenly among the free ones
        self.fixed_index = np.array([0, *(int(round((j + 1) * (n_knots - 1) / (k + 1))) for j in range(k)),
                                     n_knots - 1])
        self.free_index = np.setdiff1d(np.arange(n_knots), self.fixed_index)
        if len(np.unique(self.fixed_index)) != k + 2 or self.free_index.size != n_waypoints:
            raise MissionError(f"{problem.name}: {k} via points need at least as many free waypoints, "
                               f"got n_waypoints = {n_waypoints}")
        # default knot values: along the straight legs, each free knot placed by its knot position
        base = np.interp(np.arange(n_knots), self.fixed_index, np.arange(k + 2))  # fractional route index
        seg = np.minimum(base.astype(int), k)
        w = (base - seg)[:, None]
        self.base = route[seg] * (1 - w) + route[np.minimum(seg + 1, k + 1)] * w
        free_axes = [0, 1] + ([] if problem.fixed_altitude else [2]) + ([3] if problem.optimise_yaw else [])
        self.free_axes = np.array(free_axes)
        lo3, hi3 = problem.waypoint_bounds(search_scale, search_include)
        # free yaw knots: up to half a turn either side of the headings the route passes
        lo4 = np.append(lo3, route[:, 3].min() - np.pi)
        hi4 = np.append(hi3, route[:, 3].max() + np.pi)
        self.lower = np.concatenate([np.tile(lo4[self.free_axes], n_waypoints), [t_f_min_s]])
        self.upper = np.concatenate([np.tile(hi4[self.free_axes], n_waypoints), [float(problem.t_max_s or np.inf)]])
        if self.lower[-1] >= self.upper[-1]:
            raise MissionError(
                f"{problem.name}: t_max_s = {problem.t_max_s:g} s is too short: with its peak speed at "
                f"{peak_rate:.3f} x the mean, the time law needs t_f >= {t_f_min_s:.3f} s to cover the straight "
                f"line at v_max"
            )

    @property
    def n_knots(self) -> int:
        return int(self.base.shape[0])

    @property
    def n_dims(self) -> int:
        return self.lower.size

    def knots(self, x: ArrayLike) -> tuple[Array, Array]:
        """(B, N + 2, 4) knot values and (B,) t_f of decision vectors x (B, n)."""
        xa = np.atleast_2d(np.asarray(x, float))
        b = xa.shape[0]
        vals = np.broadcast_to(self.base, (b,) + self.base.shape).copy()
        wp = xa[:, :-1].reshape(b, self.n_waypoints, self.free_axes.size)
        vals[:, self.free_index[:, None], self.free_axes[None, :]] = wp
        return vals, xa[:, -1].copy()

    def encode(self, waypoints: ArrayLike, t_f: float) -> Array:
        """Decision vector from intermediate waypoints (N, 4) (or (N, 3)) and t_f."""
        w = np.asarray(waypoints, float)
        return np.concatenate([w[:, self.free_axes].ravel(), [t_f]])


class Evaluator:
    """Evaluates candidates of ``problem`` flown as ``path`` composed with ``time_law`` on a fixed grid.

    Parameters
    ----------
    n_samples : int, default 96. Samples per trajectory for the objectives and (margined) constraints.
    clearance_margin_m : float, default 0.02. Extra clearance asked of the sampled trajectory, so that the
        dense certification between samples passes.
    limit_margin : float, default 0.01. Fraction by which the sampled speed and torque limits are tightened.
    search_scale, search_include : the waypoints' search box (:meth:`MissionProblem.waypoint_bounds`).
    """

    def __init__(self, problem: MissionProblem, path: PathModel, time_law: TimeLaw, *, n_waypoints: int,
                 n_samples: int = 96, clearance_margin_m: float = 0.02, limit_margin: float = 0.01,
                 search_scale: float = 1.0, search_include: Array | None = None) -> None:
        self.problem, self.path, self.time_law = problem, path, time_law
        self.n_samples = n_samples
        self.clearance_margin_m, self.limit_margin = clearance_margin_m, limit_margin
        self.space = DecisionSpace(problem, n_waypoints, self.t_f_floor_s, time_law.peak_rate,
                                   search_scale=search_scale, search_include=search_include)
        self.tau = np.linspace(0.0, 1.0, n_samples)
        self.law = time_law.derivatives(self.tau)
        w = np.full(n_samples, 1.0 / (n_samples - 1))
        w[[0, -1]] *= 0.5
        self.quad = w  # trapezoid weights on tau; integral over t = t_f * sum(w g)
        self._weights = np.stack([path.weights(self.law[0], k) for k in range(5)])  # (5, M, n_knots)
        af = problem.airframe
        self._v_lim = np.asarray(problem.v_max_mps) * (1.0 - limit_margin)
        self._tau_hi = af.tau_max_nm * (1.0 - limit_margin)
        self._tau_lo = af.tau_max_nm * limit_margin
        self._r = np.asarray(problem.torque_weights)
        self._omega = problem.weighting.omega.as_array()
        self._scales = problem.world.scales_m + problem.safety_radius_m
        self.evaluations = 0
        self.eval_time_s = 0.0
        # other vehicles' plans, tabulated once: positions every MOVER_DT_S (linear interpolation in
        # between errs by at most |a| dt^2 / 8 < 1e-3 m for |a| < 20 m/s^2) and their closest approach to
        # this vehicle's goal from each instant on
        goal = np.asarray(problem.goal[:3])
        self._movers = []
        for mo in problem.moving_obstacles:
            self._movers.append((mo.separation_m, *mo.tabulate(goal, MOVER_DT_S)))

    @property
    def t_f_floor_s(self) -> float:
        """Shortest t_f worth searching: the straight line at v_max with this time law's peak rate."""
        return self.problem.min_time_s * self.time_law.peak_rate

    def derivatives(self, x: ArrayLike) -> tuple[Array, Array]:
        """(5, 4, B, M) time derivatives of (x, y, z, yaw) on the grid, and t_f (B,)."""
        vals, t_f = self.space.knots(x)
        if isinstance(self.path, SVRPath) and not np.all(
                self.path.engine.is_linear_for(np.moveaxis(vals, 1, 2).reshape(-1, vals.shape[1]))):
            p = self.path.evaluate(vals, self.law[0])
        else:
            p = apply_weights(self._weights, vals)
        return compose(p, self.law, t_f), t_f

    def evaluate(self, x: ArrayLike) -> Evaluation:
        t0 = time.perf_counter()
        try:
            return self._evaluate(x)
        finally:
            self.eval_time_s += time.perf_counter() - t0

    def _evaluate(self, x: ArrayLike) -> Evaluation:
        d, t_f = self.derivatives(x)
        prob, af = self.problem, self.problem.airframe
        pos, vel, acc, jerk, snap = ((dk[0], dk[1], dk[2]) for dk in d)
        st = state_components(acc, jerk, snap, d[0, 3], d[1, 3], d[2, 3], af)
        dt = t_f[:, None] * self.quad[None, :]  # (B, M) quadrature weights in s
        b = t_f.size
        self.evaluations += b

        speed = np.sqrt(vel[0] ** 2 + vel[1] ** 2 + vel[2] ** 2)
        length = np.sum(speed * dt, axis=-1)
        jerk4 = np.sqrt(jerk[0] ** 2 + jerk[1] ** 2 + jerk[2] ** 2 + d[3, 3] ** 2)
        harsh = np.sum(jerk4 * dt, axis=-1)
        k = af.torque_ratio_m
        tau = np.stack(st.rotor_thrusts_n) * k  # (4, B, M)
        energy = np.sum(np.tensordot(self._r, tau**2, axes=1) * dt, axis=-1)
        thrusts = tau / k
        aging = prob.aging.objective(thrusts, dt, af)
        objectives = np.stack((length, harsh, t_f, energy, aging), axis=-1)

        parts = np.zeros((b, len(VIOLATIONS)))
        if prob.world.obstacles:
            need = prob.safety_radius_m + self.clearance_margin_m
            min_sd = np.full(b, np.inf)
            for o, scale in zip(prob.world.obstacles, self._scales, strict=True):
                pen, o_min = o.penetration_xyz(*pos, need)
                parts[:, 0] += pen.mean(axis=-1) / scale
                np.minimum(min_sd, o_min, out=min_sd)
            min_clear = min_sd - prob.safety_radius_m
        else:
            min_clear = np.full(b, np.inf)
        for i in range(3):
            parts[:, 1 + i] = np.maximum(np.abs(vel[i]) * (1.0 / self._v_lim[i]) - 1.0, 0.0).mean(axis=-1)
        tv = np.maximum(tau * (1.0 / self._tau_hi) - 1.0, 0.0) + np.maximum(
            (self._tau_lo - tau) * (1.0 / af.tau_max_nm), 0.0)
        parts[:, 4] = tv.sum(axis=0).mean(axis=-1)
        if prob.world.bounded:
            parts[:, 5] = prob.world.bounds_excess_xyz(*pos).mean(axis=-1)
        if prob.world.geofence is not None:  # the safety sphere inside the fence, as for an obstacle (eq. 11)
            need = prob.safety_radius_m + self.clearance_margin_m
            fence_d = prob.world.geofence.signed_distance_xyz(*pos)
            parts[:, 9] = np.maximum(need - fence_d, 0.0).mean(axis=-1) / (prob.safety_radius_m + 1.0)
        # the ends as the trajectory must reach them: yaw continuous from the start (a goal yaw of pi and of -pi is
        # one heading, reached by the leg's turn), so the error is a distance on the circle, not of raw angles
        start, goal = self.space.route[0], self.space.route[-1]
        bnd = np.abs(d[0, :, :, 0].T - start).sum(-1) + np.abs(d[0, :, :, -1].T - goal).sum(-1)
        parts[:, 6] = np.where(bnd > 1e-9, bnd, 0.0)  # round-off of an exact interpolation is not a violation
        if prob.moving_obstacles:
            parts[:, 7] = self._separation(pos, t_f)
        speeds = np.sqrt(np.maximum(thrusts, 0.0) / af.thrust_coef_ns2)
        shaft_energy = np.sum(np.sum(tau * speeds, axis=0) * dt, axis=-1)
        if prob.energy_budget_j is not None:
            budget = prob.energy_budget_j * (1.0 - self.limit_margin)
            parts[:, 8] = np.maximum(shaft_energy / budget - 1.0, 0.0)
        violation = parts @ self._omega
        relaxed = objectives.copy()
        relaxed[:, 0] *= 1.0 + prob.weighting.beta * violation
        m_sq = st.torques[0] ** 2 + st.torques[1] ** 2 + st.torques[2] ** 2
        return Evaluation(
            objectives=objectives,
            relaxed=relaxed,
            violation=violation,
            parts=parts,
            body_torque_integral=np.sum(m_sq * dt, axis=-1),
            shaft_energy_j=shaft_energy,
            min_clearance_m=min_clear,
        )

    def _separation(self, pos: tuple[Array, Array, Array], t_f: Array) -> Array:
        """Mean shortfall of separation from every moving obstacle, over the samples, plus the shortfall of
        the others' closest approach to this vehicle's goal after its own t_f (it hovers there)."""
        t = t_f[:, None] * self.tau[None, :]  # (B, M) absolute times
        total = np.zeros(t_f.size)
        for sep, tg, pg, suffix in self._movers:
            need = sep + self.clearance_margin_m + 1e-3  # + the tabulation's interpolation error
            f = np.clip(t / MOVER_DT_S, 0.0, tg.size - 1.0)
            i0 = np.minimum(f.astype(np.intp), tg.size - 2) if tg.size > 1 else np.zeros(f.shape, np.intp)
            w = f - i0 if tg.size > 1 else np.zeros(f.shape)
            i1 = np.minimum(i0 + 1, tg.size - 1)
            d2 = 0.0
            for k in range(3):
                q = pg[i0, k] * (1.0 - w) + pg[i1, k] * w
                d2 = d2 + (pos[k] - q) ** 2
            total += np.maximum(need - np.sqrt(d2), 0.0).mean(axis=-1) / sep
            after = suffix[np.clip(np.ceil(t_f / MOVER_DT_S).astype(np.intp), 0, tg.size - 1)]
            total += np.maximum(need - after, 0.0) / sep
        return total

    def trajectory(self, x: ArrayLike) -> Trajectory:
        vals, t_f = self.space.knots(x)
        return Trajectory(self.path, self.time_law, vals[0], float(t_f[0]))
