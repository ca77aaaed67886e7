"""Trajectories F(t) = P(s(t / t_f)): a path model P through the waypoints composed with a time law s.

Two time laws:
- ``LinearTimeLaw`` (paper-faithful): s = tau, so P is the SVR in (normalised) time through waypoints at
  uniform times, exactly the paper's F(t); it starts and ends at the given positions but not at rest.
- ``CruiseTimeLaw`` (default, rest to rest): s' rises from 0 to a plateau and falls back to 0 with degree-7
  smoothstep ramps, so s', s'', s''', s'''' all vanish at tau = 0 and 1 and s is C^4: velocity,
  acceleration, jerk and snap are zero at t0 and tf (hover to hover) and rotor torques are continuous.

Two path models, both linear maps from the knot values to derivatives on a grid (so a swarm is a matmul):
- ``SVRPath``: the RBF SVR of eq. 22-26 over the path parameter (kernel width relative to knot spacing);
- ``BSplinePath``: the earlier method's interpolating quintic B-spline ("natural": 3rd and 4th derivatives
  zero at both ends) through the same knots.
"""

from __future__ import annotations

import functools
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.interpolate
from numpy.typing import ArrayLike, NDArray

from . import kernels
from ._validation import Interval, check_params
from .errors import ParameterError
from .flatness import FlatOutputs
from .svr import SharedKernelSVR

Array = NDArray[np.float64]
N_ORDERS = 5  # value and derivatives up to snap


# ---- time laws ------------------------------------------------------------------------------------------------
class TimeLaw(ABC):
    """s(tau) on [0, 1] -> [0, 1], increasing."""

    name: str
    rest_to_rest: bool

    @abstractmethod
    def derivatives(self, tau: ArrayLike) -> Array:
        """(5, M): s and its first four derivatives with respect to tau."""

    @property
    @abstractmethod
    def peak_rate(self) -> float:
        """max ds/dtau: the factor by which the peak speed exceeds the mean speed L / t_f."""


@dataclass(frozen=True)
class LinearTimeLaw(TimeLaw):
    name: str = "linear"
    rest_to_rest: bool = False

    def derivatives(self, tau: ArrayLike) -> Array:
        t = np.asarray(tau, float)
        out = np.zeros((N_ORDERS,) + t.shape)
        out[0], out[1] = t, 1.0
        return out

    @property
    def peak_rate(self) -> float:
        return 1.0


def _smoothstep7(u: Array) -> Array:
    """(5, ...) R and R', R'', R''', R'''' of R(u) = 35u^4 - 84u^5 + 70u^6 - 20u^7 (u clipped to [0, 1])."""
    u = np.clip(u, 0.0, 1.0)
    u2, u3 = u * u, u * u * u
    r0 = u2 * u2 * (35.0 - 84.0 * u + 70.0 * u2 - 20.0 * u3)
    r1 = 140.0 * u3 * (1.0 - u) ** 3
    r2 = 420.0 * u2 * (1.0 - u) ** 2 * (1.0 - 2.0 * u)
    r3 = 840.0 * u * (1.0 - u) * (1.0 - 5.0 * u + 5.0 * u2)
    r4 = 840.0 * (1.0 - 12.0 * u + 30.0 * u2 - 20.0 * u3)
    inside = (u > 0.0) & (u < 1.0)
    return np.stack((r0, r1 * inside, r2 * inside, r3 * inside, r4 * inside))


def cruise_derivatives(tau: ArrayLike, rho: ArrayLike) -> Array:
    """(5, *S) s and its first four derivatives of the cruise law with ramp fraction ``rho`` at ``tau``; tau and
    rho broadcast together to S (one rho per candidate of a swarm: rho (B, 1) and tau (M,) give (5, B, M)).

    With rho <= 1/2 the ramps never overlap, so one smoothstep serves both: at v = min(tau, 1 - tau) / rho ramp
    lengths from the nearer end, the rate is c R(v), the next derivatives c R'(v) / rho, c R''(v) / rho^2 and
    c R'''(v) / rho^3 with the odd ones negated on the way down, and s(tau) = 1 - s(1 - tau).
    """
    t, rho = np.asarray(tau, float), np.asarray(rho, float)
    c = 1.0 / (1.0 - rho)
    tc = np.clip(t, 0.0, 1.0)  # at rest before 0 and after 1
    first = tc <= 0.5
    v = np.minimum(tc, 1.0 - tc) / rho
    r = _smoothstep7(v)
    sign = np.where(first, 1.0, -1.0)
    half = c * rho * _ss7_integral(v)  # int_0^v of the nearer ramp, continued at slope 1 on the plateau
    s = np.where(first, half, 1.0 - half)
    return np.stack((s, c * r[0], sign * c * r[1] / rho, c * r[2] / rho**2, sign * c * r[3] / rho**3))


@dataclass(frozen=True)
class CruiseTimeLaw(TimeLaw):
    """Rest-to-rest time law: ds/dtau = c R(tau / rho) on [0, rho], c on the plateau, mirrored at the end;
    R is the degree-7 smoothstep and c = 1 / (1 - rho) so that s(1) = 1.

    Parameters
    ----------
    accel_fraction : float, default 0.3
        rho, the fraction of t_f spent speeding up (and again slowing down), in (0, 0.5].
    """

    accel_fraction: float = 0.3
    name: str = "cruise"
    rest_to_rest: bool = True

    def __post_init__(self) -> None:
        check_params("CruiseTimeLaw", {"accel_fraction": self.accel_fraction},
                     {"accel_fraction": Interval(float, 0.0, 0.5, closed="right")})

    def derivatives(self, tau: ArrayLike) -> Array:
        return cruise_derivatives(tau, self.accel_fraction)

    @property
    def peak_rate(self) -> float:
        return 1.0 / (1.0 - self.accel_fraction)


def _ss7_integral(u: Array) -> Array:
    """int_0^u R(v) dv for u in [0, 1]; 1/2 at u = 1; linear continuation (slope 1) beyond 1."""
    uc = np.clip(u, 0.0, 1.0)
    i = uc**5 * (7.0 - 14.0 * uc + 10.0 * uc**2 - 2.5 * uc**3)
    return i + np.maximum(u - 1.0, 0.0)


# ---- the adaptive law: a cruise law warped along the path ----------------------------------------------------
WARP_MODES = 8
"""Terms of the warp w(u) = u + sum_j a_j u^(j+1) (1 - u), j = 0..K-1: a polynomial of degree K + 1."""
WARP_RATE_BOUNDS = (0.25, 3.0)
"""Bounds on w'(u): the warp may slow the plateau to a quarter or speed it up threefold, never stop it."""


def _warp_monomials(warp: Array) -> Array:
    """(B, K + 2) monomial coefficients c_i of w(u) = sum_i c_i u^i from the warp terms a (B, K)."""
    b, k = warp.shape
    c = np.zeros((b, k + 2))
    c[:, 1] = 1.0
    c[:, 1:k + 1] += warp  # a_j u^(j+1) ...
    c[:, 2:k + 2] -= warp  # ... - a_j u^(j+2)
    return c


def _warp_basis(u: ArrayLike, n_modes: int, order: int = 0) -> Array:
    """(*u.shape, K): d^order/du^order of u^(j+1) (1 - u), j = 0..K-1."""
    x = np.asarray(u, float)[..., None]
    j: Array = np.arange(n_modes, dtype=np.float64) + 1.0

    def falling(p: Array, m: int) -> Array:  # d^m/du^m u^p = p (p-1) .. (p-m+1) u^(p-m)
        f = np.ones_like(p)
        for i in range(m):
            f = f * (p - i)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(p - m >= 0, f * x ** np.maximum(p - m, 0.0), 0.0)

    return falling(j, order) - falling(j + 1.0, order)


def adaptive_derivatives(tau: ArrayLike, rho: ArrayLike, warp: ArrayLike, orders: int = N_ORDERS) -> Array:
    """(orders, B, M) s and its first tau-derivatives of s = w(u(tau)) for B candidates at tau (M,) (or per
    candidate, tau (B, M)).

    u is the cruise law with ramp fraction rho (B,); w(u) = u + sum_j a_j u^(j+1) (1 - u) with terms ``warp``
    (B, K). w(0) = 0 and w(1) = 1, and every tau-derivative of s carries a factor u^(j), j >= 1 (Faa di Bruno),
    so s rests at both ends exactly as u does: C^4, rest to rest.
    """
    r = np.atleast_1d(np.asarray(rho, float))
    t = np.asarray(tau, float)
    c = _warp_monomials(np.atleast_2d(np.asarray(warp, float)))  # (B, K + 2)
    u = cruise_derivatives(t if t.ndim == 2 else t[None, :], r[:, None])  # (5, B, M)
    u0 = u[0]
    deg = c.shape[1] - 1
    w = np.empty((min(orders, deg + 1),) + u0.shape)
    for k in range(w.shape[0]):  # Horner on the k-th derivative's coefficients
        coef = c[:, k:] * _FALLING[k, k:deg + 1]
        acc = coef[:, -1:] * u0 + coef[:, -2:-1]
        for i in range(coef.shape[1] - 3, -1, -1):
            acc *= u0
            acc += coef[:, i:i + 1]
        w[k] = acc
    if orders == 1:
        return w
    return compose(w, u, np.ones(r.size))


_FALLING = np.array([[math.perm(i, k) for i in range(64)] for k in range(N_ORDERS)], float)
"""_FALLING[k, i] = i (i - 1) .. (i - k + 1): the factor of u^(i - k) in the k-th derivative of u^i."""


@dataclass(frozen=True)
class AdaptiveTimeLaw(TimeLaw):
    """Rest-to-rest law s = w(u(tau)) fitted to one path: a cruise law u with ramp fraction ``accel_fraction``
    (the ramp duration in seconds over t_f), warped by w so that the plateau follows the path's speed limit
    (see :class:`WarpFitter`). C^4; s', s'', s''', s'''' are zero at tau = 0 and 1.

    Parameters
    ----------
    accel_fraction : float, ramp fraction rho in (0, 0.5].
    warp : tuple of float, coefficients a_j of w(u) = u + sum_j a_j u^(j+1) (1 - u).
    """

    accel_fraction: float = 0.3
    warp: tuple[float, ...] = ()
    name: str = "adaptive"
    rest_to_rest: bool = True

    def __post_init__(self) -> None:
        check_params("AdaptiveTimeLaw", {"accel_fraction": self.accel_fraction},
                     {"accel_fraction": Interval(float, 0.0, 0.5, closed="right")})
        object.__setattr__(self, "warp", tuple(float(x) for x in self.warp) or (0.0,) * WARP_MODES)  # () : no warp

    def derivatives(self, tau: ArrayLike) -> Array:
        t = np.asarray(tau, float)
        a = np.asarray(self.warp if self.warp else (0.0,), float)
        d = adaptive_derivatives(t.ravel(), [self.accel_fraction], a[None, :])[:, 0]
        return d.reshape((N_ORDERS,) + t.shape)

    @property
    def peak_rate(self) -> float:
        return float(self.derivatives(np.linspace(0.0, 1.0, 2001))[1].max())


@dataclass(frozen=True, eq=False)
class SplineTimeLaw(TimeLaw):
    """Rest-to-rest law tabulated as a uniform quintic B-spline s(tau) (what :mod:`uavplan.retime` builds).

    ``rates`` are the B-spline coefficients of ds/dtau, a degree-4 spline on knots ``1 / (len(rates) + 4)``
    apart that starts at tau = 0 and ends at tau = 1; s is its integral, so s, ds/dtau and its derivatives up
    to the fourth (snap) are analytic, s is C^4, and every derivative from the first to the fourth is zero at
    both ends (the spline's support is exactly [0, 1]). The rates are scaled so that s(1) = 1. Picklable: only
    the coefficients are stored.

    Parameters
    ----------
    rates : (L,) array, non-negative, not all zero.
    """

    rates: Array
    name: str = "retimed"
    rest_to_rest: bool = True

    def __post_init__(self) -> None:
        r = np.asarray(self.rates, float).ravel()
        if r.size < 1 or not np.all(np.isfinite(r)) or np.any(r < 0) or not r.sum() > 0:
            raise ParameterError("The 'rates' parameter of SplineTimeLaw must be finite, non-negative numbers with a "
                                 f"positive sum. Got {r.size} values (min {r.min() if r.size else None}) instead.")
        q = 1.0 / (r.size + 4)
        object.__setattr__(self, "rates", r / (q * r.sum()))  # each degree-4 basis function integrates to q

    @functools.cached_property
    def _spline(self) -> scipy.interpolate.BSpline:
        n = self.rates.size
        knots = np.arange(-4, n + 9) / (n + 4)  # 4 zero coefficients either side: the base interval is [0, 1]
        coef = np.concatenate([np.zeros(4), self.rates, np.zeros(4)])
        return scipy.interpolate.BSpline(knots, coef, 4).antiderivative()

    def derivatives(self, tau: ArrayLike) -> Array:
        t = np.clip(np.asarray(tau, float), 0.0, 1.0)
        sp = self._spline
        out = np.stack([sp(t, nu=k) for k in range(N_ORDERS)])
        out[0] = np.clip(out[0] - float(sp(0.0)), 0.0, 1.0)
        return out

    @property
    def peak_rate(self) -> float:
        return float(self.rates.max())  # a B-spline lies within the hull of its coefficients: a tight bound


def _batched_interp(x: Array, xp: Array, fp: Array) -> Array:
    """Row-wise np.interp: x (G,) in [0, 1] at increasing rows xp (B, G') in [0, 1], values fp (B, G')."""
    b, g = xp.shape
    off = 2.0 * np.arange(b)[:, None]  # rows lie in [0, 1]: shifting row i by 2 i keeps the flat array sorted
    flat = (xp + off).ravel()
    q = (x[None, :] + off).ravel()
    j = np.searchsorted(flat, q, side="right") - 1
    row = np.repeat(np.arange(b), x.size)
    j = np.clip(j, row * g, row * g + g - 2)
    x0, x1 = flat[j], flat[j + 1]
    f0, f1 = fp.ravel()[j], fp.ravel()[j + 1]
    w = np.clip((q - x0) / np.where(x1 > x0, x1 - x0, 1.0), 0.0, 1.0)
    return (f0 + w * (f1 - f0)).reshape(b, x.size)


class WarpFitter:
    """Fits the warp w of :class:`AdaptiveTimeLaw` to many paths at once.

    On a fixed grid of the path parameter, the largest path rate ds/dt that the per-axis speed limits allow is
    r_v(s) = min_i v_i / |P'_i(s)|, and the one that keeps the lateral acceleration |P'|^2 s'^2 kappa under
    ``a_lat`` is r_c(s) = sqrt(a_lat |P'| / |P' x P''|). Flying at a rate proportional to r = min(r_v, r_c) means
    dt ~ ds / r, so the plateau variable u should be u(s) = int_0^s dq / r / int_0^1 dq / r and w = u^-1;
    w - u is projected (least squares) on the warp's terms, and the terms are shrunk where needed to keep
    w' within WARP_RATE_BOUNDS. The overall speed is left to t_f (and the torque limits to the swarm).
    """

    rate_bounds = WARP_RATE_BOUNDS
    """The range of the warp's rate w' (the compiled fit reads it here)."""

    def __init__(self, n_grid: int = 65, n_modes: int = WARP_MODES) -> None:
        self.grid = np.linspace(0.0, 1.0, n_grid)
        self.n_modes = n_modes
        self._proj = np.linalg.pinv(_warp_basis(self.grid, n_modes))  # (K, G)
        self._slope = _warp_basis(np.linspace(0.0, 1.0, 4 * n_grid + 1), n_modes, 1)  # (G4, K): w' - 1 per term
        self._proj_t, self._slope_t = np.ascontiguousarray(self._proj.T), np.ascontiguousarray(self._slope.T)

    def fit(self, d1: Array, d2: Array, v_max: ArrayLike, a_lat: ArrayLike, strength: ArrayLike = 1.0, *,
            compiled: bool = False) -> Array:
        """Warp coefficients (B, K) from P' and P'' (3, B, G) on ``self.grid``, per-axis speed limits v_max (3,)
        m/s, lateral accelerations a_lat (B,) m/s^2 and a strength in [0, 1] (B,) scaling w - u (0: no warp).
        ``compiled``: candidate by candidate in :func:`uavplan.kernels.warp_fit` (the same figures to round-off)."""
        if compiled and kernels.AVAILABLE:
            b = d1.shape[1]
            return kernels.warp_fit(np.ascontiguousarray(d1, dtype=np.float64),
                                    np.ascontiguousarray(d2, dtype=np.float64), np.asarray(v_max, np.float64),
                                    np.ascontiguousarray(np.broadcast_to(np.asarray(a_lat, np.float64).ravel(), b)),
                                    np.ascontiguousarray(np.broadcast_to(np.asarray(strength, np.float64).ravel(), b)),
                                    self.grid, self._proj_t, self._slope_t, *WARP_RATE_BOUNDS)
        v = np.asarray(v_max, float)[:, None, None]
        rv = np.min(v / np.maximum(np.abs(d1), 1e-9), axis=0)  # (B, G)
        speed = np.sqrt(np.sum(d1 * d1, axis=0))
        cx = d1[1] * d2[2] - d1[2] * d2[1]
        cy = d1[2] * d2[0] - d1[0] * d2[2]
        cz = d1[0] * d2[1] - d1[1] * d2[0]
        cross = np.sqrt(cx * cx + cy * cy + cz * cz)
        a = np.asarray(a_lat, float).reshape(-1, 1)
        rc = np.sqrt(a * speed / np.maximum(cross, 1e-12))
        dens = 1.0 / np.minimum(rv, rc)
        h = np.diff(self.grid)
        cum = np.concatenate([np.zeros((dens.shape[0], 1)),
                              np.cumsum(0.5 * (dens[:, 1:] + dens[:, :-1]) * h, axis=1)], axis=1)
        u_of_s = cum / cum[:, -1:]
        s_of_u = _batched_interp(self.grid, u_of_s, np.broadcast_to(self.grid, u_of_s.shape))
        coef = (s_of_u - self.grid) @ self._proj.T  # (B, K)
        coef *= np.asarray(strength, float).reshape(-1, 1)
        lo, hi = WARP_RATE_BOUNDS
        dev = coef @ self._slope.T  # (B, G4): w' - 1
        dmin, dmax = dev.min(axis=1), dev.max(axis=1)
        shrink = np.minimum(np.where(dmin < lo - 1.0, (1.0 - lo) / np.maximum(-dmin, 1e-300), 1.0),
                            np.where(dmax > hi - 1.0, (hi - 1.0) / np.maximum(dmax, 1e-300), 1.0))
        return coef * shrink[:, None]


@dataclass(frozen=True)
class AdaptiveLaws:
    """The family of :class:`AdaptiveTimeLaw` a swarm searches. Each candidate carries, beside its waypoints,
    the log of its ramp fraction rho (the ramps last rho t_f seconds each), a warp strength in [0, 1] and, in
    place of t_f, a time factor k >= 1: its warp is fitted to its own path (:class:`WarpFitter`) so that the
    plateau follows the per-axis speed limits, and t_f = k t_v with t_v the duration at which the sampled
    trajectory touches its speed limits (speed scales as 1 / t_f for a fixed shape). k = 1 flies at the speed
    limit; the torque limits decide how close to 1 a candidate can be.

    Parameters
    ----------
    lateral_acc_mps2 : float, default 8.0. Lateral acceleration the warp slows down for in turns (about the
        Table 1 airframe's thrust-limited g sqrt(1.31^2 - 1)); the per-axis speed limits are the problem's.
    accel_fraction_bounds : (lo, hi), default (0.01, 0.5). Search range of rho.
    time_factor_max : float, default 4.0. Largest k searched (t_f is also capped by the problem's t_max_s).
    """

    lateral_acc_mps2: float = 8.0
    accel_fraction_bounds: tuple[float, float] = (0.01, 0.5)
    time_factor_max: float = 4.0
    name: str = "adaptive"
    rest_to_rest: bool = True
    nominal_accel_fraction: float = 0.3
    """Used only where one figure is needed before any candidate exists (the sample count rule)."""

    def __post_init__(self) -> None:
        lo, hi = self.accel_fraction_bounds
        if not (0.0 < lo < hi <= 0.5):
            raise ParameterError(f"The 'accel_fraction_bounds' parameter of AdaptiveLaws must be (lo, hi) with "
                                 f"0 < lo < hi <= 0.5. Got {self.accel_fraction_bounds!r} instead.")
        check_params("AdaptiveLaws", {"lateral_acc_mps2": self.lateral_acc_mps2,
                                      "time_factor_max": self.time_factor_max},
                     {"lateral_acc_mps2": Interval(float, 0.0, None, closed="neither"),
                      "time_factor_max": Interval(float, 1.0, None, closed="neither")})

    @property
    def peak_rate(self) -> float:
        return 1.0 / (1.0 - self.nominal_accel_fraction)

    @property
    def lower(self) -> Array:
        """Bounds of the decision variables (ln rho, strength): rho is searched on a log scale, since a long
        route wants a few per cent and a short one a third."""
        return np.array([math.log(self.accel_fraction_bounds[0]), 0.0])

    @property
    def upper(self) -> Array:
        return np.array([math.log(self.accel_fraction_bounds[1]), 1.0])


# ---- path models ----------------------------------------------------------------------------------------------
def apply_weights(w: Array, values: Array) -> Array:
    """(K, D, B, M) = sum_n w[k, m, n] values[b, n, d], as one matmul, contiguous per component."""
    k, m, n = w.shape
    b, _, d = values.shape
    out = w.reshape(k * m, n) @ np.moveaxis(values, 1, 0).reshape(n, b * d)  # (K M, B D)
    return np.ascontiguousarray(out.reshape(k, m, b, d).transpose(0, 3, 2, 1))


class PathModel(ABC):
    """A smooth curve P(s) through values at fixed knots s_0 = 0 < ... < s_{N+1} = 1, linear in the values
    where possible. Subclasses give the linear weights; the nonlinear SVR case overrides :meth:`evaluate`."""

    name: str
    knots: Array

    @abstractmethod
    def weights(self, s: ArrayLike, order: int) -> Array:
        """(M, n_knots) W with d^order P / ds^order (s) = W @ values for the linear (interpolating) fit."""

    def evaluate(self, values: Array, s: Array, orders: int = N_ORDERS) -> Array:
        """(orders, D, B, M) derivatives d^k P / ds^k at s (M,) for values (B, n_knots, D)."""
        w = np.stack([self.weights(s, k) for k in range(orders)])  # (orders, M, n)
        return apply_weights(w, values)

    def evaluate_at(self, values: Array, s: Array, orders: int = N_ORDERS) -> Array:
        """(orders, D, B, M) derivatives d^k P / ds^k of candidate b at its own parameters s (B, M), for values
        (B, n_knots, D): one path per candidate, each sampled where its own time law puts the samples."""
        b, m = s.shape
        out = np.empty((orders, values.shape[2], b, m))
        for k in range(orders):
            w = self.weights(s.ravel(), k).reshape(b, m, -1)
            out[k] = np.einsum("bmn,bnd->dbm", w, values)
        return out

    def settings(self) -> dict[str, Any]:
        return {"name": self.name}


class SVRPath(PathModel):
    """RBF epsilon-SVR per flat output over the path parameter (eq. 22-26).

    Parameters
    ----------
    n_waypoints : int, intermediate waypoints N (knots are N + 2 with start and goal).
    C, epsilon : dual box constraint and tube width (epsilon in m for positions, rad for yaw).
    sigma_rel : RBF width as a multiple of the knot spacing 1 / (N + 1).
    """

    name = "svr"

    def __init__(self, n_waypoints: int = 3, *, C: float = 1e6, epsilon: float = 0.0, sigma_rel: float = 2.0):
        check_params("SVRPath", {"n_waypoints": n_waypoints, "C": C, "epsilon": epsilon, "sigma_rel": sigma_rel},
                     {"n_waypoints": Interval(int, 1, 50), "C": Interval(float, 0.0, None, closed="neither"),
                      "epsilon": Interval(float, 0.0, None, closed="left"),
                      "sigma_rel": Interval(float, 0.0, 10.0, closed="right")})
        self.n_waypoints, self.C, self.epsilon, self.sigma_rel = n_waypoints, C, epsilon, sigma_rel
        self.knots = np.linspace(0.0, 1.0, n_waypoints + 2)
        self.sigma = sigma_rel / (n_waypoints + 1)
        self.engine = SharedKernelSVR(self.knots, C=C, epsilon=epsilon, sigma=self.sigma)

    def weights(self, s: ArrayLike, order: int) -> Array:
        return self.engine.linear_weights(np.asarray(s, float), order)

    def evaluate(self, values: Array, s: Array, orders: int = N_ORDERS) -> Array:
        out = super().evaluate(values, s, orders)
        b, n, d = values.shape
        flat = np.moveaxis(values, 1, 2).reshape(b * d, n)
        linear = self.engine.is_linear_for(flat)
        if linear.all():
            return out
        from .svr import rbf_features

        idx = np.flatnonzero(~linear)
        beta, bias = self.engine.fit(flat[idx])
        for k in range(orders):
            vals = rbf_features(s, self.knots, self.sigma, k) @ beta.T  # (M, n_bad)
            if k == 0:
                vals = vals + bias[None, :]
            for j, row in enumerate(idx):
                out[k, row % d, row // d, :] = vals[:, j]
        return out

    def evaluate_at(self, values: Array, s: Array, orders: int = N_ORDERS) -> Array:
        b, m = s.shape
        n, d = values.shape[1], values.shape[2]
        out = np.zeros((orders, d, b, m))
        # an output whose knots are all equal (fixed altitude, fixed yaw) is that constant exactly (beta = 0)
        vary = np.flatnonzero(np.ptp(values, axis=1).max(axis=0) > 0.0)
        const = np.setdiff1d(np.arange(d), vary)
        out[0, const] = values[:, 0, const].T[:, :, None]
        if vary.size == 0:
            return out
        sub = values[:, :, vary]
        flat = np.moveaxis(sub, 1, 2).reshape(b * vary.size, n)
        beta, bias = self.engine.fit(flat)  # closed form where exact, the QP for the others
        beta_t = np.ascontiguousarray(beta.reshape(b, vary.size, n).transpose(0, 2, 1))  # (B, n, Dv)
        bias = bias.reshape(b, vary.size)
        u = (s[:, :, None] - self.knots[None, None, :]) * (1.0 / self.sigma)  # (B, M, n)
        e = np.exp(-0.5 * u * u)
        feats = [e]
        if orders > 1:
            u2 = u * u
            he = (u, u2 - 1.0, u * (u2 - 3.0), u2 * (u2 - 6.0) + 3.0)  # probabilists' Hermite polynomials
            feats += [he[k - 1] * (e * ((-1.0) ** k / self.sigma**k)) for k in range(1, orders)]
        vals = np.matmul(np.stack(feats), beta_t[None])  # (orders, B, M, Dv)
        vals[0] += bias[:, None, :]
        out[:, vary] = vals.transpose(0, 3, 1, 2)
        return out

    def settings(self) -> dict[str, Any]:
        return {"name": self.name, "n_waypoints": self.n_waypoints, "C": self.C, "epsilon": self.epsilon,
                "sigma_rel": self.sigma_rel}


class BSplinePath(PathModel):
    """Interpolating quintic B-spline through the knots (the earlier PSO + B-spline method)."""

    name = "bspline"

    def __init__(self, n_waypoints: int = 3, *, degree: int = 5) -> None:
        check_params("BSplinePath", {"n_waypoints": n_waypoints, "degree": degree},
                     {"n_waypoints": Interval(int, 1, 50), "degree": Interval(int, 3, 5)})
        if degree % 2 == 0:
            raise ParameterError(f"The 'degree' parameter of BSplinePath must be odd (3 or 5). Got {degree} instead.")
        self.n_waypoints, self.degree = n_waypoints, degree
        self.knots = np.linspace(0.0, 1.0, n_waypoints + 2)
        m = (degree - 1) // 2  # natural end conditions: derivatives m+1 .. degree-1 vanish at both ends
        bc = [(k, np.zeros(self.knots.size)) for k in range(m + 1, degree)]
        # a spline through the identity: column j is the cardinal spline of knot j, so P = sum_j v_j B_j
        self._spline = scipy.interpolate.make_interp_spline(self.knots, np.eye(self.knots.size), k=degree,
                                                            bc_type=(bc, bc))

    def weights(self, s: ArrayLike, order: int) -> Array:
        return np.asarray(self._spline(np.asarray(s, float), nu=order))

    def settings(self) -> dict[str, Any]:
        return {"name": self.name, "n_waypoints": self.n_waypoints, "degree": self.degree}


def hermite_rows(table: Array, s: Array, orders: int) -> Array:
    """(orders, B, M, D) derivatives 0..orders-1 of functions tabulated with their derivatives 0..orders on G even
    points of [0, 1] (``table`` (orders + 1, G, B, D), one function per b and d), at each row's own points s (B, M),
    by cubic Hermite interpolation of each derivative from its values and slopes at the two nearest points
    (error <= h^4 / 384 max|f^(k+4)| for derivative k, h = 1 / (G - 1))."""
    g = table.shape[1]
    h = 1.0 / (g - 1)
    f = np.clip(s, 0.0, 1.0) * (g - 1)
    i = np.minimum(f.astype(np.intp), g - 2)
    t = (f - i)[:, :, None]
    t2 = t * t
    t3 = t2 * t
    h00, h01 = 2.0 * t3 - 3.0 * t2 + 1.0, 3.0 * t2 - 2.0 * t3
    h10, h11 = (t3 - 2.0 * t2 + t) * h, (t3 - t2) * h
    b = s.shape[0]
    flat = table.reshape(table.shape[0], g * b, table.shape[3])
    j = i * b + np.arange(b)[:, None]  # (B, M) index of (i, b) in the flattened (G, B) axis
    lo, hi = np.take(flat, j, axis=1), np.take(flat, j + b, axis=1)  # (orders + 1, B, M, D)
    return h00 * lo[:orders] + h01 * hi[:orders] + h10 * lo[1:] + h11 * hi[1:]


# ---- composition ----------------------------------------------------------------------------------------------
def compose(path: Array, law: Array, t_f: Array) -> Array:
    """Time derivatives of F(t) = P(s(t / t_f)) by Faa di Bruno.

    path : (5, ..., B, M) d^k P / ds^k at s(tau_j); law : (5, M) d^k s / dtau^k; t_f : (B,) s.
    Returns (5, ..., B, M) d^k F / dt^k (unit per s^k).
    """
    p0, p1, p2, p3, p4 = path
    s1, s2, s3, s4 = law[1], law[2], law[3], law[4]
    inv = (1.0 / np.asarray(t_f, float))[:, None]
    d1 = p1 * (s1 * inv)
    d2 = (p2 * s1**2 + p1 * s2) * inv**2
    d3 = (p3 * s1**3 + p2 * (3.0 * s1 * s2) + p1 * s3) * inv**3
    d4 = (p4 * s1**4 + p3 * (6.0 * s1**2 * s2) + p2 * (3.0 * s2**2 + 4.0 * s1 * s3) + p1 * s4) * inv**4
    return np.stack((p0, d1, d2, d3, d4))


def flat_from_derivatives(d: Array) -> FlatOutputs:
    """FlatOutputs (leading shape S) from (5, *S, 4) derivatives of (x, y, z, yaw) (jerk of yaw from d[3])."""
    return FlatOutputs(d[0, ..., :3], d[1, ..., :3], d[2, ..., :3], d[3, ..., :3], d[4, ..., :3],
                       d[0, ..., 3], d[1, ..., 3], d[2, ..., 3], d[3, ..., 3])


@dataclass(frozen=True)
class Trajectory:
    """A planned trajectory: knot values (x, y, z m; yaw rad) through a path model, flown in t_f seconds.

    ``update(t)`` follows rotorpy's trajectory interface; ``flat_outputs(t)`` returns arrays.
    """

    path: PathModel
    time_law: TimeLaw
    values: Array  # (n_knots, 4)
    t_f: float

    def __post_init__(self) -> None:
        if not (self.t_f > 0 and math.isfinite(self.t_f)):
            raise ParameterError(f"Trajectory: t_f must be > 0 s, got {self.t_f}")

    def derivatives(self, t: ArrayLike) -> Array:
        """(5, M, 4) derivatives of (x, y, z, yaw) at times t (s, clipped to [0, t_f])."""
        tau = np.clip(np.atleast_1d(np.asarray(t, float)) / self.t_f, 0.0, 1.0)
        law = self.time_law.derivatives(tau)
        p = self.path.evaluate(self.values[None], law[0])  # (5, 4, 1, M)
        return np.moveaxis(compose(p, law, np.array([self.t_f]))[:, :, 0, :], 1, 2)

    def positions(self, t: ArrayLike) -> Array:
        """(..., 3) positions (m) at times t (s) of any shape, held at the ends outside [0, t_f]."""
        ta = np.asarray(t, float)
        tau = np.clip(ta.ravel() / self.t_f, 0.0, 1.0)
        s = self.time_law.derivatives(tau)[0]
        p = self.path.evaluate(self.values[None, :, :3], s, orders=1)[0, :, 0, :]  # (3, n)
        return p.T.reshape(ta.shape + (3,))

    def flat_outputs(self, t: ArrayLike) -> FlatOutputs:
        """Flat outputs at times t (s), arrays of shape (M, 3) / (M,)."""
        return flat_from_derivatives(self.derivatives(t))

    def update(self, t: float) -> dict[str, Array | float]:
        """Flat outputs at time t (s): x (3,) m, x_dot m/s, x_ddot m/s^2, x_dddot m/s^3, x_ddddot m/s^4,
        yaw rad, yaw_dot rad/s, yaw_ddot rad/s^2 (rotorpy's keys)."""
        d = self.derivatives([t])[:, 0]
        return {"x": d[0, :3], "x_dot": d[1, :3], "x_ddot": d[2, :3], "x_dddot": d[3, :3],
                "x_ddddot": d[4, :3], "yaw": float(d[0, 3]), "yaw_dot": float(d[1, 3]),
                "yaw_ddot": float(d[2, 3])}
