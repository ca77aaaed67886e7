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

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.interpolate
from numpy.typing import ArrayLike, NDArray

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
        t = np.asarray(tau, float)
        rho = self.accel_fraction
        c = 1.0 / (1.0 - rho)
        up = _smoothstep7(t / rho)  # R(u) and derivatives wrt u
        down = _smoothstep7((1.0 - t) / rho)
        # s' = c (R(t/rho) + R((1-t)/rho) - 1): on [0, rho] the second term is 1, on [1-rho, 1] the first is 1
        rate = c * (up[0] + down[0] - 1.0)
        d2 = c * (up[1] - down[1]) / rho
        d3 = c * (up[2] + down[2]) / rho**2
        d4 = c * (up[3] - down[3]) / rho**3
        s = _cruise_position(t, rho)
        return np.stack((s, rate, d2, d3, d4))

    @property
    def peak_rate(self) -> float:
        return 1.0 / (1.0 - self.accel_fraction)


def _ss7_integral(u: Array) -> Array:
    """int_0^u R(v) dv for u in [0, 1]; 1/2 at u = 1; linear continuation (slope 1) beyond 1."""
    uc = np.clip(u, 0.0, 1.0)
    i = uc**5 * (7.0 - 14.0 * uc + 10.0 * uc**2 - 2.5 * uc**3)
    return i + np.maximum(u - 1.0, 0.0)


def _cruise_position(t: Array, rho: float) -> Array:
    t = np.clip(t, 0.0, 1.0)  # at rest before 0 and after 1
    c = 1.0 / (1.0 - rho)
    # int_0^t s' = c * (rho I(t/rho) - [integral of (1 - R((1-x)/rho)) term]) evaluated piecewise
    first = rho * _ss7_integral(t / rho)  # int_0^t R(x/rho) dx (continues with slope 1 past rho)
    # int_0^t (R((1-x)/rho) - 1) dx = -int over x > 1 - rho of (1 - R((1-x)/rho)) dx
    tail_total = rho * (1.0 - 0.5)  # int_{1-rho}^{1} (1 - R((1-x)/rho)) dx = rho/2
    u = np.clip((1.0 - t) / rho, 0.0, 1.0)
    tail_done = np.where(t > 1.0 - rho, tail_total - rho * (u - _ss7_integral(u)), 0.0)
    return c * (first - tail_done)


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
