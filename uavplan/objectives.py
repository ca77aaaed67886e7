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

from . import kernels
from .aging import PhysicalAging
from .constraints import VIOLATIONS, columns_of, constraints_of
from .errors import MissionError
from .flatness import state_components
from .kernels import AVAILABLE as _COMPILED
from .kernels import adaptive_flight, dynamics_grid, flight
from .problem import OBJECTIVES, MissionProblem, SwarmSamples
from .trajectory import (
    _FALLING,
    AdaptiveLaws,
    AdaptiveTimeLaw,
    PathModel,
    SVRPath,
    TimeLaw,
    Trajectory,
    WarpFitter,
    adaptive_derivatives,
    apply_weights,
    compose,
    hermite_rows,
)

Array = NDArray[np.float64]
RAMP_SAMPLES = 16
"""Dynamics samples in each ramp of an adaptive law (ends included)."""
PLATEAU_SAMPLES = 32
"""Dynamics samples between the ramps of an adaptive law."""
TABLE_GRID = 65
"""Points of the path-parameter grid on which the adaptive laws' paths are tabulated (and their warps fitted)."""
__all__ = ["OBJECTIVE_EVALUATIONS", "VIOLATIONS", "AdaptiveSamples", "DecisionSpace", "Evaluation", "Evaluator"]


def _length(s: SwarmSamples) -> Array:
    if s.compiled and kernels.AVAILABLE:
        return kernels.norm_integral(s.derivatives, 1, 3, s.dt)
    vel = s.derivatives[1]
    return np.sum(np.sqrt(vel[0] ** 2 + vel[1] ** 2 + vel[2] ** 2) * s.dt, axis=-1)


def _harshness(s: SwarmSamples) -> Array:
    if s.compiled and kernels.AVAILABLE:
        return kernels.norm_integral(s.derivatives, 3, 4, s.dt)
    jerk = s.derivatives[3]
    return np.sum(np.sqrt(jerk[0] ** 2 + jerk[1] ** 2 + jerk[2] ** 2 + jerk[3] ** 2) * s.dt, axis=-1)


def _time(s: SwarmSamples) -> Array:
    return s.t_f


def _energy(s: SwarmSamples) -> Array:
    r = np.asarray(s.problem.torque_weights, dtype=np.float64)
    if s.compiled and kernels.AVAILABLE:
        return kernels.weighted_square_integral(s.rotor_torques_nm, r, s.dt)
    return np.sum(np.tensordot(r, s.rotor_torques_nm ** 2, axes=1) * s.dt, axis=-1)


def _aging(s: SwarmSamples) -> Array:
    af, model = s.problem.airframe, s.problem.aging
    # the compiled figures only where the model's objective is PhysicalAging's own (a subclass may redefine it)
    if s.compiled and isinstance(model, PhysicalAging) and type(model).objective is PhysicalAging.objective:
        return model.compiled_objective(s.rotor_torques_nm / af.torque_ratio_m, s.dt, af)
    return model.objective(s.rotor_torques_nm / af.torque_ratio_m, s.dt, af)


OBJECTIVE_EVALUATIONS = {"length": _length, "harshness": _harshness, "time": _time, "energy": _energy,
                         "aging": _aging}
"""How the swarm evaluates each objective of :data:`uavplan.problem.OBJECTIVES` on B candidates' samples (B,)."""


@dataclass(frozen=True)
class Evaluation:
    """Figures of B candidates.

    objectives : (B, n_objectives) in the order of ``OBJECTIVES``: f1 length m, f2 harshness, f3 t_f s, f4 energy
        N^2 m^2 s, f5 aging (life fraction).
    relaxed : the same with z1 = f1 (1 + beta <v_t>).
    violation : (B,) <v_t> (eq. 17); exactly 0 for a candidate that meets every sampled constraint.
    parts : (B, n_columns) the mean violations in the order of the evaluator's ``columns`` (the built-in
        :data:`uavplan.constraints.VIOLATIONS`, then the problem's own constraints' columns).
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


@dataclass(frozen=True)
class AdaptiveSamples:
    """B candidates flown with their adaptive laws: derivatives (5, 4, B, Md) of (x, y, z, yaw) on each one's
    dynamics grid, t_f (B,) s, that grid's quadrature weights dt (B, Md) s, positions (3, B, Mp) m on the
    uniform grid of the evaluator's n_samples (clearance, flight volume, separation), ramp fractions (B,) and
    warp terms (B, K)."""

    derivatives: Array
    t_f: Array
    dt: Array
    positions: Array
    rho: Array
    warp: Array
    positions_tau: Array
    """(B, Mp) tau of the position samples (the uniform grid, or the dynamics grid where it serves)."""
    flown: tuple[Array, Array, Array] | None = None
    """Rotor torques (4, B, Md) N m, shaft energy (B,) J and body torque integral (B,) N^2 m^2 s where the compiled
    kernel computed them with the derivatives (:func:`uavplan.kernels.flight`), else None."""


class DecisionSpace:
    """Maps decision vectors (B, n) to knot values (B, N + 2, 4) and t_f (B,)."""

    def __init__(self, problem: MissionProblem, n_waypoints: int, t_f_min_s: float, peak_rate: float = 1.0, *,
                 search_scale: float = 1.0, search_include: Array | None = None,
                 law_bounds: tuple[Array, Array] | None = None, time_factor_max: float | None = None) -> None:
        self.problem, self.n_waypoints = problem, n_waypoints
        law_lo, law_hi = law_bounds if law_bounds is not None else (np.empty(0), np.empty(0))
        self.n_law = int(np.size(law_lo))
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
        self.lower = np.concatenate([np.tile(lo4[self.free_axes], n_waypoints), law_lo, [t_f_min_s]])
        self.upper = np.concatenate([np.tile(hi4[self.free_axes], n_waypoints), law_hi,
                                     [float(problem.t_max_s or np.inf)]])
        self.t_f_bounds = (float(self.lower[-1]), float(self.upper[-1]))
        if time_factor_max is not None:  # the last variable is a time factor k, not t_f
            self.lower[-1], self.upper[-1] = 1.0, time_factor_max
        if self.t_f_bounds[0] >= self.t_f_bounds[1]:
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
        """(B, N + 2, 4) knot values and (B,) last variable (t_f, or the adaptive laws' time factor k) of decision
        vectors x (B, n)."""
        xa = np.atleast_2d(np.asarray(x, float))
        b = xa.shape[0]
        vals = np.broadcast_to(self.base, (b,) + self.base.shape).copy()
        wp = xa[:, :self.n_waypoints * self.free_axes.size].reshape(b, self.n_waypoints, self.free_axes.size)
        vals[:, self.free_index[:, None], self.free_axes[None, :]] = wp
        return vals, xa[:, -1].copy()

    def law_variables(self, x: ArrayLike) -> Array:
        """(B, n_law) the time law's own decision variables (between the waypoints and t_f)."""
        xa = np.atleast_2d(np.asarray(x, float))
        return xa[:, xa.shape[1] - 1 - self.n_law:-1]

    def encode(self, waypoints: ArrayLike, t_f: float, law: ArrayLike = ()) -> Array:
        """Decision vector from intermediate waypoints (N, 4) (or (N, 3)), the time law's variables and t_f (or
        the time factor k)."""
        w = np.asarray(waypoints, float)
        lv = np.asarray(law, float)
        if lv.size != self.n_law:
            raise MissionError(f"{self.problem.name}: the time law takes {self.n_law} decision variables, "
                               f"got {lv.size}")
        return np.concatenate([w[:, self.free_axes].ravel(), lv, [t_f]])


class Evaluator:
    """Evaluates candidates of ``problem`` flown as ``path`` composed with ``time_law`` on a fixed grid.

    ``time_law`` is one law for every candidate (:class:`CruiseTimeLaw`, :class:`LinearTimeLaw`) or the
    :class:`AdaptiveLaws` family, whose variables (ramp duration, warp strength) each candidate carries in its
    decision vector and whose warp is fitted to each candidate's own path.

    Parameters
    ----------
    n_samples : int, default 96. Samples per trajectory for the objectives and (margined) constraints.
    clearance_margin_m : float, default 0.02. Extra clearance asked of the sampled trajectory, so that the
        dense certification between samples passes.
    limit_margin : float, default 0.01. Fraction by which the sampled speed and torque limits are tightened.
    chord_samples : int or None. The sample count the chord rule alone asks (see planner.swarm_sampling); for
        the adaptive laws, where it is at most their dynamics grid's, the positions are that grid's.
    search_scale, search_include : the waypoints' search box (:meth:`MissionProblem.waypoint_bounds`).
    """

    def __init__(self, problem: MissionProblem, path: PathModel, time_law: TimeLaw | AdaptiveLaws, *,
                 n_waypoints: int, n_samples: int = 96, clearance_margin_m: float = 0.02,
                 limit_margin: float = 0.01, chord_samples: int | None = None, search_scale: float = 1.0,
                 search_include: Array | None = None) -> None:
        self.problem, self.path, self.time_law = problem, path, time_law
        self.n_samples = n_samples
        self.clearance_margin_m, self.limit_margin = clearance_margin_m, limit_margin
        self.adaptive = isinstance(time_law, AdaptiveLaws)
        if isinstance(time_law, AdaptiveLaws):
            # k up to the problem's t_max over its straight-line bound, so that t_f reaches t_max_s as with t_f
            k_max = max(time_law.time_factor_max, float(problem.t_max_s or 0.0) / max(problem.min_time_s, 1e-9))
            self.space = DecisionSpace(problem, n_waypoints, self.t_f_floor_s, time_law.peak_rate,
                                       search_scale=search_scale, search_include=search_include,
                                       law_bounds=(time_law.lower, time_law.upper), time_factor_max=k_max)
        else:
            self.space = DecisionSpace(problem, n_waypoints, self.t_f_floor_s, time_law.peak_rate,
                                       search_scale=search_scale, search_include=search_include)
        self.tau = np.linspace(0.0, 1.0, n_samples)
        w = np.full(n_samples, 1.0 / (n_samples - 1))
        w[[0, -1]] *= 0.5
        self.quad = w  # trapezoid weights on tau; integral over t = t_f * sum(w g)
        if isinstance(time_law, AdaptiveLaws):
            # the path and its derivatives up to order 5 on a grid of its parameter (one matmul for the swarm),
            # interpolated (cubic Hermite) at each candidate's own samples: for the RBF paths, with h = 1/64,
            # the error h^4/384 |P^(k+4)| is about 1e-7 of each derivative's scale; the fitter reads the same grid
            self._fitter = WarpFitter(n_grid=TABLE_GRID)
            # where the chord rule asks no more samples than the dynamics grid has, that grid also serves the
            # clearance (a candidate it leaves too sparse pays the larger clearance its spacing needs)
            self._positions_on_dynamics_grid = chord_samples is not None and chord_samples <= 1.25 * (
                2 * RAMP_SAMPLES + PLATEAU_SAMPLES)
            self._table_weights = np.stack([path.weights(self._fitter.grid, k) for k in range(6)])  # (6, G, n)
            self._table_weights_t = np.ascontiguousarray(self._table_weights.reshape(-1, path.knots.size).T)
            self._ramp = np.linspace(0.0, 1.0, RAMP_SAMPLES)
            self._mid = np.linspace(0.0, 1.0, PLATEAU_SAMPLES + 2)[1:-1]
            self._falling = np.ascontiguousarray(_FALLING[:, :self._fitter.n_modes + 2])
        else:
            self.law = time_law.derivatives(self.tau)
            self._weights = np.stack([path.weights(self.law[0], k) for k in range(5)])  # (5, M, n_knots)
        self._v_lim = np.asarray(problem.v_max_mps) * (1.0 - limit_margin)
        self.constraints = constraints_of(problem)
        """Every constraint of the problem, in the order of the penalty columns."""
        self.columns = columns_of(self.constraints)
        """The penalty columns (names of ``Evaluation.parts``' columns and of omega's weights)."""
        self._omega = problem.weighting.omega.as_array(self.columns)
        self._penalties = []  # (first column, constraint, what it prepared) of the active constraints
        first = 0
        for c in self.constraints:
            if c.active(problem):
                self._penalties.append((first, c, c.prepare(problem, clearance_margin_m, limit_margin)))
            first += len(c.columns)
        self.evaluations = 0
        self.eval_time_s = 0.0
        self.compiled = _COMPILED
        """Evaluate with the compiled kernels (:mod:`uavplan.kernels`): the laws, paths and warps, the flight and the
        rotors, the built-in objectives and penalties (through :attr:`SwarmSamples.compiled`); False: the NumPy
        reference (the same figures to round-off)."""

    @property
    def t_f_floor_s(self) -> float:
        """Shortest t_f worth searching: the straight line at v_max with this time law's peak rate (the
        adaptive laws' peak rate is a candidate's own, >= 1: the straight line at v_max bounds them all)."""
        if self.adaptive:
            return self.problem.min_time_s
        return self.problem.min_time_s * self.time_law.peak_rate

    def _dynamics_grid(self, rho: Array) -> tuple[Array, Array]:
        """Per candidate (B,): tau (B, Md) of the dynamics samples, dense in the ramps (RAMP_SAMPLES each,
        ends included) and PLATEAU_SAMPLES between, and their trapezoid weights (B, Md) on [0, 1]."""
        if self.compiled:
            return dynamics_grid(rho, self._ramp, self._mid)
        r = rho[:, None]
        ramp, mid = self._ramp[None, :], self._mid[None, :]
        tau = np.hstack((r * ramp, r + (1.0 - 2.0 * r) * mid, 1.0 - r * ramp[:, ::-1]))
        gap = np.diff(tau, axis=1)
        w = np.zeros_like(tau)
        w[:, :-1] += 0.5 * gap
        w[:, 1:] += 0.5 * gap
        return tau, w

    def _adaptive(self, x: ArrayLike) -> AdaptiveSamples:
        """The candidates' adaptive laws and their samples (see :class:`AdaptiveSamples`)."""
        assert isinstance(self.time_law, AdaptiveLaws)
        vals, k = self.space.knots(x)
        lv = self.space.law_variables(x)
        rho = np.minimum(np.exp(lv[:, 0]), 0.5)
        b, d = vals.shape[0], vals.shape[2]
        vary = np.flatnonzero(np.ptp(vals, axis=1).max(axis=0) > 0.0)  # fixed altitude or yaw: constant
        sub = np.ascontiguousarray(vals[:, :, vary])
        rows = np.moveaxis(sub, 1, 2).reshape(-1, sub.shape[1])  # (B Dv, n_knots)
        tabulate = isinstance(self.path, SVRPath) and bool(np.all(self.path.engine.is_linear_for(rows)))
        g = self._fitter.grid.size
        on_grid = self._positions_on_dynamics_grid
        uniform = np.broadcast_to(self.tau, (b, self.tau.size))
        if tabulate and self.compiled:  # from the tabulated paths (B, Dv, 6, G) on, one compiled call
            table = (rows @ self._table_weights_t).reshape(b, vary.size, 6, g)
            d_t, t_f, dt, pos, coef, tau_d, tau, shaft, torque = adaptive_flight(
                table, vary, np.ascontiguousarray(vals[:, 0, :].T), rho, lv[:, 1], k,
                np.asarray(self.problem.v_max_mps), self.time_law.lateral_acc_mps2, self._fitter, self._ramp,
                self._mid, self._falling, self._v_lim, self.space.t_f_bounds,
                None if on_grid else np.ascontiguousarray(uniform), self.problem.airframe)
            return AdaptiveSamples(d_t, t_f, dt, pos, rho, coef, tau_d if on_grid else uniform, (tau, shaft, torque))
        if tabulate:  # (6, G, B, Dv)
            table = (self._table_weights.reshape(6 * g, -1) @ np.moveaxis(sub, 1, 0).reshape(sub.shape[1], -1)
                     ).reshape(6, g, b, vary.size)
        else:  # the QP path (active box constraints) or a piecewise path model: evaluated directly
            table = self.path.evaluate(sub, self._fitter.grid, orders=3).transpose(0, 3, 2, 1)
        d1 = np.zeros((3, b, g))
        d2 = np.zeros_like(d1)
        for j, ax in enumerate(vary):
            if ax < 3:
                d1[ax], d2[ax] = table[1, :, :, j].T, table[2, :, :, j].T
        coef = self._fitter.fit(d1, d2, self.problem.v_max_mps, np.full(k.size, self.time_law.lateral_acc_mps2),
                                lv[:, 1], compiled=self.compiled)
        tau_d, w_d = self._dynamics_grid(rho)
        law = adaptive_derivatives(tau_d, rho, coef)  # (5, B, Md)

        def path_at(s: Array, orders: int) -> Array:  # (orders, 4, B, M)
            if not tabulate:
                return self.path.evaluate_at(vals, s, orders)
            pd = hermite_rows(table[:orders + 1], s, orders)  # (orders, B, M, Dv) of the varying axes
            out = np.zeros((orders, d, b, s.shape[1]))
            out[0] = vals[:, 0, :].T[:, :, None]
            out[:, vary] = np.moveaxis(pd, 3, 1)
            return out

        p = path_at(law[0], 5)
        pos = p[0, :3] if on_grid else path_at(adaptive_derivatives(self.tau, rho, coef, orders=1)[0], 1)[0, :3]
        # the duration at which the sampled speed touches the (tightened) limit on its worst axis (the peak of
        # |v_i| / v_lim,i at t_f = 1 s); a hair longer so that k = 1 is not a violation by round-off
        peak = (np.abs(p[1, :3] * law[1][None]) / self._v_lim[:, None, None]).max(axis=(0, 2))
        t_f = np.clip(k * (peak * (1.0 + 1e-9)), *self.space.t_f_bounds)
        tau_pos = tau_d if on_grid else uniform
        dt = t_f[:, None] * w_d
        if self.compiled:  # the derivatives and the rotors in one compiled pass
            d_t, *flown = flight(p, law, t_f, dt, self.problem.airframe)
            return AdaptiveSamples(d_t, t_f, dt, pos, rho, coef, tau_pos, (flown[0], flown[1], flown[2]))
        return AdaptiveSamples(compose(p, law, t_f), t_f, dt, pos, rho, coef, tau_pos)

    def derivatives(self, x: ArrayLike) -> tuple[Array, Array]:
        """(5, 4, B, M) time derivatives of (x, y, z, yaw) on the grid, and t_f (B,). For the adaptive laws the
        grid is each candidate's dynamics grid (:meth:`_dynamics_grid`), not the uniform one."""
        if self.adaptive:
            a = self._adaptive(x)
            return a.derivatives, a.t_f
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
        prob, af = self.problem, self.problem.airframe
        if self.adaptive:  # dynamics on each candidate's own grid, positions on the uniform one
            a = self._adaptive(x)
            d, t_f, dt = a.derivatives, a.t_f, a.dt
            pos = (a.positions[0], a.positions[1], a.positions[2])
            tau_pos = a.positions_tau
            flown = a.flown
        else:
            d, t_f = self.derivatives(x)
            dt = t_f[:, None] * self.quad[None, :]  # (B, M) quadrature weights in s
            pos = (d[0, 0], d[0, 1], d[0, 2])
            tau_pos = self.tau[None, :]
            flown = None
            if self.compiled:
                _, tau_c, shaft_c, torque_c = flight(d, None, t_f, dt, af)
                flown = (tau_c, shaft_c, torque_c)
        if flown is None:  # the NumPy reference
            acc, jerk, snap = ((dk[0], dk[1], dk[2]) for dk in d[2:])
            st = state_components(acc, jerk, snap, d[0, 3], d[1, 3], d[2, 3], af)
            k = af.torque_ratio_m
            tau = np.stack(st.rotor_thrusts_n) * k  # (4, B, M)
            speeds = np.sqrt(np.maximum(tau / k, 0.0) / af.thrust_coef_ns2)
            shaft_energy = np.sum(np.sum(tau * speeds, axis=0) * dt, axis=-1)
            torque_integral = np.sum((st.torques[0] ** 2 + st.torques[1] ** 2 + st.torques[2] ** 2) * dt, axis=-1)
        else:
            tau, shaft_energy, torque_integral = flown
        b = t_f.size
        self.evaluations += b
        samples = SwarmSamples(prob, pos, tau_pos, t_f, d, dt, tau, shaft_energy, self.space.route,
                               self.clearance_margin_m, self.limit_margin, compiled=self.compiled)
        objectives = np.stack([OBJECTIVE_EVALUATIONS[name](samples) for name in OBJECTIVES], axis=-1)
        parts = np.zeros((b, len(self.columns)))
        for first, constraint, prepared in self._penalties:
            parts[:, first:first + len(constraint.columns)] = constraint.penalty(samples, prepared)
        violation = parts @ self._omega
        relaxed = objectives.copy()
        relaxed[:, 0] *= 1.0 + prob.weighting.beta * violation
        return Evaluation(
            objectives=objectives,
            relaxed=relaxed,
            violation=violation,
            parts=parts,
            body_torque_integral=torque_integral,
            shaft_energy_j=shaft_energy,
            min_clearance_m=samples.figures.get("min_clearance_m", np.full(b, np.inf)),
        )

    def trajectory(self, x: ArrayLike) -> Trajectory:
        return self.trajectories(np.atleast_2d(np.asarray(x, float))[:1])[0]

    def trajectories(self, x: ArrayLike) -> list[Trajectory]:
        """The trajectories of decision vectors x (B, n), from one batched evaluation of their laws (so their
        t_f equal the batch's f3 exactly)."""
        vals, t_f = self.space.knots(x)
        if isinstance(self.time_law, AdaptiveLaws):
            a = self._adaptive(x)
            return [Trajectory(self.path, AdaptiveTimeLaw(float(a.rho[i]), tuple(a.warp[i])), vals[i], float(a.t_f[i]))
                    for i in range(t_f.size)]
        return [Trajectory(self.path, self.time_law, vals[i], float(t_f[i])) for i in range(t_f.size)]
