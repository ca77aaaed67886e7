"""Compiled kernels of the swarm's evaluation (numba), each a loop over candidates and samples without the
temporaries of the array form: the adaptive time laws and tabulated paths (:func:`law_and_path`,
:func:`dynamics_grid`, :func:`warp_fit`), the flight they imply (:func:`flight`: time derivatives, flatness, rotor
thrusts and torques, shaft energy, body torques), the aging objective (:func:`fatigue_surrogate`,
:func:`bearing_and_energy`), the built-in objectives' and penalties' sums and the obstacles' penetration, and
the certificate's rainflow count (:func:`rainflow`).

Each kernel computes what its reference computes, in the same formulas and, where the order is visible, in the
same order (the references stay the definition and the fallback: :func:`uavplan.trajectory.adaptive_derivatives`,
:func:`uavplan.trajectory.hermite_rows`, :func:`uavplan.trajectory.compose`,
:func:`uavplan.flatness.state_components`, :meth:`uavplan.trajectory.WarpFitter.fit`, the ``aging`` functions and
the constraints' array forms): the results agree to round-off, tests compare them. The evaluator runs them when
:attr:`uavplan.objectives.Evaluator.compiled` is True (the default where numba imports). Compiled on first use and
cached on disk by numba (about 10 s of CPU once per source version; a process then loads them in about 0.3 s).
The kernels use numpy's error model (a division by zero gives inf or nan as in the reference, not an exception),
which also lets LLVM vectorise their sample loops.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .airframe import Airframe

Array = NDArray[np.float64]

try:  # pragma: no cover - numba is a dependency; the references serve if it cannot be imported
    import numba

    _jit = numba.njit(cache=True, nogil=True, error_model="numpy")
    AVAILABLE = True
except ImportError:  # pragma: no cover
    AVAILABLE = False

    def _jit(f):  # type: ignore[no-untyped-def]
        return f


@_jit  # type: ignore[misc]
def dynamics_grid(rho: Array, ramp: Array, mid: Array) -> tuple[Array, Array]:  # pragma: no cover - compiled
    """:meth:`uavplan.objectives.Evaluator._dynamics_grid`: per candidate (rho (B,)), tau (B, Md) of the dynamics
    samples, ``ramp`` (R,) spread over each ramp and ``mid`` (P,) over the plateau between, and their trapezoid
    weights (B, Md) on [0, 1]."""
    b_n, r_n, p_n = rho.size, ramp.size, mid.size
    m_n = 2 * r_n + p_n
    tau = np.empty((b_n, m_n))
    w = np.zeros((b_n, m_n))
    for b in range(b_n):
        r = rho[b]
        tb, wb = tau[b], w[b]
        for i in range(r_n):
            tb[i] = r * ramp[i]
            tb[r_n + p_n + i] = 1.0 - r * ramp[r_n - 1 - i]
        for i in range(p_n):
            tb[r_n + i] = r + (1.0 - 2.0 * r) * mid[i]
        for i in range(m_n - 1):
            half = 0.5 * (tb[i + 1] - tb[i])
            wb[i] += half
            wb[i + 1] += half
    return tau, w


@_jit  # type: ignore[misc]
def law_and_path(tau: Array, rho: Array, coef: Array, falling: Array, table: Array, orders: int, vary: NDArray[np.intp],
                 const: Array, v_lim: Array) -> tuple[Array, Array, Array]:  # pragma: no cover - compiled
    """For B candidates: the adaptive law s(tau) = w(u(tau)) and its tau-derivatives 0..orders-1 (orders, B, M) at
    each candidate's own samples ``tau`` (B, M) (orders 1 or 5), the tabulated path's derivatives 0..orders-1 with
    respect to s there (orders, 4, B, M), and the path's peak rate (B,), max over samples and axes of
    |dP_i/ds ds/dtau| / v_lim,i (0 for orders 1).

    The path's varying axes ``vary`` (Dv,) are interpolated (cubic Hermite, as
    :func:`uavplan.trajectory.hermite_rows`) in ``table`` (B, Dv, orders + 1, G), their values and derivatives on
    G even points of [0, 1]; the other axes hold their value const (4, B) and zero derivatives. rho (B,): ramp
    fractions of the cruise laws u; coef (B, K + 2): monomial coefficients of the warps w; falling (5, >= K + 2):
    falling factorials (the factor of u^(i - k) in the k-th derivative of u^i); v_lim (3,) m/s.
    """
    b_n, m_n = tau.shape
    d_v, g = table.shape[1], table.shape[3]
    deg = coef.shape[1] - 1
    law = np.empty((orders, b_n, m_n))
    path = np.zeros((orders, 4, b_n, m_n))
    peak = np.zeros(b_n)
    h = 1.0 / (g - 1)
    u = np.empty((5, m_n))
    w = np.empty((5, m_n))
    i0 = np.empty(m_n, dtype=np.intp)
    basis = np.empty((4, m_n))
    moving = np.zeros(4, dtype=np.bool_)
    for j in range(d_v):
        moving[vary[j]] = True
    for b in range(b_n):
        r = rho[b]
        c = 1.0 / (1.0 - r)
        tb = tau[b]
        for m in range(m_n):  # the cruise law u and its derivatives (cruise_derivatives): one smoothstep, both ramps
            tc = min(max(tb[m], 0.0), 1.0)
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
            u[0, m] = half if first else 1.0 - half
            u[1, m] = c * r0
            u[2, m] = sign * c * r1 / r
            u[3, m] = c * r2 / r**2
            u[4, m] = sign * c * r3 / r**3
        u0 = u[0]
        for k in range(min(orders, deg + 1)):  # the warp w and its derivatives at u: Horner, a vector loop per term
            wk = w[k]
            top = coef[b, deg] * falling[k, deg]
            for m in range(m_n):
                wk[m] = top
            for i in range(deg - 1, k - 1, -1):
                ci = coef[b, i] * falling[k, i]
                for m in range(m_n):
                    wk[m] = wk[m] * u0[m] + ci
        for m in range(m_n):
            law[0, b, m] = w[0, m]
        if orders > 1:  # Faa di Bruno (compose with t_f = 1)
            for m in range(m_n):
                u1, u2, u3, u4 = u[1, m], u[2, m], u[3, m], u[4, m]
                w1, w2, w3, w4 = w[1, m], w[2, m], w[3, m], w[4, m]
                law[1, b, m] = w1 * u1
                law[2, b, m] = w2 * u1**2 + w1 * u2
                law[3, b, m] = w3 * u1**3 + w2 * (3.0 * u1 * u2) + w1 * u3
                law[4, b, m] = w4 * u1**4 + w3 * (6.0 * u1**2 * u2) + w2 * (3.0 * u2**2 + 4.0 * u1 * u3) + w1 * u4
        for m in range(m_n):  # the path at s (hermite_rows): each sample's interval and basis
            f = min(max(w[0, m], 0.0), 1.0) * (g - 1)
            i = min(int(f), g - 2)
            t = f - i
            t2 = t * t
            t3 = t2 * t
            i0[m] = i
            basis[0, m] = 2.0 * t3 - 3.0 * t2 + 1.0
            basis[1, m] = 3.0 * t2 - 2.0 * t3
            basis[2, m] = (t3 - 2.0 * t2 + t) * h
            basis[3, m] = (t3 - t2) * h
        for a in range(4):
            if not moving[a]:
                for m in range(m_n):
                    path[0, a, b, m] = const[a, b]
        for j in range(d_v):
            a = vary[j]
            for k in range(orders):
                lo, hi = table[b, j, k], table[b, j, k + 1]
                out = path[k, a, b]
                for m in range(m_n):
                    i = i0[m]
                    out[m] = (basis[0, m] * lo[i] + basis[1, m] * lo[i + 1] + basis[2, m] * hi[i]
                              + basis[3, m] * hi[i + 1])
            if orders > 1 and a < 3:
                pk = peak[b]
                p1, s1, vl = path[1, a, b], law[1, b], v_lim[a]
                for m in range(m_n):
                    pk = max(pk, abs(p1[m] * s1[m]) / vl)
                peak[b] = pk
    return law, path, peak


@_jit  # type: ignore[misc]
def _flight(p: Array, law: Array, t_f: Array, dt: Array, composed: bool, mass: float, g: float, ixx: float,
            iyy: float, izz: float, a_inv: Array, k: float, b_coef: float
            ) -> tuple[Array, Array, Array, Array]:  # pragma: no cover - compiled
    """See :func:`flight`; the airframe as its constants; ``composed``: p already holds the time derivatives."""
    _, d_n, b_n, m_n = p.shape
    d = p if composed else np.empty((5, d_n, b_n, m_n))
    tau = np.empty((4, b_n, m_n))
    shaft = np.empty(b_n)
    torque_sq = np.empty(b_n)
    cs = np.empty(m_n)
    sn = np.empty(m_n)
    power = np.empty(m_n)
    m_sq = np.empty(m_n)
    a00, a01, a02, a03 = a_inv[0, 0], a_inv[0, 1], a_inv[0, 2], a_inv[0, 3]
    a10, a11, a12, a13 = a_inv[1, 0], a_inv[1, 1], a_inv[1, 2], a_inv[1, 3]
    a20, a21, a22, a23 = a_inv[2, 0], a_inv[2, 1], a_inv[2, 2], a_inv[2, 3]
    a30, a31, a32, a33 = a_inv[3, 0], a_inv[3, 1], a_inv[3, 2], a_inv[3, 3]
    for b in range(b_n):
        if not composed:  # compose (Faa di Bruno), axis by axis: each sample loop is one vector loop
            inv = 1.0 / t_f[b]
            inv2 = inv * inv
            inv3 = inv2 * inv
            inv4 = inv2 * inv2
            s1v, s2v, s3v, s4v = law[1, b], law[2, b], law[3, b], law[4, b]
            for a in range(d_n):
                p0, p1, p2, p3, p4 = p[0, a, b], p[1, a, b], p[2, a, b], p[3, a, b], p[4, a, b]
                d0, d1, d2, d3, d4 = d[0, a, b], d[1, a, b], d[2, a, b], d[3, a, b], d[4, a, b]
                for j in range(m_n):
                    s1, s2, s3, s4 = s1v[j], s2v[j], s3v[j], s4v[j]
                    s1_2 = s1 * s1
                    d0[j] = p0[j]
                    d1[j] = p1[j] * (s1 * inv)
                    d2[j] = (p2[j] * s1_2 + p1[j] * s2) * inv2
                    d3[j] = (p3[j] * (s1_2 * s1) + p2[j] * (3.0 * s1 * s2) + p1[j] * s3) * inv3
                    d4[j] = (p4[j] * (s1_2 * s1_2) + p3[j] * (6.0 * s1_2 * s2)
                             + p2[j] * (3.0 * (s2 * s2) + 4.0 * s1 * s3) + p1[j] * s4) * inv4
        # the heading's cosine and sine, once per distinct yaw (a fixed yaw: once per candidate)
        psi_v = d[0, 3, b]
        last = np.nan
        c_last, s_last = 1.0, 0.0
        for j in range(m_n):
            if psi_v[j] != last:
                last = psi_v[j]
                c_last, s_last = np.cos(last), np.sin(last)
            cs[j], sn[j] = c_last, s_last
        # state_components, term by term
        axv, ayv, azv = d[2, 0, b], d[2, 1, b], d[2, 2, b]
        jxv, jyv, jzv = d[3, 0, b], d[3, 1, b], d[3, 2, b]
        sxv, syv, szv = d[4, 0, b], d[4, 1, b], d[4, 2, b]
        dpsi_v, ddpsi_v = d[1, 3, b], d[2, 3, b]
        t0v, t1v, t2v, t3v = tau[0, b], tau[1, b], tau[2, b], tau[3, b]
        for j in range(m_n):
            ax, ay, az = axv[j], ayv[j], azv[j]
            jx, jy, jz = jxv[j], jyv[j], jzv[j]
            sx, sy, sz = sxv[j], syv[j], szv[j]
            dpsi, ddpsi = dpsi_v[j], ddpsi_v[j]
            cpsi, spsi = cs[j], sn[j]
            tz = az + g
            t_norm = np.sqrt(ax * ax + ay * ay + tz * tz)
            thrust = mass * t_norm
            inv_t = 1.0 / t_norm
            zbx, zby, zbz = ax * inv_t, ay * inv_t, tz * inv_t
            ybx = zby * 0.0 - zbz * spsi  # z_B x x_C, x_C = (cos psi, sin psi, 0)
            yby = zbz * cpsi - zbx * 0.0
            ybz = zbx * spsi - zby * cpsi
            inv_n = 1.0 / np.sqrt(ybx * ybx + yby * yby + ybz * ybz)
            ybx, yby, ybz = ybx * inv_n, yby * inv_n, ybz * inv_n
            xbx = yby * zbz - ybz * zby
            xby = ybz * zbx - ybx * zbz
            xbz = ybx * zby - yby * zbx
            zj = zbx * jx + zby * jy + zbz * jz
            hx = inv_t * jx + (-zj * inv_t) * zbx
            hy = inv_t * jy + (-zj * inv_t) * zby
            hz = inv_t * jz + (-zj * inv_t) * zbz
            pr = -(hx * ybx + hy * yby + hz * ybz)
            qr = hx * xbx + hy * xby + hz * xbz
            xc_xb = cpsi * xbx + spsi * xby + 0.0 * xbz
            xc_yb = cpsi * ybx + spsi * yby + 0.0 * ybz
            xc_zb = cpsi * zbx + spsi * zby + 0.0 * zbz
            yc_xb = -spsi * xbx + cpsi * xby + 0.0 * xbz
            yc_yb = -spsi * ybx + cpsi * yby + 0.0 * ybz
            yc_zb = -spsi * zbx + cpsi * zby + 0.0 * zbz
            inv_xcxb = 1.0 / xc_xb
            rr = (pr * xc_zb + dpsi * yc_yb) * inv_xcxb
            wx = pr * xbx + qr * ybx + rr * zbx
            wy = pr * xby + qr * yby + rr * zby
            wz = pr * xbz + qr * ybz + rr * zbz
            vx = qr * xbx + (-pr) * ybx
            vy = qr * xby + (-pr) * yby
            vz = qr * xbz + (-pr) * ybz
            t_dot_rel = zj * inv_t
            t_ddot_rel = ((vx * jx + vy * jy + vz * jz) + (zbx * sx + zby * sy + zbz * sz)) * inv_t
            wwx = wy * vz - wz * vy
            wwy = wz * vx - wx * vz
            wwz = wx * vy - wy * vx
            two = -2.0 * t_dot_rel
            hax = inv_t * sx + (-t_ddot_rel) * zbx + two * vx + (-1.0) * wwx
            hay = inv_t * sy + (-t_ddot_rel) * zby + two * vy + (-1.0) * wwy
            haz = inv_t * sz + (-t_ddot_rel) * zbz + two * vz + (-1.0) * wwz
            dp = -(hax * ybx + hay * yby + haz * ybz)
            dq = hax * xbx + hay * xby + haz * xbz
            d_yc_yb = -dpsi * xc_yb + (pr * yc_zb - rr * yc_xb)
            d_xc_zb = dpsi * yc_zb + (qr * xc_xb - pr * xc_yb)
            d_xc_xb = dpsi * yc_xb + (rr * xc_yb - qr * xc_zb)
            dr = (ddpsi * yc_yb + dpsi * d_yc_yb + dp * xc_zb + pr * d_xc_zb - rr * d_xc_xb) * inv_xcxb
            mx = ixx * dp + (izz - iyy) * qr * rr
            my = iyy * dq + (ixx - izz) * rr * pr
            mz = izz * dr + (iyy - ixx) * pr * qr
            f0 = (a00 * thrust + a01 * mx + a02 * my + a03 * mz) * k
            f1 = (a10 * thrust + a11 * mx + a12 * my + a13 * mz) * k
            f2 = (a20 * thrust + a21 * mx + a22 * my + a23 * mz) * k
            f3 = (a30 * thrust + a31 * mx + a32 * my + a33 * mz) * k
            t0v[j], t1v[j], t2v[j], t3v[j] = f0, f1, f2, f3
            power[j] = (((f0 * np.sqrt(max(f0 / k, 0.0) / b_coef) + f1 * np.sqrt(max(f1 / k, 0.0) / b_coef))
                         + f2 * np.sqrt(max(f2 / k, 0.0) / b_coef)) + f3 * np.sqrt(max(f3 / k, 0.0) / b_coef))
            m_sq[j] = mx * mx + my * my + mz * mz
        # the two integrals over the candidate's quadrature weights (a separate loop: a sum is not a vector loop)
        se = 0.0
        mi = 0.0
        dtv = dt[b]
        for j in range(m_n):
            se += power[j] * dtv[j]
            mi += m_sq[j] * dtv[j]
        shaft[b] = se
        torque_sq[b] = mi
    return d, tau, shaft, torque_sq


def flight(path: Array, law: Array | None, t_f: Array, dt: Array, airframe: Airframe
           ) -> tuple[Array, Array, Array, Array]:
    """The flight of B candidates F(t) = P(s(t / t_f)) and what it asks of the airframe, in one pass.

    path (5, 4, B, M): d^k P / ds^k of (x, y, z, yaw) at each sample; law (5, B, M): d^k s / dtau^k there (None:
    ``path`` already holds the time derivatives d^k F / dt^k); t_f (B,) s; dt (B, M) quadrature weights, s.
    Returns the time derivatives (5, 4, B, M) (as :func:`uavplan.trajectory.compose`; ``path`` itself when law is
    None), the rotor drag torques (4, B, M) N m (the rotor thrusts of :func:`uavplan.flatness.state_components`
    times d / b), the shaft energy (B,) J (integral of the four rotors' tau w) and the integral of |M|^2 over the
    body torques (B,) N^2 m^2 s.
    """
    af = airframe
    p = np.ascontiguousarray(path, dtype=np.float64)
    composed = law is None
    s = np.empty((5, 0, 0)) if law is None else np.ascontiguousarray(law, dtype=np.float64)
    return _flight(p, s, np.ascontiguousarray(t_f, dtype=np.float64), np.ascontiguousarray(dt, dtype=np.float64),
                   composed, af.mass_kg, af.gravity_mps2, af.ixx_kg_m2, af.iyy_kg_m2, af.izz_kg_m2, af.mixer_inverse,
                   af.torque_ratio_m, af.thrust_coef_ns2)


@_jit  # type: ignore[misc]
def warp_fit(d1: Array, d2: Array, v_max: Array, a_lat: Array, strength: Array, grid: Array, proj_t: Array,
             slope_t: Array, rate_lo: float, rate_hi: float) -> Array:  # pragma: no cover - compiled
    """:meth:`uavplan.trajectory.WarpFitter.fit` candidate by candidate: warp coefficients (B, K) from P' and P''
    (3, B, G) on ``grid`` (G,), per-axis speed limits v_max (3,) m/s, lateral accelerations a_lat (B,) m/s^2 and
    strengths (B,); proj_t (G, K) the least-squares projection on the warp's terms, transposed, slope_t (K, G4)
    their w' - 1 on the fine grid where w' is kept within [rate_lo, rate_hi]."""
    b_n, g_n = d1.shape[1], d1.shape[2]
    k_n, g4 = proj_t.shape[1], slope_t.shape[1]
    rate = np.empty(g4)
    out = np.empty((b_n, k_n))
    dens = np.empty(g_n)
    u_of_s = np.empty(g_n)
    dev_s = np.empty(g_n)
    coef = np.empty(k_n)
    for b in range(b_n):
        a = a_lat[b]
        for i in range(g_n):  # the largest path rate the speed limits and the lateral acceleration allow
            x1, y1, z1 = d1[0, b, i], d1[1, b, i], d1[2, b, i]
            x2, y2, z2 = d2[0, b, i], d2[1, b, i], d2[2, b, i]
            rv = min(min(v_max[0] / max(abs(x1), 1e-9), v_max[1] / max(abs(y1), 1e-9)), v_max[2] / max(abs(z1), 1e-9))
            speed = np.sqrt(x1 * x1 + y1 * y1 + z1 * z1)
            cx = y1 * z2 - z1 * y2
            cy = z1 * x2 - x1 * z2
            cz = x1 * y2 - y1 * x2
            cross = np.sqrt(cx * cx + cy * cy + cz * cz)
            rc = np.sqrt(a * speed / max(cross, 1e-12))
            dens[i] = 1.0 / min(rv, rc)
        u_of_s[0] = 0.0  # u(s): the cumulative trapezoid integral of the density, normalised
        acc = 0.0
        for i in range(1, g_n):
            acc += 0.5 * (dens[i] + dens[i - 1]) * (grid[i] - grid[i - 1])
            u_of_s[i] = acc
        for i in range(g_n):
            u_of_s[i] = u_of_s[i] / acc
        j = 0  # s(u) on the grid: the inverse by linear interpolation (both increasing: one merge)
        for i in range(g_n):
            q = grid[i]
            while j + 1 < g_n - 1 and u_of_s[j + 1] <= q:
                j += 1
            x0, x1_ = u_of_s[j], u_of_s[j + 1]
            w = (q - x0) / (x1_ - x0 if x1_ > x0 else 1.0)
            w = min(max(w, 0.0), 1.0)
            dev_s[i] = grid[j] + w * (grid[j + 1] - grid[j]) - q
        st = strength[b]
        for k in range(k_n):
            coef[k] = 0.0
        for i in range(g_n):  # projection on the warp's terms (each term's sum in the order of the grid)
            for k in range(k_n):
                coef[k] += dev_s[i] * proj_t[i, k]
        for k in range(k_n):
            coef[k] *= st
        for i in range(g4):
            rate[i] = 0.0
        for k in range(k_n):  # w' - 1 on the fine grid (each point's sum in the order of the terms)
            ck = coef[k]
            for i in range(g4):
                rate[i] += ck * slope_t[k, i]
        dmin = rate[0]
        dmax = rate[0]
        for i in range(1, g4):
            dmin = min(dmin, rate[i])
            dmax = max(dmax, rate[i])
        shrink = 1.0
        if dmin < rate_lo - 1.0:
            shrink = (1.0 - rate_lo) / max(-dmin, 1e-300)
        if dmax > rate_hi - 1.0:
            shrink = min(shrink, (rate_hi - 1.0) / max(dmax, 1e-300))
        for k in range(k_n):
            out[b, k] = coef[k] * shrink
    return out


@_jit  # type: ignore[misc]
def fatigue_surrogate(x: Array, m: float) -> Array:  # pragma: no cover - compiled
    """:func:`uavplan.aging._fatigue_surrogate` row by row: sum_j n_j range_j^m of each zero-padded history of x
    (H, n), one scan per row. The padded history's steps are split into runs of one sign (a flat step continues
    the run before it) and at the maximum; each run against the trend (falling before the maximum, rising after
    it) adds |its total change|^m, and the ground-air-ground cycle adds (max - min(min, 0))^m."""
    h_n, n = x.shape
    out = np.empty(h_n)
    cube = m == 3.0
    for r in range(h_n):
        row = x[r]
        top = 0
        hi = row[0]
        lo = row[0]
        for i in range(1, n):  # the first maximum, as argmax
            if row[i] > hi:
                hi = row[i]
                top = i
            lo = min(lo, row[i])
        total = 0.0
        prev = 0.0
        sign = 0.0
        run = 0.0
        first = 0  # the step that opened the current run
        for k in range(n + 1):  # step k arrives at the padded history's point k + 1
            v = row[k] if k < n else 0.0
            d = v - prev
            prev = v
            s = 1.0 if d > 0.0 else (-1.0 if d < 0.0 else (0.0 if d == 0.0 else np.nan))
            if k > 0 and s == 0.0:
                s = sign  # a flat step continues the run before it
            if k == 0 or s != sign or k == top + 1:
                if k > 0:
                    against = run < 0.0 if first <= top else run > 0.0
                    if against:
                        a = abs(run)
                        total += a * a * a if cube else a**m
                run = d
                first = k
                sign = s
            else:
                run += d
        against = run < 0.0 if first <= top else run > 0.0
        if against:
            a = abs(run)
            total += a * a * a if cube else a**m
        peak = hi - min(lo, 0.0)
        out[r] = total + (peak * peak * peak if cube else peak**m)
    return out


@_jit  # type: ignore[misc]
def bearing_and_energy(f: Array, dt: Array, inv_b: float, exponent: float, k: float, inv_eta: float,
                       avionics_w: float) -> tuple[Array, Array]:  # pragma: no cover - compiled
    """:meth:`uavplan.aging.PhysicalAging._bearing_and_energy` before its bearing scale: rotor thrusts f (4, B, M)
    N and quadrature weights dt (B, M) s give integral of w f^p dt per rotor (4, B) (w = sqrt(f+ / b)) and the
    electrical energy (B,) J, integral of (k sum_i f_i w_i / eta + P_avionics) dt."""
    _, b_n, m_n = f.shape
    bearing = np.zeros((4, b_n))
    energy = np.zeros(b_n)
    shaft = np.empty(m_n)
    brg = np.empty(m_n)
    cube = exponent == 3.0
    for b in range(b_n):
        dtv = dt[b]
        for j in range(m_n):
            shaft[j] = 0.0
        for i in range(4):
            fv = f[i, b]
            if cube:  # ISO 281's ball bearings: no power function in the vector loop
                for j in range(m_n):
                    fp = max(fv[j], 0.0)
                    fw = fp * np.sqrt(fp * inv_b)
                    shaft[j] += fw
                    brg[j] = fw * fp * fp
            else:
                for j in range(m_n):
                    fp = max(fv[j], 0.0)
                    w = np.sqrt(fp * inv_b)
                    shaft[j] += fp * w
                    brg[j] = w * fp**exponent
            acc = 0.0
            for j in range(m_n):
                acc += brg[j] * dtv[j]
            bearing[i, b] = acc
        acc = 0.0
        for j in range(m_n):
            acc += (shaft[j] * k * inv_eta + avionics_w) * dtv[j]
        energy[b] = acc
    return bearing, energy


@_jit  # type: ignore[misc]
def warp_monomials(warp: Array) -> Array:  # pragma: no cover - compiled
    """:func:`uavplan.trajectory._warp_monomials`: (B, K + 2) monomial coefficients of w from the warp terms (B, K)."""
    b_n, k_n = warp.shape
    c = np.zeros((b_n, k_n + 2))
    for b in range(b_n):
        c[b, 1] = 1.0
        for j in range(k_n):
            c[b, j + 1] += warp[b, j]
        for j in range(k_n):
            c[b, j + 2] -= warp[b, j]
    return c


def adaptive_flight(table: Array, vary: NDArray[np.intp], const: Array, rho: Array, strength: Array, k_factor: Array,
                    v_max: Array, a_lat: float, fitter: Any, ramp: Array, mid: Array, falling: Array, v_lim: Array,
                    t_f_bounds: tuple[float, float], tau_pos: Array | None, airframe: Airframe
                    ) -> tuple[Array, Array, Array, Array, Array, Array, Array, Array, Array]:
    """The swarm's adaptive laws flown, from the tabulated paths on: the warps fitted (:func:`warp_fit`), the
    dynamics grids (:func:`dynamics_grid`), laws and paths there (:func:`law_and_path`), t_f from each candidate's
    time factor and peak rate, the flight (:func:`flight`) and the positions.

    table (B, Dv, 6, G) the varying axes' path and derivatives on ``fitter.grid`` (a
    :class:`uavplan.trajectory.WarpFitter`); const (4, B) the other axes' values; rho, strength, k_factor (B,) each
    candidate's ramp fraction, warp strength and time factor; v_max (3,) m/s, a_lat m/s^2 (the fitter's limits);
    ramp, mid: the dynamics grid's spacing; falling: falling factorials; v_lim (3,) m/s the tightened speed limits;
    t_f_bounds s; tau_pos (B, Mp) the position samples' tau, None: the dynamics grid's.

    Returns derivatives (5, 4, B, Md), t_f (B,), dt (B, Md), positions (3, B, Mp), warp terms (B, K), tau of the
    dynamics grid (B, Md), rotor torques (4, B, Md), shaft energy (B,), body torque integral (B,).

    The kernels are called one after the other from here rather than from one compiled driver: a driver would
    have LLVM optimise their loops again inside it (11 s more of cold compile for 0.1 ms a batch).
    """
    b, g = rho.size, table.shape[3]
    d1 = np.zeros((3, b, g))
    d2 = np.zeros((3, b, g))
    for j, a in enumerate(vary):
        if a < 3:
            d1[a], d2[a] = table[:, j, 1], table[:, j, 2]
    warp = warp_fit(d1, d2, np.asarray(v_max, np.float64), np.full(b, float(a_lat)),
                    np.ascontiguousarray(strength, dtype=np.float64), fitter.grid, fitter._proj_t, fitter._slope_t,
                    *fitter.rate_bounds)
    mono = warp_monomials(warp)
    tau_d, w_d = dynamics_grid(rho, ramp, mid)
    law, p, peak = law_and_path(tau_d, rho, mono, falling, table, 5, vary, const, v_lim)
    # the duration at which the speed touches its limit, a hair longer (as Evaluator._adaptive)
    t_f = np.clip(k_factor * (peak * (1.0 + 1e-9)), *t_f_bounds)
    dt = t_f[:, None] * w_d
    if tau_pos is None:
        pos = p[0, :3]
    else:
        pos = law_and_path(tau_pos, rho, mono, falling, table, 1, vary, const, v_lim)[1][0, :3]
    d, tau, shaft, torque_sq = flight(p, law, t_f, dt, airframe)
    return d, t_f, dt, pos, warp, tau_d, tau, shaft, torque_sq


# ---- the swarm's obstacle penalty ---------------------------------------------------------------------------------
@_jit  # type: ignore[misc]
def extent_and_step(x: Array, y: Array, z: Array) -> tuple[Array, Array, Array]:  # pragma: no cover - compiled
    """Per candidate of positions (B, M) each: the box of its samples, lower and upper corner (B, 3) m, and the
    largest distance between consecutive samples (B,) m."""
    b_n, m_n = x.shape
    lo = np.empty((b_n, 3))
    hi = np.empty((b_n, 3))
    step = np.empty(b_n)
    for b in range(b_n):
        xb, yb, zb = x[b], y[b], z[b]
        lo[b, 0], hi[b, 0], lo[b, 1], hi[b, 1], lo[b, 2], hi[b, 2] = xb[0], xb[0], yb[0], yb[0], zb[0], zb[0]
        s = -np.inf
        for m in range(1, m_n):
            lo[b, 0], hi[b, 0] = min(lo[b, 0], xb[m]), max(hi[b, 0], xb[m])
            lo[b, 1], hi[b, 1] = min(lo[b, 1], yb[m]), max(hi[b, 1], yb[m])
            lo[b, 2], hi[b, 2] = min(lo[b, 2], zb[m]), max(hi[b, 2], zb[m])
            dx, dy, dz = xb[m] - xb[m - 1], yb[m] - yb[m - 1], zb[m] - zb[m - 1]
            s = max(s, np.sqrt(dx * dx + dy * dy + dz * dz))
        step[b] = s
    return lo, hi, step


@_jit  # type: ignore[misc]
def sphere_penetration(x: Array, y: Array, z: Array, cx: float, cy: float, cz: float, radius: float,
                       need: float) -> tuple[Array, Array]:  # pragma: no cover - compiled
    """:meth:`uavplan.obstacles.Obstacle.penetration_xyz` of a sphere: max(need - d, 0) (B, M) and each row's
    smallest distance d (B,)."""
    b_n, m_n = x.shape
    pen = np.empty((b_n, m_n))
    row_min = np.empty(b_n)
    for b in range(b_n):
        xb, yb, zb, pb = x[b], y[b], z[b], pen[b]
        lo = np.inf
        for m in range(m_n):
            dx, dy, dz = xb[m] - cx, yb[m] - cy, zb[m] - cz
            d = np.sqrt(dx * dx + dy * dy + dz * dz) - radius
            pb[m] = max(need - d, 0.0)
            lo = min(lo, d)
        row_min[b] = lo
    return pen, row_min


@_jit  # type: ignore[misc]
def cylinder_penetration(x: Array, y: Array, z: Array, cx: float, cy: float, radius: float, z_min: float,
                         z_max: float, need: float) -> tuple[Array, Array]:  # pragma: no cover - compiled
    """:meth:`uavplan.obstacles.Obstacle.penetration_xyz` of a vertical cylinder (z_min, z_max may be infinite)."""
    b_n, m_n = x.shape
    pen = np.empty((b_n, m_n))
    row_min = np.empty(b_n)
    capped = not (np.isinf(z_min) and np.isinf(z_max))
    for b in range(b_n):
        xb, yb, zb, pb = x[b], y[b], z[b], pen[b]
        lo = np.inf
        for m in range(m_n):
            dx, dy = xb[m] - cx, yb[m] - cy
            d = np.sqrt(dx * dx + dy * dy) - radius
            if capped:
                axial = max(z_min - zb[m], zb[m] - z_max)
                rp, ap = max(d, 0.0), max(axial, 0.0)
                d = np.sqrt(rp * rp + ap * ap) + min(max(d, axial), 0.0)
            pb[m] = max(need - d, 0.0)
            lo = min(lo, d)
        row_min[b] = lo
    return pen, row_min


@_jit  # type: ignore[misc]
def box_penetration(x: Array, y: Array, z: Array, cx: float, cy: float, cz: float, cos_yaw: float, sin_yaw: float,
                    hx: float, hy: float, hz: float, need: float) -> tuple[Array, Array]:  # pragma: no cover - compiled
    """:meth:`uavplan.obstacles.Obstacle.penetration_xyz` of a box with half edges (hx, hy, hz) and yaw."""
    b_n, m_n = x.shape
    pen = np.empty((b_n, m_n))
    row_min = np.empty(b_n)
    for b in range(b_n):
        xb, yb, zb, pb = x[b], y[b], z[b], pen[b]
        lo = np.inf
        for m in range(m_n):
            px, py, pz = xb[m] - cx, yb[m] - cy, zb[m] - cz
            qx = abs(cos_yaw * px + sin_yaw * py) - hx
            qy = abs(-sin_yaw * px + cos_yaw * py) - hy
            qz = abs(pz) - hz
            ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
            d = np.sqrt(ox * ox + oy * oy + oz * oz) + min(max(max(qx, qy), qz), 0.0)
            pb[m] = max(need - d, 0.0)
            lo = min(lo, d)
        row_min[b] = lo
    return pen, row_min


@_jit  # type: ignore[misc]
def grid_penetration(x: Array, y: Array, z: Array, grid: NDArray[np.float32], origin: Array, upper: Array,
                     pitch: float, need: float, band: float) -> tuple[Array, Array]:  # pragma: no cover - compiled
    """The penetration of a signed distance grid (value at origin + (i, j, k) pitch, trilinear in between) for
    points (B, M) inside its box [origin, upper]; outside it the distance is at least ``band`` > need (no
    penetration): max(need - d, 0) (B, M) and each row's smallest interpolated distance, at most ``band`` (B,)."""
    b_n, m_n = x.shape
    ni, nj, nk = grid.shape[0] - 1, grid.shape[1] - 1, grid.shape[2] - 1
    pen = np.zeros((b_n, m_n))
    row_min = np.full(b_n, band)
    for b in range(b_n):
        xb, yb, zb, pb = x[b], y[b], z[b], pen[b]
        lo = band
        for m in range(m_n):
            px, py, pz = xb[m], yb[m], zb[m]
            if not (origin[0] <= px <= upper[0] and origin[1] <= py <= upper[1] and origin[2] <= pz <= upper[2]):
                continue
            fx, fy, fz = (px - origin[0]) / pitch, (py - origin[1]) / pitch, (pz - origin[2]) / pitch
            i0 = min(max(int(fx), 0), ni - 1)
            j0 = min(max(int(fy), 0), nj - 1)
            k0 = min(max(int(fz), 0), nk - 1)
            tx, ty, tz = fx - i0, fy - j0, fz - k0
            c = 0.0
            for di in range(2):
                wx = tx if di else 1 - tx
                for dj in range(2):
                    wy = ty if dj else 1 - ty
                    c += wx * wy * ((1 - tz) * grid[i0 + di, j0 + dj, k0] + tz * grid[i0 + di, j0 + dj, k0 + 1])
            pb[m] = max(need - c, 0.0)
            lo = min(lo, c)
        row_min[b] = lo
    return pen, row_min


@_jit  # type: ignore[misc]
def boxes_meet(lo: Array, hi: Array, boxes: Array) -> NDArray[np.bool_]:  # pragma: no cover - compiled
    """(B, O) whether candidate b's box [lo[b], hi[b]] (B, 3) meets box o of ``boxes`` (O, 2, 3) (closed boxes)."""
    b_n, o_n = lo.shape[0], boxes.shape[0]
    out = np.empty((b_n, o_n), dtype=np.bool_)
    for b in range(b_n):
        for o in range(o_n):
            out[b, o] = (boxes[o, 0, 0] <= hi[b, 0] and lo[b, 0] <= boxes[o, 1, 0] and boxes[o, 0, 1] <= hi[b, 1]
                         and lo[b, 1] <= boxes[o, 1, 1] and boxes[o, 0, 2] <= hi[b, 2] and lo[b, 2] <= boxes[o, 1, 2])
    return out


# ---- the other built-in objectives and penalties, each a sum over a candidate's samples ---------------------------
@_jit  # type: ignore[misc]
def norm_integral(d: Array, order: int, n_axes: int, dt: Array) -> Array:  # pragma: no cover - compiled
    """Integral of |d^order F / dt^order| over the first ``n_axes`` outputs, per candidate: derivatives
    (5, 4, B, M), quadrature weights dt (B, M) s -> (B,) (f1 with order 1 and 3 axes, f2 with order 3 and 4)."""
    b_n, m_n = dt.shape
    out = np.empty(b_n)
    for b in range(b_n):
        acc = 0.0
        for m in range(m_n):
            sq = 0.0
            for a in range(n_axes):
                v = d[order, a, b, m]
                sq += v * v
            acc += np.sqrt(sq) * dt[b, m]
        out[b] = acc
    return out


@_jit  # type: ignore[misc]
def weighted_square_integral(tau: Array, r: Array, dt: Array) -> Array:  # pragma: no cover - compiled
    """Integral of sum_i r_i tau_i^2 dt per candidate (f4): tau (4, B, M), weights r (4,), dt (B, M) -> (B,)."""
    n, b_n, m_n = tau.shape
    out = np.empty(b_n)
    for b in range(b_n):
        acc = 0.0
        for m in range(m_n):
            q = 0.0
            for i in range(n):
                q += r[i] * (tau[i, b, m] * tau[i, b, m])
            acc += q * dt[b, m]
        out[b] = acc
    return out


@_jit  # type: ignore[misc]
def speed_excess(d: Array, v_lim: Array) -> Array:  # pragma: no cover - compiled
    """Mean of max(|v_i| / v_lim,i - 1, 0) over each candidate's samples, per axis: derivatives (5, 4, B, M),
    v_lim (3,) m/s -> (B, 3)."""
    b_n, m_n = d.shape[2], d.shape[3]
    out = np.empty((b_n, 3))
    for i in range(3):
        inv = 1.0 / v_lim[i]
        for b in range(b_n):
            acc = 0.0
            for m in range(m_n):
                acc += max(abs(d[1, i, b, m]) * inv - 1.0, 0.0)
            out[b, i] = acc / m_n
    return out


@_jit  # type: ignore[misc]
def torque_excess(tau: Array, tau_hi: float, tau_lo: float, tau_max: float) -> Array:  # pragma: no cover - compiled
    """Mean over each candidate's samples of the rotors' summed excess max(tau / tau_hi - 1, 0) +
    max((tau_lo - tau) / tau_max, 0): tau (4, B, M) N m -> (B,)."""
    n, b_n, m_n = tau.shape
    inv_hi, inv_max = 1.0 / tau_hi, 1.0 / tau_max
    out = np.empty(b_n)
    for b in range(b_n):
        acc = 0.0
        for m in range(m_n):
            e = 0.0
            for i in range(n):
                t = tau[i, b, m]
                e += max(t * inv_hi - 1.0, 0.0) + max((tau_lo - t) * inv_max, 0.0)
            acc += e
        out[b] = acc / m_n
    return out


@_jit  # type: ignore[misc]
def bounds_excess(x: Array, y: Array, z: Array, lo: Array, hi: Array) -> Array:  # pragma: no cover - compiled
    """Mean over each candidate's samples of how far they lie outside the box [lo, hi] (3,) m (the largest excess
    over the axes, as :meth:`uavplan.obstacles.World.bounds_excess_xyz`): positions (B, M) each -> (B,)."""
    b_n, m_n = x.shape
    out = np.empty(b_n)
    bounded = np.array([np.isfinite(lo[a]) or np.isfinite(hi[a]) for a in range(3)])
    for b in range(b_n):
        acc = 0.0
        for m in range(m_n):
            e = 0.0
            for a in range(3):
                if bounded[a]:
                    c = x[b, m] if a == 0 else (y[b, m] if a == 1 else z[b, m])
                    e = max(e, max(lo[a] - c, 0.0) + max(c - hi[a], 0.0))
            acc += e
        out[b] = acc / m_n
    return out


@_jit  # type: ignore[misc]
def separation_shortfall(padded: Array, sizes: NDArray[np.intp], boxes: Array, window: int, movers: NDArray[np.intp],
                         needs: Array, t: Array, x: Array, y: Array, z: Array,
                         dt: float) -> Array:  # pragma: no cover - compiled
    """Mean over each candidate's samples of max(need - distance, 0) to each of ``movers``: tracks ``padded``
    (A, N, 3) m tabulated every ``dt`` s (``sizes`` (A,) samples each, held at the end), linearly interpolated at
    the samples' times ``t`` (B, M) s (increasing along a row); positions (B, M) each -> (len(movers), B), as
    :meth:`uavplan.constraints.Separation.penalty`'s array form. A candidate's run of samples within one window
    of ``window`` tabulation steps is skipped for a mover whose box over that window (``boxes`` (A, NW, 2, 3))
    keeps further than its need from the run's box: each of those samples adds exactly 0."""
    b_n, m_n = x.shape
    n_w = boxes.shape[1]
    span = dt * window
    out = np.zeros((movers.size, b_n))
    for b in range(b_n):
        m0 = 0
        while m0 < m_n:
            w_b = min(int(t[b, m0] / span), n_w - 1)
            m1 = m0 + 1
            while m1 < m_n and min(int(t[b, m1] / span), n_w - 1) == w_b:
                m1 += 1
            lx, hx, ly, hy, lz, hz = x[b, m0], x[b, m0], y[b, m0], y[b, m0], z[b, m0], z[b, m0]
            for m in range(m0 + 1, m1):
                lx, hx = min(lx, x[b, m]), max(hx, x[b, m])
                ly, hy = min(ly, y[b, m]), max(hy, y[b, m])
                lz, hz = min(lz, z[b, m]), max(hz, z[b, m])
            for j in range(movers.size):
                a = movers[j]
                need = needs[a]
                if (boxes[a, w_b, 0, 0] - need > hx or lx > boxes[a, w_b, 1, 0] + need
                        or boxes[a, w_b, 0, 1] - need > hy or ly > boxes[a, w_b, 1, 1] + need
                        or boxes[a, w_b, 0, 2] - need > hz or lz > boxes[a, w_b, 1, 2] + need):
                    continue
                top = sizes[a] - 1.0
                cap0, cap1 = max(sizes[a] - 2, 0), sizes[a] - 1
                acc = out[j, b]
                for m in range(m0, m1):
                    f = min(max(t[b, m] / dt, 0.0), top)
                    i0 = min(int(f), cap0)
                    w = f - i0 if top > 0 else 0.0
                    i1 = min(i0 + 1, cap1)
                    qx = padded[a, i0, 0] * (1.0 - w) + padded[a, i1, 0] * w
                    qy = padded[a, i0, 1] * (1.0 - w) + padded[a, i1, 1] * w
                    qz = padded[a, i0, 2] * (1.0 - w) + padded[a, i1, 2] * w
                    d2 = (x[b, m] - qx) ** 2 + (y[b, m] - qy) ** 2 + (z[b, m] - qz) ** 2
                    acc += max(need - math.sqrt(d2), 0.0)
                out[j, b] = acc
            m0 = m1
    for j in range(movers.size):
        for b in range(b_n):
            out[j, b] /= m_n
    return out


# ---- the certificate's sampling ----------------------------------------------------------------------------------
@_jit  # type: ignore[misc]
def thin_arc(arc: Array, step: float) -> NDArray[np.intp]:  # pragma: no cover - compiled
    """:meth:`uavplan.resolution.Resolution.thin` on the cumulative arc length ``arc`` (N,) m: from each kept
    sample, the last one at most ``step`` m further along (at least the next one), to the end."""
    n = arc.size
    keep = np.empty(n, np.intp)
    keep[0] = 0
    k, j = 1, 0
    while keep[k - 1] < n - 1:
        last = keep[k - 1]
        reach = arc[last] + step
        j = max(j, last + 1)
        while j + 1 < n and arc[j + 1] <= reach:
            j += 1
        nxt = j if arc[j] <= reach else last + 1
        keep[k] = max(nxt, last + 1)
        k += 1
    return keep[:k]


# ---- the fleet's separation as flown -------------------------------------------------------------------------
@_jit  # type: ignore[misc]
def block_pair_minima(pos: Array, qi: NDArray[np.intp], qj: NDArray[np.intp], qbi: NDArray[np.intp],
                      qbj: NDArray[np.intp], pid: NDArray[np.intp], gap: Array, shifts: NDArray[np.intp], block: int,
                      c0: int, c1: int, n_pairs: int) -> Array:  # pragma: no cover - compiled
    """The fine phase of :func:`uavplan.fleet.separation.shifted_minima`: for each candidate block pair (vehicle
    qi's block qbi against vehicle qj's block qbj, in order of their box gap ``gap``), the smallest
    |pos[qi, t] - pos[qj, t']| over t in the block and in [c0, c1), t' in the other block (within the T samples)
    and |t - t'| <= shifts[qi, qj]; minimised into its pair ``pid``: (n_pairs,) m, inf where nothing qualifies.
    A block pair whose gap is not below its pair's best so far cannot lower it and is skipped."""
    t_total = pos.shape[1]
    best = np.full(n_pairs, np.inf)
    for q in range(qi.size):
        p = pid[q]
        if not gap[q] < best[p]:
            continue
        i, j = qi[q], qj[q]
        sh = shifts[i, j]
        t0i, t0j = qbi[q] * block, qbj[q] * block
        m = best[p]
        for a in range(block):
            ti = t0i + a
            if ti < c0 or ti >= c1:
                continue
            xi, yi, zi = pos[i, ti, 0], pos[i, ti, 1], pos[i, ti, 2]
            for b in range(block):
                tj = t0j + b
                if tj >= t_total or abs(ti - tj) > sh:
                    continue
                d = math.sqrt((xi - pos[j, tj, 0]) ** 2 + (yi - pos[j, tj, 1]) ** 2 + (zi - pos[j, tj, 2]) ** 2)
                if d < m:
                    m = d
        best[p] = m
    return best


# ---- the certificate's exact aging figures ------------------------------------------------------------------------
@_jit  # type: ignore[misc]
def rainflow(series: Array, m: float) -> tuple[float, float, float]:  # pragma: no cover - compiled
    """Rainflow counting (ASTM E1049-85 5.4.4) of ``series`` (n,) as the ``rainflow`` package 3.3 counts it
    (``count_cycles``: its reversals, its three-point rule, half cycles 0.5 and equal ranges merged): returns
    sum_j n_j range_j^m over the ranges in increasing order, sum_j n_j and the largest range (0 without cycles)."""
    n = series.size
    if n < 2:
        return 0.0, 0.0, 0.0
    rev = np.empty(n)  # the package's reversals: first point, each change of slope sign, last point
    k = 0
    x_last, x = series[0], series[1]
    d_last = x - x_last
    rev[k] = x_last
    k += 1
    for i in range(2, n):
        x_next = series[i]
        if x_next == x:
            continue
        d_next = x_next - x
        if d_last * d_next < 0:
            rev[k] = x
            k += 1
        x_last, x = x, x_next
        d_last = d_next
    rev[k] = series[n - 1]
    k += 1
    pts = np.empty(k)  # the package's deque: pts[head:size]
    ranges = np.empty(k)
    counts = np.empty(k)
    c = 0
    head = 0
    size = 0
    for j in range(k):
        pts[size] = rev[j]
        size += 1
        while size - head >= 3:
            x1, x2, x3 = pts[size - 3], pts[size - 2], pts[size - 1]
            if abs(x3 - x2) < abs(x2 - x1):
                break
            if size - head == 3:  # Y holds the starting point: half a cycle, the first point dropped
                ranges[c], counts[c] = abs(pts[head] - pts[head + 1]), 0.5
                c += 1
                head += 1
            else:  # a full cycle: its peak and valley dropped
                ranges[c], counts[c] = abs(x1 - x2), 1.0
                c += 1
                last = pts[size - 1]
                size -= 3
                pts[size] = last
                size += 1
    while size - head > 1:  # the residue: half cycles
        ranges[c], counts[c] = abs(pts[head] - pts[head + 1]), 0.5
        c += 1
        head += 1
    if c == 0:
        return 0.0, 0.0, 0.0
    _heapsort_pairs(ranges, counts, c)  # any order of equal ranges: their counts (halves) add exactly
    total = 0.0
    cycles = 0.0
    r_cur = ranges[0]
    n_cur = 0.0
    for q in range(c):
        r = ranges[q]
        if r != r_cur:  # sorted(counts.items()): one term per distinct range
            total += n_cur * r_cur**m
            cycles += n_cur
            r_cur, n_cur = r, 0.0
        n_cur += counts[q]
    total += n_cur * r_cur**m
    cycles += n_cur
    return total, cycles, r_cur


@_jit  # type: ignore[misc]
def _heapsort_pairs(key: Array, value: Array, n: int) -> None:  # pragma: no cover - compiled
    """Sort key[:n] increasing in place, value[:n] along (a heap sort: np.argsort costs 1.4 s more to compile)."""
    for start in range(n // 2 - 1, -1, -1):
        _sift(key, value, start, n)
    for end in range(n - 1, 0, -1):
        key[0], key[end] = key[end], key[0]
        value[0], value[end] = value[end], value[0]
        _sift(key, value, 0, end)


@_jit  # type: ignore[misc]
def _sift(key: Array, value: Array, root: int, n: int) -> None:  # pragma: no cover - compiled
    while True:
        child = 2 * root + 1
        if child >= n:
            return
        if child + 1 < n and key[child + 1] > key[child]:
            child += 1
        if key[root] >= key[child]:
            return
        key[root], key[child] = key[child], key[root]
        value[root], value[child] = value[child], value[root]
        root = child


@_jit  # type: ignore[misc]
def shifted_gap_min(pa: Array, pb: Array, aa: Array, ab: Array, idx: NDArray[np.intp], k_max: int,
                    best: float) -> float:  # pragma: no cover - compiled
    """The smallest |pa[i] - pb[i + k]| - aa[i] - ab[i + k] over the samples i of ``idx`` and the shifts
    k = -k_max .. k_max (``pa``, ``aa`` indexed from k_max on: i is a sample of the core), starting from ``best``:
    :func:`uavplan.fleet.flights._pair_margin`'s loop over shifts."""
    for q in range(idx.size):
        i = idx[q] + k_max
        for k in range(-k_max, k_max + 1):
            j = i + k
            dx = pa[i, 0] - pb[j, 0]
            dy = pa[i, 1] - pb[j, 1]
            dz = pa[i, 2] - pb[j, 2]
            d = np.sqrt(dx * dx + dy * dy + dz * dz) - aa[i] - ab[j]
            if d < best:
                best = d
    return best
