"""The fleet's separation certificate: every pair of vehicles apart at every common instant.

Trajectories are time-aligned: every vehicle starts at t = 0 and hovers at its goal after its t_f. Two vehicles
must keep their centres at least r_i + r_j + margin apart (their safety radii and the mission's separation
margin). The check samples all plans on one grid (:meth:`uavplan.resolution.Resolution.separation_dt_s`) in
chunks of bounded memory; a space-time broad phase (a vectorised uniform grid over each vehicle's swept box in
short time windows, :func:`sampled_pairs`) hands the pairs that come near to the exact check, which finds every
conflicting pair exactly on that grid; FCL certifies each near pair again at its closest sample.

:func:`flown_separation` certifies what is flown (setpoint streams and waypoint missions under the autopilot
model, :mod:`uavplan.autopilot`) on the mission clock, with each vehicle's spatial and timing allowances.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

import fcl
import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavplan.resolution import Resolution
from uavplan.trajectory import Trajectory

Plan = tuple[str, Trajectory, float]
"""(vehicle id, trajectory, safety radius m)."""


@dataclass(frozen=True)
class Conflict:
    """Two vehicles (indices into the plans checked) that come ``shortfall_m`` closer than they must."""

    i: int
    j: int
    shortfall_m: float


@dataclass(frozen=True)
class SeparationReport:
    """min_margin_m: smallest centre distance minus the required one over all pairs and times (inf for < 2
    vehicles); closest: that pair's ids; conflicts: every pair below zero."""

    min_margin_m: float
    closest: tuple[str, str] | None
    conflicts: tuple[Conflict, ...]


WINDOW_SAMPLES = 8  # samples per time window of the broad phase
PAD_M = 0.5  # the broad phase finds, exactly, every pair that comes within its separation + PAD_M
CHUNK_VALUES = 12_000_000  # positions held at once (V x samples x 3 floats: about 96 MB)


@dataclass(frozen=True)
class PairMinima:
    """Every pair of vehicles (i < j, indices) whose margin (centre distance minus the separation it must keep,
    m) falls to ``pad_m`` or below at some sample, with its exact smallest margin and the sample where it
    occurs; pairs not listed stay more than ``pad_m`` above their separation at every sample."""

    i: NDArray[np.intp]
    j: NDArray[np.intp]
    margin_m: NDArray[np.float64]
    sample: NDArray[np.intp]
    pad_m: float
    candidates: int  # (pair, window) candidates the broad phase handed to the exact check


def box_pairs(lo: NDArray[np.float64], hi: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Every pair (i < j) of axis-aligned boxes (n, 3) that overlap (touching counts): a uniform grid whose
    cell is the largest extent of all but the largest 1 % of the boxes, each box filed under the cell of its
    lower corner, so that two overlapping boxes of that size lie in the same or adjacent cells; the oversized
    boxes are tested against every box. Cells are numbered z fastest, so the three cells of a column (x, y)
    with z - 1, z, z + 1 are one range of the sorted numbers: 5 range queries per box cover the half of its
    neighbourhood that pairs every two boxes once. Vectorised; pairs in no particular order."""
    n = lo.shape[0]
    empty = np.zeros(0, np.intp)
    if n < 2:
        return empty, empty
    ext = np.max(hi - lo, axis=1)
    cell = float(np.partition(ext, n - 1 - n // 100)[n - 1 - n // 100]) if n > 100 else float(ext.max())
    cell = max(cell, 1e-9)
    big = ext > cell
    out_i, out_j = [], []
    if big.any():  # oversized boxes against every box
        bi = np.flatnonzero(big)
        ov = np.all((lo[bi, None] <= hi[None]) & (lo[None] <= hi[bi, None]), axis=-1)  # (n_big, n)
        a, b = np.nonzero(ov)
        a = bi[a]
        keep = (a != b) & ~(big[b] & (b < a))  # each big-big pair once, no self pairs
        out_i.append(np.minimum(a[keep], b[keep]))
        out_j.append(np.maximum(a[keep], b[keep]))
    small = np.flatnonzero(~big)
    if small.size > 1:
        c = np.floor((lo[small] - lo[small].min(axis=0)) / cell).astype(np.int64) + 1
        dz = int(c[:, 2].max()) + 2
        dy = (int(c[:, 1].max()) + 2) * dz
        key = c[:, 0] * dy + c[:, 1] * dz + c[:, 2]
        order = np.argsort(key, kind="stable")
        skey = key[order]
        slo, shi = lo[small[order]], hi[small[order]]
        idx = np.arange(skey.size)
        for ox, oy in ((0, 0), (0, 1), (1, -1), (1, 0), (1, 1)):
            base = skey + ox * dy + oy * dz
            end = np.searchsorted(skey, base + 1, side="right")
            first = idx + 1 if (ox, oy) == (0, 0) else np.searchsorted(skey, base - 1, side="left")
            nb = np.maximum(end - first, 0)
            total = int(nb.sum())
            if total == 0:
                continue
            a = np.repeat(idx, nb)
            b = np.repeat(first - np.cumsum(nb) + nb, nb) + np.arange(total)
            ov = np.all((slo[a] <= shi[b]) & (slo[b] <= shi[a]), axis=-1)
            ga, gb = small[order[a[ov]]], small[order[b[ov]]]
            out_i.append(np.minimum(ga, gb))
            out_j.append(np.maximum(ga, gb))
    if not out_i:
        return empty, empty
    return np.concatenate(out_i).astype(np.intp), np.concatenate(out_j).astype(np.intp)


def _merge(acc: tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.intp]], key: NDArray[np.int64],
           m: NDArray[np.float64], k: NDArray[np.intp]) -> tuple[NDArray[np.int64], NDArray[np.float64],
                                                              NDArray[np.intp]]:
    """Per pair key, the smallest margin and its (earliest) sample."""
    key, m, k = np.concatenate([acc[0], key]), np.concatenate([acc[1], m]), np.concatenate([acc[2], k])
    o = np.lexsort((k, m, key))
    key, m, k = key[o], m[o], k[o]
    first = np.ones(key.size, bool)
    first[1:] = key[1:] != key[:-1]
    return key[first], m[first], k[first]


def sampled_pairs(chunks: Iterable[NDArray[np.floating]], half_m: ArrayLike, *, pad_m: float = PAD_M,
                  window: int = WINDOW_SAMPLES) -> PairMinima:
    """The space-time broad phase and the exact check of its candidates, over positions sampled on one time grid.

    ``chunks`` yields consecutive (V, n_k, 3) blocks of the V vehicles' positions (m, one frame) on the grid;
    pair (i, j) must keep its centres ``half_m[i] + half_m[j]`` apart. Each block is cut into windows of
    ``window`` samples; in each window every vehicle's swept box, grown by half_m + pad_m / 2, goes through
    :func:`box_pairs`, and each candidate pair's centre distance is computed exactly at every sample of the
    window. A pair that comes within its separation + pad_m at some sample has overlapping grown boxes in that
    window, so every such pair is found with its exact smallest margin."""
    half = np.asarray(half_m, dtype=np.float64)
    grow = (half + 0.5 * pad_m)[:, None]
    nv = half.size
    acc: tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.intp]] = (
        np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.intp))
    k0, candidates = 0, 0
    for block in chunks:
        n_k = block.shape[1]
        keys, ms, ks = [], [], []
        for w0 in range(0, n_k, window):
            win = block[:, w0:w0 + window]
            lo = win.min(axis=1) - grow
            hi = win.max(axis=1) + grow
            i, j = box_pairs(lo, hi)
            if i.size == 0:
                continue
            candidates += i.size
            need = half[i] + half[j]
            for c0 in range(0, i.size, 200_000):  # bounded temporaries
                ci, cj = i[c0:c0 + 200_000], j[c0:c0 + 200_000]
                d = np.linalg.norm((win[ci] - win[cj]).astype(np.float64), axis=-1) - need[c0:c0 + 200_000, None]
                arg = np.argmin(d, axis=1)
                m = d[np.arange(ci.size), arg]
                close = m <= pad_m
                keys.append(ci[close].astype(np.int64) * nv + cj[close])
                ms.append(m[close])
                ks.append(k0 + w0 + arg[close])
        if keys:
            acc = _merge(acc, np.concatenate(keys), np.concatenate(ms), np.concatenate(ks))
        k0 += n_k
    key, m, k = acc
    return PairMinima((key // nv).astype(np.intp), (key % nv).astype(np.intp), m, k.astype(np.intp), pad_m,
                      candidates)


def _fcl_margin(p: NDArray[np.float64], q: NDArray[np.float64], ra: float, rb: float) -> float:
    """FCL's distance between spheres of radii ra and rb at p and q (negative on contact)."""
    a = fcl.CollisionObject(fcl.Sphere(ra), fcl.Transform(p))
    b = fcl.CollisionObject(fcl.Sphere(rb), fcl.Transform(q))
    return float(fcl.distance(a, b, fcl.DistanceRequest(), fcl.DistanceResult()))


def separation(plans: Sequence[Plan], margin_m: float, resolution: Resolution, *, with_fcl: bool = True
               ) -> SeparationReport:
    """Time-aligned separation of the fleet on the grid of ``resolution``: the space-time broad phase
    (:func:`sampled_pairs`) finds every pair within its separation + PAD_M with its exact smallest margin; with
    ``with_fcl`` each of those pairs is certified again by FCL (spheres of radius r + margin / 2 at the pair's
    closest sample). If no pair comes that close, the pad grows until one does (the fleet-wide minimum is
    always exact)."""
    if len(plans) < 2:
        return SeparationReport(math.inf, None, ())
    horizon = max(t.t_f for _, t, _ in plans)
    vmax = max(float(np.max(np.linalg.norm(t.derivatives(np.linspace(0, t.t_f, 400))[1, :, :3], axis=-1)))
               for _, t, _ in plans)
    dt = resolution.separation_dt_s(min(r for _, _, r in plans), vmax)
    ts = np.linspace(0.0, horizon, int(math.ceil(horizon / dt)) + 1)
    half = np.array([r for _, _, r in plans]) + 0.5 * margin_m
    per = max(1, CHUNK_VALUES // (3 * len(plans)))
    per = max(WINDOW_SAMPLES, per - per % WINDOW_SAMPLES)

    def chunks() -> Iterable[NDArray[np.float64]]:
        for c0 in range(0, ts.size, per):
            yield np.stack([t.positions(ts[c0:c0 + per]) for _, t, _ in plans])

    pad = PAD_M
    found = sampled_pairs(chunks(), half, pad_m=pad)
    while found.i.size == 0:  # nobody near: grow the pad until the closest pair shows up
        pad *= 8.0
        found = sampled_pairs(chunks(), half, pad_m=pad)
    o = np.lexsort((found.j, found.i, found.margin_m))
    best = float(found.margin_m[o[0]])
    b_i, b_j = int(found.i[o[0]]), int(found.j[o[0]])
    neg = np.flatnonzero(found.margin_m < 0)
    neg = neg[np.lexsort((found.j[neg], found.i[neg]))]
    conflicts = tuple(Conflict(int(found.i[c]), int(found.j[c]), float(found.margin_m[c])) for c in neg)
    if not with_fcl:
        return SeparationReport(best, (plans[b_i][0], plans[b_j][0]), conflicts)
    fcl_min = math.inf
    for a, b, k in zip(found.i, found.j, found.sample, strict=True):  # the certificate of every near pair
        t = ts[k:k + 1]
        fcl_min = min(fcl_min, _fcl_margin(plans[a][1].positions(t)[0], plans[b][1].positions(t)[0],
                                           float(half[a]), float(half[b])))
    # FCL reports -1 on contact: then trust the exact sphere arithmetic for the depth
    overall = best if fcl_min < 0 or abs(fcl_min - best) < 1e-6 else min(best, fcl_min)
    return SeparationReport(overall, (plans[b_i][0], plans[b_j][0]), conflicts)


class Motion(Protocol):
    """Anything whose position is known at every instant of the mission clock: a planned trajectory (a
    setpoint stream) or the nominal flight of a waypoint mission (:class:`uavplan.autopilot.FlownPath`)."""

    @property
    def t_f(self) -> float: ...

    def positions(self, t_s: ArrayLike) -> NDArray[np.float64]: ...

    def derivatives(self, t_s: ArrayLike) -> NDArray[np.float64]: ...


@dataclass(frozen=True)
class Flight:
    """One vehicle as it will fly: its motion on the mission clock, its safety radius, and how far it may stray
    from that motion in space (``allowance_m``) and in time (``window_s``, either way)."""

    id: str
    motion: Motion
    radius_m: float
    allowance_m: float = 0.0
    window_s: float = 0.0


def flown_separation(flights: Sequence[Flight], margin_m: float, resolution: Resolution, *, t0_s: float,
                     t1_s: float) -> SeparationReport:
    """Separation of flights over the mission clock [t0_s, t1_s]: every pair must keep its centres
    r_i + r_j + margin + allowance_i + allowance_j apart at every instant, whatever the relative time shift
    within window_i + window_j (each vehicle may run early or late by its window). Exact sphere arithmetic on
    the separation grid of ``resolution``; shifts on the same grid (between two shifts a vehicle moves no more
    than between two samples)."""
    if len(flights) < 2:
        return SeparationReport(math.inf, None, ())
    probe = np.linspace(t0_s, t1_s, 800)
    fastest = max(float(np.max(np.linalg.norm(f.motion.derivatives(probe)[1, :, :3], axis=-1))) for f in flights)
    dt = resolution.separation_dt_s(min(f.radius_m for f in flights), fastest)
    w_max = 2 * max(f.window_s for f in flights)
    pad = int(math.ceil(w_max / dt))
    n = int(math.ceil((t1_s - t0_s) / dt)) + 1
    ts = t0_s + dt * np.arange(-pad, n + pad)
    pos = np.stack([f.motion.positions(ts) for f in flights])  # (V, T, 3)
    core = slice(pad, pad + n)
    lo, hi = pos.min(axis=1), pos.max(axis=1)
    best, best_pair, conflicts = math.inf, None, []
    for i in range(len(flights)):
        for j in range(i + 1, len(flights)):
            a, b = flights[i], flights[j]
            need = a.radius_m + b.radius_m + margin_m + a.allowance_m + b.allowance_m
            gap = float(np.max(np.maximum(lo[j] - hi[i], lo[i] - hi[j])))
            if gap > need and gap - need > best:
                continue
            k_max = int(math.ceil((a.window_s + b.window_s) / dt))
            d_min = math.inf
            for k in range(-k_max, k_max + 1):
                d = np.linalg.norm(pos[i, core] - pos[j, pad + k:pad + k + n], axis=-1)
                d_min = min(d_min, float(d.min()))
            m = d_min - need
            if m < best:
                best, best_pair = m, (a.id, b.id)
            if m < 0:
                conflicts.append(Conflict(i, j, m))
    return SeparationReport(best, best_pair, tuple(conflicts))
