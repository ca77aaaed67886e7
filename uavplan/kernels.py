"""Compiled kernels of the swarm's evaluation (numba): the adaptive time laws and the tabulated paths, sample by
sample for a whole swarm in one pass, without the temporaries of the array form.

Each kernel computes exactly what its NumPy reference computes, in the same formulas (the references stay the
definition and the fallback: :func:`uavplan.trajectory.adaptive_derivatives`, :func:`uavplan.trajectory.hermite_rows`
and :func:`uavplan.trajectory.compose`); the results agree to round-off (a test compares them on random
candidates). Compiled on first use and cached on disk by numba; without numba the references run.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

try:  # pragma: no cover - numba is a dependency; the references serve if it cannot be imported
    import numba

    _jit = numba.njit(cache=True, nogil=True)
    AVAILABLE = True
except ImportError:  # pragma: no cover
    AVAILABLE = False

    def _jit(f):  # type: ignore[no-untyped-def]
        return f


@_jit  # type: ignore[misc]
def law_and_path(tau: Array, rho: Array, coef: Array, falling: Array, table: Array, orders: int
                 ) -> tuple[Array, Array]:  # pragma: no cover - compiled
    """For B candidates: the adaptive law s(tau) = w(u(tau)) and its tau-derivatives 0..orders-1 (orders, B, M) at
    each candidate's own samples ``tau`` (B, M), and the tabulated path's derivatives 0..orders-1 with respect to
    s there (orders, B, M, D), by cubic Hermite interpolation of ``table`` (orders + 1, G, B, D).

    rho (B,): ramp fractions of the cruise laws u; coef (B, K + 2): monomial coefficients of the warps w;
    falling (5, >= K + 2): falling factorials (the factor of u^(i - k) in the k-th derivative of u^i).
    """
    b_n, m_n = tau.shape
    g = table.shape[1]
    d_n = table.shape[3]
    deg = coef.shape[1] - 1
    law = np.empty((orders, b_n, m_n))
    path = np.empty((orders, b_n, m_n, d_n))
    h = 1.0 / (g - 1)
    w = np.zeros(5)
    u = np.zeros(5)
    for b in range(b_n):
        r = rho[b]
        c = 1.0 / (1.0 - r)
        for m in range(m_n):
            # the cruise law u and its derivatives (cruise_derivatives): one smoothstep serves both ramps
            tc = min(max(tau[b, m], 0.0), 1.0)
            first = tc <= 0.5
            v = min(tc, 1.0 - tc) / r
            x = min(max(v, 0.0), 1.0)
            x2 = x * x
            x3 = x * x * x
            inside = 1.0 if 0.0 < x < 1.0 else 0.0
            r0 = x2 * x2 * (35.0 - 84.0 * x + 70.0 * x2 - 20.0 * x3)
            r1 = 140.0 * x3 * (1.0 - x) ** 3 * inside
            r2 = 420.0 * x2 * (1.0 - x) ** 2 * (1.0 - 2.0 * x) * inside
            r3 = 840.0 * x * (1.0 - x) * (1.0 - 5.0 * x + 5.0 * x2) * inside
            integral = x**5 * (7.0 - 14.0 * x + 10.0 * x**2 - 2.5 * x**3) + max(v - 1.0, 0.0)
            sign = 1.0 if first else -1.0
            half = c * r * integral
            u[0] = half if first else 1.0 - half
            u[1] = c * r0
            u[2] = sign * c * r1 / r
            u[3] = c * r2 / r**2
            u[4] = sign * c * r3 / r**3
            # the warp w and its derivatives at u (Horner on each derivative's coefficients)
            u0 = u[0]
            for k in range(min(orders, deg + 1)):
                acc = coef[b, deg] * falling[k, deg]
                for i in range(deg - 1, k - 1, -1):
                    acc = acc * u0 + coef[b, i] * falling[k, i]
                w[k] = acc
            s0 = w[0]
            law[0, b, m] = s0
            if orders > 1:  # Faa di Bruno (compose with t_f = 1)
                u1, u2, u3, u4 = u[1], u[2], u[3], u[4]
                law[1, b, m] = w[1] * u1
                law[2, b, m] = w[2] * u1**2 + w[1] * u2
                law[3, b, m] = w[3] * u1**3 + w[2] * (3.0 * u1 * u2) + w[1] * u3
                law[4, b, m] = (w[4] * u1**4 + w[3] * (6.0 * u1**2 * u2) + w[2] * (3.0 * u2**2 + 4.0 * u1 * u3)
                                + w[1] * u4)
            # the path at s (hermite_rows)
            f = min(max(s0, 0.0), 1.0) * (g - 1)
            i0 = min(int(f), g - 2)
            t = f - i0
            t2 = t * t
            t3 = t2 * t
            h00 = 2.0 * t3 - 3.0 * t2 + 1.0
            h01 = 3.0 * t2 - 2.0 * t3
            h10 = (t3 - 2.0 * t2 + t) * h
            h11 = (t3 - t2) * h
            for k in range(orders):
                for d in range(d_n):
                    path[k, b, m, d] = (h00 * table[k, i0, b, d] + h01 * table[k, i0 + 1, b, d]
                                        + h10 * table[k + 1, i0, b, d] + h11 * table[k + 1, i0 + 1, b, d])
    return law, path
