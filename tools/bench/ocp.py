"""The physical limit of t_f: a minimum-time optimal control problem on the same airframe and constraints.

Formulation (see shared/reference/limits.md): flat outputs x, y at fixed altitude with yaw 0; states p, v, a, j
per axis at N + 1 nodes, snap piecewise constant on N equal intervals of h = T / N and integrated exactly (a
quartic per interval). Constraints at theta = 0, 1/2, 1 of every interval, with that interval's snap (so both
one-sided values at every node): per-axis |v| <= v_max, each rotor's drag torque in [0, tau_max] through the
flatness map (uavplan.flatness.state_components itself, evaluated on CasADi symbols), clearance from every
obstacle's section at the flight altitude, the flight volume; hover at both ends (v = a = j = 0). Tightened by
1e-4 m/s, 1 mm and 2e-6 N m for the gaps between constraint points. Solved by IPOPT (MUMPS), warm-started from
a uavplan plan sampled at the nodes with its exact derivatives.

The optimum is then judged by the benchmark's shared certificate; when it fails by a hair the trajectory is
stretched in time by the smallest factor (on a short geometric ladder) that passes, and that stretched t_f is
the reported, verified and achievable figure (an upper bound on the true limit of the continuous problem).

Obstacles at the flight altitude: vertical cylinders and spheres are discs (exact distance); boxes are
rotated rectangles (exact distance, smoothed by 1e-6 m inside the square root); meshes use their section's
convex hull as half-planes (max of the edge distances: a lower bound of the distance, so the OCP is
conservative there and its t_f an upper bound).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavplan.flatness import FlatOutputs, state_components
from uavplan.obstacles import Box, Sphere, VerticalCylinder
from uavplan.problem import MissionProblem
from uavplan.trajectory import flat_from_derivatives

Array = NDArray[np.float64]
V_TIGHTEN_MPS = 1e-4
CLEARANCE_TIGHTEN_M = 1e-3
TORQUE_TIGHTEN_NM = 2e-6
STRETCH_LADDER = (1.0, 1.0002, 1.0005, 1.001, 1.002, 1.005, 1.01, 1.02)


@dataclass(frozen=True)
class _Rest:
    name: str = "ocp"
    rest_to_rest: bool = True


@dataclass(frozen=True)
class SnapTrajectory:
    """Piecewise-constant snap in x and y at a fixed altitude, yaw 0: the OCP's trajectory behind the
    interface of :class:`uavplan.trajectory.Trajectory` that the certificate and the scorer read."""

    nodes: Array  # (N + 1, 2, 4): p, v, a, j of x and y at the nodes
    snap: Array  # (N, 2)
    h_s: float
    z_m: float
    time_law: _Rest = _Rest()

    @property
    def t_f(self) -> float:
        return self.h_s * self.snap.shape[0]

    def stretched(self, factor: float) -> SnapTrajectory:
        """The same path flown ``factor`` times slower: derivative k scales by factor^-k."""
        scale = factor ** -np.arange(4.0)
        return SnapTrajectory(self.nodes * scale, self.snap * factor ** -4.0, self.h_s * factor, self.z_m)

    def derivatives(self, t: ArrayLike) -> Array:
        """(5, M, 4) derivatives of (x, y, z, yaw) up to snap at times t (s, clipped to [0, t_f])."""
        ta = np.clip(np.atleast_1d(np.asarray(t, float)), 0.0, self.t_f)
        n = self.snap.shape[0]
        k = np.clip((ta / self.h_s).astype(int), 0, n - 1)
        dt = (ta - k * self.h_s)[:, None]
        p, v, a, j = (self.nodes[k, :, i] for i in range(4))
        s = self.snap[k]
        out = np.zeros((5, ta.size, 4))
        out[0, :, :2] = p + v * dt + a * dt**2 / 2 + j * dt**3 / 6 + s * dt**4 / 24
        out[1, :, :2] = v + a * dt + j * dt**2 / 2 + s * dt**3 / 6
        out[2, :, :2] = a + j * dt + s * dt**2 / 2
        out[3, :, :2] = j + s * dt
        out[4, :, :2] = s
        out[0, :, 2] = self.z_m
        return out

    def positions(self, t: ArrayLike) -> Array:
        ta = np.asarray(t, float)
        return self.derivatives(ta.ravel())[0, :, :3].reshape(ta.shape + (3,))

    def flat_outputs(self, t: ArrayLike) -> FlatOutputs:
        return flat_from_derivatives(self.derivatives(t))


@dataclass
class OCPResult:
    converged: bool
    status: str
    t_f_optimum_s: float  # IPOPT's T
    t_f_s: float  # after the smallest stretch that passes the certificate (nan if none did)
    stretch: float
    trajectory: SnapTrajectory | None
    certified: bool
    reasons: list[str]
    n_intervals: int
    wall_s: float
    notes: list[str] = field(default_factory=list)


def supported(problem: MissionProblem) -> str | None:
    """None when the OCP can be posed for ``problem``, else why not."""
    if not problem.fixed_altitude:
        return "altitude not fixed (the OCP flies x, y at one altitude)"
    if problem.optimise_yaw or problem.start[3] != 0.0 or problem.goal[3] != 0.0:
        return "yaw not fixed at 0"
    if problem.via or problem.moving_obstacles:
        return "via points or moving obstacles"
    return None


def _obstacle_terms(problem: MissionProblem, ca: Any) -> list[Any]:
    """Functions (x, y) -> expression that must be >= 0 for each obstacle at the flight altitude."""
    z = float(problem.start[2])
    need = problem.safety_radius_m + CLEARANCE_TIGHTEN_M
    terms: list[Any] = []
    for o in problem.world.obstacles:
        if isinstance(o, VerticalCylinder):
            if not (o.z_min_m - need <= z <= o.z_max_m + need):
                continue
            cx, cy, r = *o.center_xy_m, o.radius_m

            def disc(x: Any, y: Any, cx: float = cx, cy: float = cy, r: float = r) -> Any:
                return (x - cx) ** 2 + (y - cy) ** 2 - (r + need) ** 2

            terms.append(disc)
        elif isinstance(o, Sphere):
            (cx, cy, cz), r = o.center_m, o.radius_m
            rr = (r + need) ** 2 - (z - cz) ** 2
            if rr <= 0:
                continue

            def ball(x: Any, y: Any, cx: float = cx, cy: float = cy, rr: float = rr) -> Any:
                return (x - cx) ** 2 + (y - cy) ** 2 - rr

            terms.append(ball)
        elif isinstance(o, Box):
            (cx, cy, cz), (sx, sy, sz), yaw = o.center_m, o.size_m, o.yaw_rad
            if abs(z - cz) > sz / 2 + need:
                continue
            c, s = math.cos(yaw), math.sin(yaw)

            def box(x: Any, y: Any, cx: float = cx, cy: float = cy, hx: float = sx / 2, hy: float = sy / 2,
                    c: float = c, s: float = s) -> Any:
                qx = ca.fabs(c * (x - cx) + s * (y - cy)) - hx
                qy = ca.fabs(-s * (x - cx) + c * (y - cy)) - hy
                return ca.fmax(qx, 0) ** 2 + ca.fmax(qy, 0) ** 2 + 1e-12 - need**2

            terms.append(box)
        else:  # a mesh: half-planes of the convex hull of its section (conservative)
            sec = o.cross_section(z, outer=True)
            if sec is None or sec.is_empty:
                continue
            corners = np.asarray(sec.convex_hull.exterior.coords)[:-1]
            if corners.shape[0] < 3:
                continue
            ctr = corners.mean(axis=0)
            edges = []
            for a, b in zip(corners, np.roll(corners, -1, axis=0), strict=True):
                t = b - a
                nrm = np.array([t[1], -t[0]]) / np.linalg.norm(t)
                if np.dot(nrm, ctr - a) > 0:
                    nrm = -nrm
                edges.append((nrm, float(np.dot(nrm, a))))

            def hull(x: Any, y: Any, edges: list[tuple[Array, float]] = edges) -> Any:
                d = [e[0][0] * x + e[0][1] * y - e[1] for e in edges]
                m = d[0]
                for di in d[1:]:
                    m = ca.fmax(m, di)
                return m - need

            terms.append(hull)
    return terms


def solve(problem: MissionProblem, warm: Any, *, n_intervals: int = 100, max_iter: int = 3000,
          max_cpu_time_s: float = 120.0, certifier: Any = None) -> OCPResult:
    """Minimum-time trajectory for ``problem`` warm-started from ``warm`` (anything with ``t_f`` and
    ``derivatives(t)``, e.g. a uavplan plan). ``certifier(traj) -> (ok, reasons)`` judges the optimum (and the
    stretched candidates); by default :func:`uavplan.certificate.certify` at 1 ms on the problem itself."""
    import casadi as ca

    try:
        ca.GlobalOptions.setNumpyMode(-1)  # the flatness map runs numpy arithmetic on CasADi symbols
    except AttributeError:
        pass
    why = supported(problem)
    t0 = time.perf_counter()
    if why is not None:
        return OCPResult(False, f"unsupported: {why}", math.nan, math.nan, math.nan, None, False, [why],
                         n_intervals, 0.0)
    af = problem.airframe
    n = n_intervals
    z = float(problem.start[2])
    v_lim = np.asarray(problem.v_max_mps[:2]) - V_TIGHTEN_MPS
    lo, hi = np.asarray(problem.world.bounds_min_m), np.asarray(problem.world.bounds_max_m)
    obstacles = _obstacle_terms(problem, ca)

    opti = ca.Opti()
    T = opti.variable()
    X = opti.variable(8, n + 1)  # rows: p, v, a, j of x; then of y
    S = opti.variable(2, n)
    h = T / n

    def at(k: int, theta: float) -> tuple[Any, Any, Any, Any]:
        """p, v, a, j (each a 2-vector) at theta h into interval k."""
        dt = theta * h
        p, v, a, j = X[0:8:4, k], X[1:8:4, k], X[2:8:4, k], X[3:8:4, k]
        s = S[:, k]
        return (p + v * dt + a * dt**2 / 2 + j * dt**3 / 6 + s * dt**4 / 24,
                v + a * dt + j * dt**2 / 2 + s * dt**3 / 6, a + j * dt + s * dt**2 / 2, j + s * dt)

    zero = np.zeros(1)
    for k in range(n):
        p1, v1, a1, j1 = at(k, 1.0)
        opti.subject_to(X[0:8:4, k + 1] == p1)
        opti.subject_to(X[1:8:4, k + 1] == v1)
        opti.subject_to(X[2:8:4, k + 1] == a1)
        opti.subject_to(X[3:8:4, k + 1] == j1)
        for theta in (0.0, 0.5, 1.0):
            p, v, a, j = at(k, theta)
            s = S[:, k]
            opti.subject_to(opti.bounded(-v_lim, v, v_lim))
            sym: Any = state_components  # the numpy code runs on CasADi symbols as it is
            st = sym((a[0], a[1], 0.0), (j[0], j[1], 0.0), (s[0], s[1], 0.0), zero, zero, zero, af)
            tau = ca.vertcat(*st.rotor_thrusts_n) * af.torque_ratio_m
            opti.subject_to(opti.bounded(TORQUE_TIGHTEN_NM, tau, af.tau_max_nm - TORQUE_TIGHTEN_NM))
            for f in obstacles:
                opti.subject_to(f(p[0], p[1]) >= 0)
            for i in range(2):
                if math.isfinite(lo[i]):
                    opti.subject_to(p[i] >= lo[i] + problem.safety_radius_m * 0.0)
                if math.isfinite(hi[i]):
                    opti.subject_to(p[i] <= hi[i])
    start, goal = np.asarray(problem.start[:2]), np.asarray(problem.goal[:2])
    opti.subject_to(X[0:8:4, 0] == start)
    opti.subject_to(X[0:8:4, n] == goal)
    for i in (1, 2, 3):
        opti.subject_to(X[i:8:4, 0] == 0)
        opti.subject_to(X[i:8:4, n] == 0)
    opti.subject_to(opti.bounded(0.2 * problem.min_time_s, T, 10.0 * float(warm.t_f)))
    opti.minimize(T)

    # warm start: the plan at the nodes with its exact derivatives; snap at the interval midpoints
    tw = float(warm.t_f)
    tn = np.linspace(0.0, tw, n + 1)
    d = np.asarray(warm.derivatives(tn))  # (5, N + 1, 4)
    x0 = np.zeros((8, n + 1))
    for ax in range(2):
        for order in range(4):
            x0[4 * ax + order] = d[order, :, ax]
    opti.set_initial(T, tw)
    opti.set_initial(X, x0)
    opti.set_initial(S, np.asarray(warm.derivatives(tn[:-1] + 0.5 * tw / n))[4, :, :2].T)
    opti.solver("ipopt", {"print_time": False}, {"max_iter": max_iter, "print_level": 0, "sb": "yes",
                                                 "linear_solver": "mumps", "tol": 1e-8,
                                                 "max_cpu_time": float(max_cpu_time_s)})
    notes: list[str] = []
    try:
        sol = opti.solve()
        status, converged = "solved", True
        get = sol.value
    except RuntimeError as e:  # not converged: report, keep the last iterate for the record
        status, converged = f"not converged: {str(e).splitlines()[-1][:120]}", False
        get = opti.debug.value
    t_opt = float(get(T))
    xs = np.asarray(get(X)).reshape(8, n + 1)
    ss = np.asarray(get(S)).reshape(2, n)
    nodes = np.stack([xs[0:4].T, xs[4:8].T], axis=1)  # (N + 1, 2, 4)
    traj = SnapTrajectory(nodes, ss.T.copy(), t_opt / n, z)
    if certifier is None:
        from uavplan.certificate import certify

        def certifier(tr: Any) -> tuple[bool, list[str]]:
            c = certify(tr, problem)  # 1 ms (Resolution's default)
            return c.ok, list(c.reasons)

    ok, reasons, stretch = False, ["not converged"], math.nan
    if converged:
        for factor in STRETCH_LADDER:
            cand = traj if factor == 1.0 else traj.stretched(factor)
            ok, reasons = certifier(cand)
            if ok:
                stretch, traj = factor, cand
                break
        if not ok:
            notes.append(f"certificate fails even stretched by {STRETCH_LADDER[-1]}: {'; '.join(reasons)}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t_cert = t_opt * stretch if ok else math.nan
    return OCPResult(converged, status, t_opt, t_cert, stretch, traj if ok else None, bool(ok), reasons, n,
                     time.perf_counter() - t0, notes)
