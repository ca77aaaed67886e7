"""SVR trajectory: an RBF epsilon-SVR per flat output, fitted through timed waypoints (eq. 22-26, 28-30).

The dual (eq. 29-30) is solved with OSQP. With epsilon = 0 and no active box constraint the dual reduces to
the linear KKT system [[K, 1], [1^T, 0]] [beta; b] = [f; 0] (exact interpolation, eq. 26's claim); since K
depends only on the knot times, a swarm that shares them shares one factorisation (:class:`SharedKernelSVR`).
"""

from __future__ import annotations

from typing import ClassVar, Self

import numpy as np
import osqp
import scipy.linalg
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from ._validation import Interval, check_params
from .errors import ParameterError
from .flatness import FlatOutputs

Array = NDArray[np.float64]
MAX_ORDER = 4
QP_CACHE_SIZE = 4096  # fitted QP rows kept per engine (a swarm's fallback rows, a trajectory's re-evaluations)


def rbf_features(t: ArrayLike, knots: ArrayLike, sigma: float, order: int = 0) -> Array:
    """d^order/dt^order of k(t_i, t) = exp(-(t - t_i)^2 / (2 sigma^2)), shape (len(t), len(knots)).

    Uses d^n/du^n exp(-u^2/2) = (-1)^n He_n(u) exp(-u^2/2) with u = (t - t_i) / sigma (probabilists' Hermite).
    """
    u = (np.asarray(t, float)[:, None] - np.asarray(knots, float)[None, :]) / sigma
    e = np.exp(-0.5 * u * u)
    if order == 0:
        return e
    u2 = u * u
    if order == 1:
        he = u
    elif order == 2:
        he = u2 - 1.0
    elif order == 3:
        he = u * (u2 - 3.0)
    elif order == 4:
        he = u2 * (u2 - 6.0) + 3.0
    else:
        raise ParameterError(f"rbf_features: order must be in 0..{MAX_ORDER}, got {order}")
    sign = -1.0 if order % 2 else 1.0
    return sign * he * e / sigma**order


def _check_knots(t: Array, owner: str) -> None:
    if t.ndim != 1 or t.size < 2:
        raise ParameterError(f"{owner}: times must be a 1-D array of at least 2 values, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise ParameterError(f"{owner}: times must be finite, got {t.tolist()}")
    d = np.diff(t)
    if np.any(d <= 0):
        i = int(np.argmax(d <= 0))
        raise ParameterError(
            f"{owner}: times must be strictly increasing, got t[{i}] = {t[i]:g} s then t[{i + 1}] = {t[i + 1]:g} s"
        )


class SharedKernelSVR:
    """Many epsilon-SVRs (one per column of values) on the same knot times: one kernel, one factorisation.

    Parameters
    ----------
    knots : (N,) strictly increasing abscissae (s, or a dimensionless path parameter).
    C : float, box constraint of the dual.
    epsilon : float, width of the insensitive tube (same unit as the values).
    sigma : float, RBF width (unit of the knots).
    """

    def __init__(self, knots: ArrayLike, *, C: float, epsilon: float, sigma: float, tol: float = 1e-9) -> None:
        self.knots = np.asarray(knots, float)
        _check_knots(self.knots, "SharedKernelSVR")
        self.C, self.epsilon, self.sigma, self.tol = float(C), float(epsilon), float(sigma), float(tol)
        n = self.knots.size
        self.K = rbf_features(self.knots, self.knots, self.sigma)
        kkt = np.zeros((n + 1, n + 1))
        kkt[:n, :n] = self.K
        kkt[:n, n] = 1.0
        kkt[n, :n] = 1.0
        # inverse of the KKT matrix restricted to right-hand sides [f; 0]: beta = G f, b = h f
        inv = scipy.linalg.inv(kkt)
        self.G: Array = inv[:n, :n]
        self.h: Array = inv[n, :n]
        # the dual QP's data, shared by every fit (plain arrays: an engine pickles, and so does what holds it)
        self._P = sp.triu(sp.csc_matrix(np.block([[self.K, -self.K], [-self.K, self.K]])), format="csc")
        self._A = sp.csc_matrix(np.vstack([np.concatenate([np.ones(n), -np.ones(n)])[None, :], np.eye(2 * n)]))
        self._lo = np.zeros(2 * n + 1)
        self._hi = np.concatenate([[0.0], np.full(2 * n, self.C)])
        self._solved: dict[bytes, tuple[Array, float]] = {}

    def __getstate__(self) -> dict[str, object]:
        state = dict(self.__dict__)
        state["_solved"] = {}  # a cache of pure results: not worth shipping
        return state

    # ---- the general dual QP (eq. 29-30) -------------------------------------------------------------------
    def _fit_qp(self, f: Array) -> tuple[Array, float]:
        """beta and b of one SVR by OSQP. A pure function of f: every solve starts from a fresh solver with a
        fixed rho-adaptation interval (OSQP's default adapts on measured time, and a reused solver keeps the
        previous solve's rho and iterates), so a trajectory evaluates to the same numbers in any process and in
        any order of fits; results are cached by value."""
        key = f.tobytes()
        hit = self._solved.get(key)
        if hit is not None:
            return hit[0].copy(), hit[1]
        n = f.size
        q = np.concatenate([-f + self.epsilon, f + self.epsilon])
        qp = osqp.OSQP()
        qp.setup(P=self._P, q=q, A=self._A, l=self._lo, u=self._hi, verbose=False, eps_abs=self.tol,
                 eps_rel=self.tol, max_iter=200000, polishing=True, adaptive_rho_interval=25)
        res = qp.solve()
        a = np.clip(np.asarray(res.x, float), 0.0, self.C)
        beta = a[:n] - a[n:]
        out = (beta, self._bias(f, beta))
        if len(self._solved) >= QP_CACHE_SIZE:
            self._solved.pop(next(iter(self._solved)))
        self._solved[key] = (beta.copy(), out[1])
        return out

    def _bias(self, f: Array, beta: Array) -> float:
        """Eq. 25: mean over the free support vectors of f_i - sum_j beta_j k(t_j, t_i) - sgn(beta_i) eps.

        Eq. 24 as printed admits every point; the KKT conditions make that residual exact only for the free
        support vectors (0 < |beta_i| < C), so the mean is taken over those. Without a free support vector
        the KKT conditions only bound b; then b is the middle of that interval (as libsvm does).
        """
        abs_b = np.abs(beta)
        thr = 1e-6 * max(self.C, 1.0)
        free = (abs_b > thr) & (abs_b < self.C - thr)
        r = f - self.K @ beta
        if free.any():
            return float((r - np.sign(beta) * self.epsilon)[free].mean())
        upper, lower = r + self.epsilon, r - self.epsilon  # |r_i - b| <= eps where beta_i = 0
        upper = np.where(beta > thr, r - self.epsilon, np.where(beta < -thr, np.inf, upper))
        lower = np.where(beta < -thr, r + self.epsilon, np.where(beta > thr, -np.inf, lower))
        return float(0.5 * (upper.min() + lower.max()))

    # ---- batched fit -----------------------------------------------------------------------------------------
    def fit(self, values: ArrayLike) -> tuple[Array, Array]:
        """Fit one SVR per row of ``values`` (B, N); returns beta (B, N) and bias (B,).

        Rows for which the linear KKT solution is the QP's optimum (epsilon = 0 and every |beta_i| <= C) take
        that closed form; the others are solved with OSQP on the shared, already factored problem.
        """
        f = np.atleast_2d(np.asarray(values, float))
        beta = f @ self.G.T
        bias = f @ self.h
        if self.epsilon == 0.0:
            needs_qp = np.any(np.abs(beta) > self.C, axis=1)
        else:
            needs_qp = np.ones(f.shape[0], dtype=bool)
        for i in np.flatnonzero(needs_qp):
            beta[i], bias[i] = self._fit_qp(f[i])
        return beta, bias

    def linear_weights(self, s: ArrayLike, order: int) -> Array:
        """W (M, N) with d^order P / ds^order (s) = W f for the closed-form (KKT) fit."""
        w = rbf_features(s, self.knots, self.sigma, order) @ self.G
        if order == 0:
            w = w + self.h[None, :]
        return w

    def is_linear_for(self, values: ArrayLike) -> NDArray[np.bool_]:
        """Per row of values (B, N): whether the closed form is exact (epsilon = 0, no active box)."""
        if self.epsilon != 0.0:
            return np.zeros(np.atleast_2d(values).shape[0], dtype=bool)
        return ~np.any(np.abs(np.atleast_2d(values) @ self.G.T) > self.C, axis=1)


class SVRTrajectory:
    """An RBF epsilon-SVR per flat output through timed waypoints (ENU, z up), scikit-learn style.

    Parameters
    ----------
    C : float, default 1e3
        Box constraint of the dual (eq. 22); large enough means exact interpolation at epsilon = 0.
    epsilon : float, default 0.0
        Width of the insensitive tube, in the unit of the values (m for positions, rad for yaw).
    sigma_s : float, default 1.0
        RBF width, in the unit of t (s).
    tol : float, default 1e-9
        OSQP absolute and relative tolerance.
    """

    _constraints: ClassVar[dict[str, Interval]] = {
        "C": Interval(float, 0.0, None, closed="neither"),
        "epsilon": Interval(float, 0.0, None, closed="left"),
        "sigma_s": Interval(float, 0.0, None, closed="neither"),
        "tol": Interval(float, 0.0, 1.0, closed="neither"),
    }

    def __init__(self, *, C: float = 1e3, epsilon: float = 0.0, sigma_s: float = 1.0, tol: float = 1e-9) -> None:
        self.C, self.epsilon, self.sigma_s, self.tol = C, epsilon, sigma_s, tol

    def fit(self, t: ArrayLike, waypoints: ArrayLike) -> Self:
        """t: (N,) s, strictly increasing; waypoints: (N,) or (N, D), e.g. (N, 4) as x, y, z in m, yaw in rad."""
        check_params("SVRTrajectory", vars(self), self._constraints)
        t_arr = np.asarray(t, float)
        _check_knots(t_arr, "SVRTrajectory.fit")
        f = np.asarray(waypoints, float)
        self._single_output = f.ndim == 1
        f2 = f[:, None] if f.ndim == 1 else f
        if f2.ndim != 2 or f2.shape[0] != t_arr.size:
            raise ParameterError(
                f"SVRTrajectory.fit: waypoints must have shape (N,) or (N, D) with N = len(t) = {t_arr.size}, "
                f"got {f.shape}"
            )
        if not np.all(np.isfinite(f2)):
            raise ParameterError("SVRTrajectory.fit: waypoints must be finite")
        engine = SharedKernelSVR(t_arr, C=self.C, epsilon=self.epsilon, sigma=self.sigma_s, tol=self.tol)
        beta = np.empty((t_arr.size, f2.shape[1]))
        bias = np.empty(f2.shape[1])
        for d in range(f2.shape[1]):  # the general QP on purpose: this class is the reference implementation
            beta[:, d], bias[d] = engine._fit_qp(f2[:, d])
        self.knots_ = t_arr
        self.dual_coef_ = beta  # beta_i = alpha_i^+ - alpha_i^-, (N, D)
        self.intercept_ = bias  # (D,)
        self.support_ = np.flatnonzero(np.any(np.abs(beta) > 1e-6 * max(self.C, 1.0), axis=1))
        return self

    def predict(self, t: ArrayLike, order: int = 0) -> Array:
        """The model of eq. 26 (order 0) or its analytic time derivative of ``order`` (<= 4); unit/s^order."""
        if not hasattr(self, "dual_coef_"):
            raise ParameterError("SVRTrajectory.predict: call fit first")
        t_arr = np.atleast_1d(np.asarray(t, float))
        out = rbf_features(t_arr, self.knots_, self.sigma_s, order) @ self.dual_coef_
        if order == 0:
            out = out + self.intercept_
        return out[:, 0] if self._single_output else out

    def flat_outputs(self, t: ArrayLike) -> FlatOutputs:
        """Flat outputs at times t (s) of a 4-output fit (x, y, z in m, yaw in rad)."""
        d = [np.atleast_2d(self.predict(t, k)) for k in range(MAX_ORDER + 1)]
        if d[0].shape[-1] != 4:
            raise ParameterError(f"SVRTrajectory.flat_outputs: needs 4 outputs (x, y, z, yaw), got {d[0].shape[-1]}")
        third = rbf_features(np.atleast_1d(np.asarray(t, float)), self.knots_, self.sigma_s, 3) @ self.dual_coef_
        return FlatOutputs(d[0][:, :3], d[1][:, :3], d[2][:, :3], d[3][:, :3], d[4][:, :3],
                           d[0][:, 3], d[1][:, 3], d[2][:, 3], third[:, 3])
