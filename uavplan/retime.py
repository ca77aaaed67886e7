"""Time-optimal retiming of a planned path: the same positions, flown as fast as the airframe allows.

The selected plan F(t) = P(s(t / t_f)) keeps its path P and gets a new time law, in three steps:

1. **Time-optimal parametrisation (TOPP)** in the arc length sigma of P under the per-axis speed limits and a
   tangential acceleration limit a(sigma): with u = (d sigma / dt)^2, the speed limits are u <= U(sigma) and
   the acceleration limit |du / d sigma| <= 2 a(sigma). The largest u meeting both (which flies in the least
   time) is min(A(sigma) + min_{sigma' <= sigma} (U - A), B(sigma) + min_{sigma' >= sigma} (U - B)), A and B the
   integrals of 2a from either end, U = 0 at both ends: two running minima, exact on the grid, no loop.
2. **Flyable**: ds/dt of that profile, tabulated every ``step_s`` as a piecewise-constant spline, convolved with
   a triangle of half-width w (two boxes: snap piecewise constant where the profile's acceleration jumps, as
   the minimum-time optimal control problem's is) and two short boxes, is a degree-4 uniform B-spline whose
   coefficients are moving averages of the samples (a box convolution of a uniform B-spline raises its degree
   by one). Its integral, :class:`uavplan.trajectory.SplineTimeLaw`, is C^4 and rests exactly at both ends
   (velocity, acceleration, jerk and snap zero). w and the acceleration limit come from the airframe's room
   for snap (rotor torque against angular acceleration) and for thrust: with bang-bang acceleration a, the
   triangle's snap is a / w^2 and a ramp to speed v costs v / a + 2 w, minimised over a.
3. **Into the rotor-torque limits**: :func:`uavplan.screening.screen` (every 10 ms, with bounds between samples)
   finds where speed or rotor torque would leave its limits; the profile there (the stretch of the path that
   the smoothing window mixes into those instants) gets a lower speed and acceleration limit, by the excess
   ratio's root, and steps 1-2 run again, until the screen passes (at most ``max_passes``).

The path, hence every position it passes through, is unchanged: clearance, flight volume and geofence hold as
they did. The caller certifies the result densely (:func:`uavplan.certificate.certify`) and keeps the original when
it does not pass or is not faster.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from ._validation import Interval, check_params
from .airframe import Airframe
from .flatness import state_components
from .problem import MissionProblem
from .screening import DT_S, Screening, screen
from .trajectory import N_ORDERS, PathModel, SplineTimeLaw, Trajectory, compose

Array = NDArray[np.float64]
TURN_STRIDE = 4
"""The turn speed limit is computed on every 4th point of the path's grid."""


@dataclass(frozen=True)
class RetimeSettings:
    """How :func:`retime` works.

    Parameters
    ----------
    step_s : float, default 0.01. Knot spacing of the new time law (s).
    grid : int, default 801. Points of the path parameter the speed limits are tabulated on.
    max_passes : int, default 12. Repair passes before giving up (the original plan stays).
    screen_dt_s : float, default 0.01. Step of the screening grid (s).
    speed_margin : float, default 2e-3. Share of the speed limits the profile keeps free.
    snap_share : float, default 0.9. Share of the airframe's room for snap the first profile plans with.
    crackle_s : float, default 0.04. Width of the short box that makes snap continuous (s).
    speed_exponent : float, default 0.1. Where the rotor torques leave their room by a ratio e, the repair lowers
        the acceleration limit by 1 / e and the speed limit by e^-speed_exponent.
    kernels : pairs of factors (on w, on a) of the kernels tried, default ((1, 1), (0.75, 0.675)): the
        straight ramp's optimum, which suits long routes, and a narrower kernel with a gentler acceleration,
        which suits short routes whose turns break the ramps up; the fastest that passes is kept.
    grow_passes : int, default 3. Passes after the first law that passes the screen which raise the
        acceleration limit where the rotor torques keep room.
    """

    step_s: float = 0.01
    grid: int = 801
    max_passes: int = 12
    screen_dt_s: float = DT_S
    speed_margin: float = 2e-3
    snap_share: float = 0.9
    crackle_s: float = 0.04
    speed_exponent: float = 0.1
    kernels: tuple[tuple[float, float], ...] = ((1.0, 1.0), (0.75, 0.675))
    grow_passes: int = 3

    _constraints: ClassVar[dict[str, Interval]] = {
        "step_s": Interval(float, 0.0, 0.1, closed="right"), "grid": Interval(int, 16, 100000),
        "max_passes": Interval(int, 1, 1000), "screen_dt_s": Interval(float, 0.0, 0.1, closed="right"),
        "speed_margin": Interval(float, 0.0, 0.5), "snap_share": Interval(float, 0.0, 1.0, closed="right"),
        "crackle_s": Interval(float, 0.0, 1.0),
        "speed_exponent": Interval(float, 0.0, 1.0), "grow_passes": Interval(int, 0, 1000)}

    def __post_init__(self) -> None:
        check_params("RetimeSettings", {k: getattr(self, k) for k in self._constraints}, self._constraints)


@dataclass(frozen=True)
class Retiming:
    """What :func:`retime` did: the new trajectory (None when no profile passed the screen), the profile's
    figures and the last screen."""

    trajectory: Trajectory | None
    t_f_before_s: float
    t_f_s: float
    topp_t_f_s: float
    passes: int
    half_width_s: float
    accel_mps2: float
    screening: Screening | None = field(default=None, repr=False)
    note: str = ""

    @property
    def ok(self) -> bool:
        return self.trajectory is not None


def snap_room(airframe: Airframe, direction: Array, accel_mps2: Array) -> Array:
    """Largest snap (m/s^4) along the unit vectors ``direction`` (..., 3) that keeps every rotor's torque within
    [0, tau_max] while the vehicle accelerates at ``accel_mps2`` (...,) along the same direction (zero jerk,
    yaw 0; rotor torques are linear in snap at fixed acceleration and jerk)."""
    d = np.asarray(direction, float)
    a = np.asarray(accel_mps2, float)[..., None] * d
    zero = np.zeros(a.shape[:-1])

    def torques(snap: Array) -> Array:
        st = state_components((a[..., 0], a[..., 1], a[..., 2]), (zero, zero, zero),
                              (snap[..., 0], snap[..., 1], snap[..., 2]), zero, zero, zero, airframe)
        return np.stack(st.rotor_thrusts_n, axis=-1) * airframe.torque_ratio_m

    base = torques(np.zeros_like(a))
    per = np.abs(torques(d) - base).max(axis=-1)  # the other sign mirrors the pairs of rotors
    room = np.minimum(airframe.tau_max_nm - base.max(axis=-1), base.min(axis=-1))
    return np.maximum(room, 0.0) / np.maximum(per, 1e-12)


def _kernel(v_mps: float, room: tuple[Array, Array], share: float) -> tuple[float, float]:
    """(w s, a m/s^2): the triangle's half-width and the acceleration limit for a ramp to speed ``v_mps``.

    A bang-bang acceleration a held for v / a = 2 w, convolved with the triangle of half-width w, is the
    minimum-time ramp under a snap bound S (snap +S, -S, -S, +S for w each, v = 2 S w^3): so w = (v / 2 S)^(1/3)
    and a = v / 2 w, with S the airframe's room for snap at that acceleration (``room``: accelerations (K,) and
    the snap room at each (K,)), times ``share``. Two rounds settle a."""
    acc, snap = room
    a = float(acc[0])
    w = 0.5
    for _ in range(3):
        s_room = share * float(np.interp(a, acc, snap))
        w = (v_mps / (2.0 * max(s_room, 1e-6))) ** (1.0 / 3.0)
        a = v_mps / (2.0 * w)
    return w, a


def path_rates(path: PathModel, values: Array, problem: MissionProblem, grid: int, *, speed_margin: float,
               snap_share: float, stride: int = TURN_STRIDE) -> tuple[Array, Array, Array]:
    """Arc length (B, G) m, the largest speed along the path (B, G) m/s and the unit tangents (B, G, 3) of B paths
    (knot values (B, n, 4)) on G even points of the path parameter.

    The speed is the lower of the per-axis limits (v_max_i / |tangent_i|, less ``speed_margin``) and the turn
    limit: the largest constant speed at which the rotor torques keep within ``snap_share`` of their room, the
    flat outputs of flight at speed v being v^k d^k P / d sigma^k (the chain rule on s(sigma), whose
    derivatives are taken by differences on the grid), found by bisection on every ``stride``-th point at once,
    each taking the lowest of its own and its neighbours' figures."""
    s = np.linspace(0.0, 1.0, grid)
    d = path.evaluate(np.asarray(values, float), s, orders=N_ORDERS)  # (5, 4, B, G)
    ds = np.linalg.norm(d[1, :3], axis=0)  # (B, G)
    sigma = np.concatenate([np.zeros((ds.shape[0], 1)), np.cumsum(0.5 * (ds[:, 1:] + ds[:, :-1]) * np.diff(s),
                                                                  axis=1)], axis=1)
    tangent = np.moveaxis(d[1, :3] / np.maximum(ds, 1e-12), 0, -1)  # (B, G, 3)
    v = np.asarray(problem.v_max_mps, float) * (1.0 - speed_margin)
    rate = np.min(v / np.maximum(np.abs(tangent), 1e-12), axis=-1)
    if not np.all(sigma[:, -1] > 1e-6):
        return sigma, rate, tangent
    af = problem.airframe
    law = np.zeros((N_ORDERS,) + ds.shape)
    law[0] = s
    law[1] = 1.0 / np.maximum(ds, 1e-12)
    for k in range(2, N_ORDERS):  # d/dsigma by differences on each row's own (uneven) arc lengths
        f = law[k - 1]
        g = np.empty_like(f)
        g[:, 1:-1] = (f[:, 2:] - f[:, :-2]) / (sigma[:, 2:] - sigma[:, :-2])
        g[:, 0] = (f[:, 1] - f[:, 0]) / (sigma[:, 1] - sigma[:, 0])
        g[:, -1] = (f[:, -1] - f[:, -2]) / (sigma[:, -1] - sigma[:, -2])
        law[k] = g
    at = np.unique(np.r_[np.arange(0, grid, stride), grid - 1])
    geo = compose(d[..., at], law[..., at], np.ones(ds.shape[0]))  # (5, 4, B, G'): derivatives in sigma
    hover = af.hover_torque_nm
    lo = np.zeros((ds.shape[0], at.size))
    hi = np.full_like(lo, 1.05 * float(rate.max()))
    powers = np.arange(N_ORDERS, dtype=float)[:, None, None, None]

    def ratio(speed: Array) -> Array:
        f = geo * speed[None, None] ** powers
        c = state_components(tuple(f[2, :3]), tuple(f[3, :3]), tuple(f[4, :3]), f[0, 3], f[1, 3], f[2, 3],
                             af)  # type: ignore[arg-type]
        tau = np.stack(c.rotor_thrusts_n) * af.torque_ratio_m
        return np.maximum((tau.max(axis=0) - hover) / (af.tau_max_nm - hover), (hover - tau.min(axis=0)) / hover)

    for _ in range(14):  # bisection on every point at once (to 1e-4 of the top speed)
        mid = 0.5 * (lo + hi)
        ok = ratio(mid) <= snap_share
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    turn = np.minimum(lo, np.minimum(np.concatenate([lo[:, 1:], lo[:, -1:]], axis=1),
                                     np.concatenate([lo[:, :1], lo[:, :-1]], axis=1)))
    for b in range(ds.shape[0]):  # one interpolation per path
        rate[b] = np.minimum(rate[b], np.interp(sigma[b], sigma[b, at], turn[b]))
    return sigma, rate, tangent


def topp_times(sigma: Array, rate: Array, accel: Array) -> tuple[Array, Array]:
    """The time-optimal profile of B paths (arc lengths sigma (B, G) m, speed limits rate (B, G) m/s, tangential
    acceleration limits accel (B, G) m/s^2; at rest at both ends): u = (d sigma / dt)^2 (B, G) and the times at
    the grid points (B, G) s. The largest u with u <= rate^2 and |du / d sigma| <= 2 accel is the lower of two
    running minima, forwards and backwards (see the module docstring)."""
    u_max = rate**2
    u_max[:, [0, -1]] = 0.0
    acc2 = 2.0 * accel
    dsig = np.diff(sigma, axis=1)
    step = 0.5 * (acc2[:, 1:] + acc2[:, :-1]) * dsig
    fwd = np.concatenate([np.zeros((sigma.shape[0], 1)), np.cumsum(step, axis=1)], axis=1)
    bwd = fwd[:, -1:] - fwd
    u = np.minimum(fwd + np.minimum.accumulate(u_max - fwd, axis=1),
                   bwd + np.minimum.accumulate((u_max - bwd)[:, ::-1], axis=1)[:, ::-1])
    u = np.maximum(u, 0.0)
    root = np.sqrt(u)
    dt = 2.0 * dsig / np.maximum(root[:, 1:] + root[:, :-1], 1e-12)  # exact for u linear in sigma
    return u, np.concatenate([np.zeros((sigma.shape[0], 1)), np.cumsum(dt, axis=1)], axis=1)


class _Profile:
    """The path tabulated on its parameter, and the time laws built on it (steps 1 and 2)."""

    def __init__(self, traj: Trajectory, problem: MissionProblem, settings: RetimeSettings) -> None:
        self.settings = settings
        self.s = np.linspace(0.0, 1.0, settings.grid)
        sigma, rate, tangent = path_rates(traj.path, np.asarray(traj.values, float)[None], problem, settings.grid,
                                          speed_margin=settings.speed_margin, snap_share=settings.snap_share)
        self.sigma, self.rate, self.tangent = sigma[0], rate[0], tangent[0]
        self.length_m = float(self.sigma[-1])

    def law(self, phi: Array, alpha: Array, accel_mps2: float, half_width_s: float) -> tuple[Array, Array, Array]:
        """(rates of the SplineTimeLaw, TOPP times (G,) s, TOPP sigma (G,)) with the speed limits scaled by phi
        (G,) and the acceleration limit by alpha (G,)."""
        u2, t2 = topp_times(self.sigma[None], (self.rate * phi)[None], (accel_mps2 * alpha)[None])
        u, t = u2[0], t2[0]
        root = np.sqrt(u)
        dsig = np.diff(self.sigma)
        h0 = self.settings.step_s
        n = max(int(math.ceil(t[-1] / h0)), 8)
        h = t[-1] / n
        # within a cell u is linear in sigma: constant acceleration, sigma quadratic in t (exact, not sampled)
        tj = np.linspace(0.0, t[-1], n + 1)
        k = np.clip(np.searchsorted(t, tj, side="right") - 1, 0, t.size - 2)
        acc = (u[k + 1] - u[k]) / np.maximum(2.0 * dsig[k], 1e-300)
        tau = tj - t[k]
        sig = np.clip(self.sigma[k] + root[k] * tau + 0.5 * acc * tau * tau, self.sigma[k], self.sigma[k + 1])
        s_t = np.interp(sig, self.sigma, self.s)
        rates = np.diff(s_t) / h  # a piecewise-constant ds/dt with exactly the right integral
        m1 = max(int(round(half_width_s / h)), 1)
        m3 = max(int(round(self.settings.crackle_s / h)), 1)
        for m in (m1, m1, m3):  # each box raises the spline's degree by one; the fourth box is one step wide
            rates = np.convolve(rates, np.full(m, 1.0 / m))
        return rates, t, self.sigma


def _range_reduce(values: Array, lo: NDArray[np.intp], hi: NDArray[np.intp], op: np.ufunc) -> Array:
    """op (np.minimum or np.maximum) of values[lo_k .. hi_k] (inclusive) for every k, by a sparse table (log2 n
    levels of pairwise reductions, two lookups per range); an empty range (hi < lo) gives values[lo]."""
    table = [values]
    span = 1
    while 2 * span <= values.size:
        prev = table[-1]
        table.append(op(prev[:-span], prev[span:]))
        span *= 2
    hi = np.maximum(hi, lo)
    level = np.floor(np.log2(hi - lo + 1)).astype(np.intp)
    out = np.empty(lo.size)
    for k in np.unique(level):  # at most log2 n levels
        m = level == k
        out[m] = op(table[k][lo[m]], table[k][hi[m] - (1 << k) + 1])
    return out


def _repair(prof: _Profile, traj: Trajectory, problem: MissionProblem, cfg: RetimeSettings, w: float,
            a0: float) -> Retiming:
    """Steps 1-3 for one kernel (half-width w s, acceleration limit a0 m/s^2): the fastest law that passes the
    screen within ``cfg.max_passes``, or none.

    Each pass maps every screened interval to the stretch of the path that the smoothing window reads for it
    (its TOPP time minus the window's length, to its own time). Where an interval fails, the acceleration
    limit there drops by the torque ratio and the speed limit by its root (``speed_exponent``) or by the speed
    ratio; once a law passes, ``grow_passes`` passes raise the acceleration limit where every interval that
    reads a point keeps room (by 0.97 / ratio, at most 25 % a pass), keeping the fastest law that passes."""
    t0 = float(traj.t_f)
    phi = np.ones(prof.s.size)
    alpha = np.ones(prof.s.size)
    scr: Screening | None = None
    best: Retiming | None = None
    grown = 0
    for npass in range(1, cfg.max_passes + 1):
        rates, t_topp, sig_topp = prof.law(phi, alpha, a0, w)
        n = rates.size
        q = t_topp[-1] / max(int(math.ceil(t_topp[-1] / cfg.step_s)), 8)
        cand = Trajectory(traj.path, SplineTimeLaw(rates), traj.values, (n + 4) * q)
        scr = screen(cand, problem, dt_s=cfg.screen_dt_s, positions=False)
        if scr.ok:
            gain = 1.0 if best is None else 1.0 - cand.t_f / best.t_f_s
            if best is None or gain > 0:
                best = Retiming(cand, t0, cand.t_f, float(t_topp[-1]), npass, w, a0, scr)
            if grown >= cfg.grow_passes or gain < 3e-3:  # grown enough, or the last growth gained little
                break
        # the intervals whose window reads each grid point: a contiguous range (windows move forward in time)
        mid = 0.5 * (scr.t_s[:-1] + scr.t_s[1:])
        span = cand.t_f - t_topp[-1]  # the smoothing window's length
        lo_sig = np.interp(mid - span - q, t_topp, sig_topp)
        hi_sig = np.interp(mid + q, t_topp, sig_topp)
        first = np.minimum(np.searchsorted(hi_sig, prof.sigma, side="left"), mid.size - 1)
        last = np.maximum(np.searchsorted(lo_sig, prof.sigma, side="right") - 1, 0)
        if scr.ok:  # grow where there is room
            grown += 1
            room_t = _range_reduce(scr.torque_ratio, first, last, np.maximum)
            room_v = _range_reduce(scr.speed_ratio, first, last, np.maximum)
            alpha = alpha * np.clip(0.97 / np.maximum(room_t, 1e-9), 1.0, 1.25)
            phi = np.minimum(phi * np.clip(0.999 / np.maximum(room_v, 1e-9), 1.0, 1.05), 1.0)
            continue
        over_v = np.maximum(scr.speed_ratio, 1.0)
        over_t = np.maximum(scr.torque_ratio, 1.0)
        # snap grows with the acceleration's jumps (lower the acceleration limit) and, in turns, with the speed
        f_a = np.where(over_t > 1.0, 0.99 / over_t, 1.0)
        f_v = np.where((over_v > 1.0) | (over_t > 1.0), np.minimum(np.where(over_v > 1.0, 0.998 / over_v, 1.0),
                                                                   over_t ** -cfg.speed_exponent), 1.0)
        alpha = alpha * _range_reduce(f_a, first, last, np.minimum)
        phi = phi * _range_reduce(f_v, first, last, np.minimum)
    if best is not None:
        return replace(best, passes=npass)
    why = "; ".join(scr.reasons) if scr is not None else ""
    return Retiming(None, t0, t0, math.nan, cfg.max_passes, w, a0, scr,
                    note=f"no profile passed the screen in {cfg.max_passes} passes ({why})")


def retime(traj: Trajectory, problem: MissionProblem, settings: RetimeSettings | None = None) -> Retiming:
    """Retime ``traj`` along its own path to the airframe's limits (see the module docstring): the fastest of
    the kernels ``settings.kernels`` that passes the screen. Screened, not certified: certify it before use."""
    cfg = settings or RetimeSettings()
    prof = _Profile(traj, problem, cfg)
    t0 = float(traj.t_f)
    if not prof.length_m > 1e-6:
        return Retiming(None, t0, t0, math.nan, 0, math.nan, math.nan, note="path of zero length")
    af = problem.airframe
    # the airframe's room for snap at a range of accelerations, along the path's worst direction for it
    acc = np.linspace(0.5, 12.0, 24)
    dirs = prof.tangent[:: max(prof.tangent.shape[0] // 24, 1)]
    room = snap_room(af, np.repeat(dirs[None], acc.size, 0), np.repeat(acc[:, None], dirs.shape[0], 1)).min(axis=1)
    cruise = float(np.percentile(prof.rate, 75))
    w0, a0 = _kernel(cruise, (acc, room), cfg.snap_share)
    tries = [_repair(prof, traj, problem, cfg, w0 * fw, a0 * fa) for fw, fa in cfg.kernels]
    done = [r for r in tries if r.ok]
    if not done:
        return tries[0]
    best = min(done, key=lambda r: r.t_f_s)
    return replace(best, passes=sum(r.passes for r in tries))


SCORE_SAMPLES = 400
"""Samples of the uniform grid on which the retimed candidates and the original are scored alike."""
