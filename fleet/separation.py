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

from uavplan import kernels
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


SHIFT_BLOCK = 16
"""Samples per block of the as-flown separation's broad phase (:func:`flown_separation`)."""
_FINE_CHUNK = 8_192
"""Block pairs checked sample by sample at once (each (SHIFT_BLOCK, SHIFT_BLOCK, 3) floats)."""


def _block_boxes(pos: NDArray[np.float64], block: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per vehicle and block of ``block`` consecutive samples, the box of its positions: (V, NB, 3) twice (the
    last block padded with the last sample)."""
    v, t, _ = pos.shape
    nb = -(-t // block)
    padded = np.concatenate([pos, np.repeat(pos[:, -1:], nb * block - t, axis=1)], axis=1) if nb * block > t else pos
    b = padded.reshape(v, nb, block, 3)
    return b.min(axis=2), b.max(axis=2)


def block_boxes(pos: NDArray[np.float64], reach_samples: NDArray[np.intp], block: int = SHIFT_BLOCK
                ) -> tuple[NDArray[np.float64], ...]:
    """Each vehicle's box per block of samples, and the same grown over its reach (in blocks): lo, hi, dlo, dhi
    (V, NB, 3) (what :func:`shifted_minima` reads)."""
    lo, hi = _block_boxes(pos, block)
    dlo, dhi = _dilate(lo, hi, -(-np.asarray(reach_samples, np.intp) // block))
    return lo, hi, dlo, dhi


def _dilate(lo: NDArray[np.float64], hi: NDArray[np.float64], reach: NDArray[np.intp]
            ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Each vehicle's block boxes (V, NB, 3) grown over ``reach[v]`` blocks either side: the box of everywhere it
    is within that many blocks of each block."""
    from scipy.ndimage import maximum_filter1d, minimum_filter1d

    out_lo, out_hi = lo.copy(), hi.copy()
    for k in np.unique(reach):
        if k <= 0:
            continue
        rows = np.flatnonzero(reach == k)
        out_lo[rows] = minimum_filter1d(lo[rows], size=2 * int(k) + 1, axis=1, mode="nearest")
        out_hi[rows] = maximum_filter1d(hi[rows], size=2 * int(k) + 1, axis=1, mode="nearest")
    return out_lo, out_hi


@dataclass(frozen=True)
class ShiftedMinima:
    """Pairs (i < j) of flights that come within their separation + ``pad_m`` at some pair of instants within
    their relative timing window, with the exact smallest centre distance there (m); pairs not listed stay
    further apart than that at every such pair of instants."""

    i: NDArray[np.intp]
    j: NDArray[np.intp]
    distance_m: NDArray[np.float64]
    pad_m: float
    candidates: int
    """Block pairs the broad phase handed to the sample-by-sample check."""


def shifted_minima(pos: NDArray[np.float64], core: slice, shifts: NDArray[np.intp], reach_samples: NDArray[np.intp],
                   need_m: NDArray[np.float64], pad_m: float, *, block: int = SHIFT_BLOCK,
                   rows: NDArray[np.intp] | None = None, boxes: tuple[NDArray[np.float64], ...] | None = None
                   ) -> ShiftedMinima:
    """For every pair (i < j) of the V flights sampled on one grid (``pos`` (V, T, 3) m): the smallest
    |pos[i, t] - pos[j, t']| over the samples t of ``core`` and t' with |t - t'| <= shifts[i, j], exactly, for
    every pair where it is at most need_m[i, j] + pad_m.

    ``reach_samples[v]``: how far (samples) vehicle v may run early or late; shifts[i, j] <= reach[i] + reach[j]
    must hold. The broad phase: each vehicle's box per block of ``block`` samples, grown over its own reach (for
    two instants within the window there is an instant within each vehicle's reach of its own), and over half of
    its largest separation + pad in space; vehicles whose grown boxes overlap in a block are candidates. Each
    candidate's blocks of i (within its reach) and of j (within the pair's shift) whose plain boxes come within
    need + pad are then checked sample by sample. Vectorised over pairs and blocks. ``rows``: only the pairs that
    involve these vehicles (after one of them changed). ``boxes``: the block boxes and their dilations
    (:func:`block_boxes`), if already at hand."""
    v, t_total, _ = pos.shape
    reach_b = -(-np.asarray(reach_samples, np.intp) // block)
    lo, hi, dlo, dhi = boxes if boxes is not None else block_boxes(pos, reach_samples, block)
    nb = lo.shape[1]
    half = 0.5 * need_m.max(axis=1) + 0.5 * pad_m + 1e-9  # >= half of every pair's need + pad, per vehicle
    # 1. candidate (i, j, block) triples: the dilated boxes, grown in space, overlap in that block
    glo, ghi = dlo - half[:, None, None], dhi + half[:, None, None]
    empty = ShiftedMinima(np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0), pad_m, 0)
    if rows is not None:  # the given vehicles against every other, block by block
        ci, cj, cb = [], [], []
        for r in np.unique(np.asarray(rows, np.intp)):
            hit = np.all((glo[r][None] <= ghi) & (glo <= ghi[r][None]), axis=-1)  # (V, NB)
            hit[r] = False
            o, blk = np.nonzero(hit)
            ci.append(np.minimum(o, r))
            cj.append(np.maximum(o, r))
            cb.append(blk)
        i_c, j_c, b_c = (np.concatenate(x).astype(np.intp) for x in (ci, cj, cb))
    else:  # block by block: every pair of vehicles whose grown boxes overlap there
        ci, cj, cb = [], [], []
        for b in range(nb):
            i, j = box_pairs(glo[:, b], ghi[:, b])
            if i.size:
                ci.append(i)
                cj.append(j)
                cb.append(np.full(i.size, b, np.intp))
        if not ci:
            return empty
        i_c, j_c, b_c = np.concatenate(ci), np.concatenate(cj), np.concatenate(cb)
    if i_c.size == 0:
        return empty
    # 2. i's blocks within its reach of each candidate block (the instant t lies there), unique per pair
    ri = reach_b[i_c]
    span = int(ri.max()) if ri.size else 0
    off = np.arange(-span, span + 1)
    bi = b_c[:, None] + off[None, :]
    keep = (np.abs(off)[None, :] <= ri[:, None]) & (bi >= 0) & (bi < nb)
    rows = np.repeat(np.arange(i_c.size), keep.sum(axis=1))
    key = np.unique(((i_c[rows].astype(np.int64) * v + j_c[rows]) * nb) + bi[keep])
    pi, pj, pbi = (key // nb) // v, (key // nb) % v, key % nb
    # only blocks that hold core samples of i
    c0, c1 = core.start or 0, core.stop if core.stop is not None else t_total
    in_core = ((pbi + 1) * block > c0) & (pbi * block < c1)
    pi, pj, pbi = pi[in_core], pj[in_core], pbi[in_core]
    # 3. j's blocks within the pair's shift of each of i's blocks, whose plain boxes come within need + pad
    sh = shifts[pi, pj]
    rj = -(-sh // block) + 1
    span = int(rj.max()) if rj.size else 0
    off = np.arange(-span, span + 1)
    bj = pbi[:, None] + off[None, :]
    keep = (np.abs(off)[None, :] <= rj[:, None]) & (bj >= 0) & (bj < nb)
    rows = np.repeat(np.arange(pi.size), keep.sum(axis=1))
    qi, qj, qbi, qbj = pi[rows], pj[rows], pbi[rows], bj[keep]
    gap = np.maximum(lo[qj, qbj] - hi[qi, qbi], lo[qi, qbi] - hi[qj, qbj]).max(axis=1)  # Chebyshev box gap
    near = gap <= need_m[qi, qj] + pad_m
    qi, qj, qbi, qbj = qi[near], qj[near], qbi[near], qbj[near]
    if qi.size == 0:
        return empty
    n_candidates = int(qi.size)
    # 4. sample by sample: every (t, t') of the two blocks with t in the core and |t - t'| within the shift, the
    # block pairs nearest first; a block pair whose boxes keep further apart than the smallest distance its pair
    # already has cannot lower it and is skipped (exact: the box gap bounds every distance between the blocks)
    pair, pid = np.unique(qi.astype(np.int64) * v + qj, return_inverse=True)
    best = np.full(pair.size, np.inf)
    order = np.argsort(gap[near], kind="stable")
    gap_q = gap[near][order]
    qi, qj, qbi, qbj, pid = qi[order], qj[order], qbi[order], qbj[order], pid[order]
    if kernels.AVAILABLE:  # one block pair at a time, each pruned against its pair's best so far
        best = kernels.block_pair_minima(np.ascontiguousarray(pos, dtype=np.float64), qi, qj, qbi, qbj,
                                         pid.astype(np.intp), gap_q, np.ascontiguousarray(shifts, dtype=np.intp),
                                         block, c0, c1, pair.size)
    else:
        _fine_minima(best, pos, qi, qj, qbi, qbj, pid, gap_q, shifts, block, c0, c1)
    ii, jj = (pair // v).astype(np.intp), (pair % v).astype(np.intp)
    close = best <= need_m[ii, jj] + pad_m
    return ShiftedMinima(ii[close], jj[close], best[close], pad_m, n_candidates)


def _fine_minima(best: NDArray[np.float64], pos: NDArray[np.float64], qi: NDArray[np.intp], qj: NDArray[np.intp],
                 qbi: NDArray[np.intp], qbj: NDArray[np.intp], pid: NDArray[np.intp], gap_q: NDArray[np.float64],
                 shifts: NDArray[np.intp], block: int, c0: int, c1: int) -> None:
    """The array form of :func:`uavplan.kernels.block_pair_minima` (its reference), into ``best``: block pairs
    _FINE_CHUNK at a time, a chunk's pairs pruned against the bests before it."""
    t_total = pos.shape[1]
    steps = np.arange(block)
    for s0 in range(0, qi.size, _FINE_CHUNK):
        sl = np.arange(s0, min(s0 + _FINE_CHUNK, qi.size))
        sl = sl[gap_q[sl] < best[pid[sl]]]
        if sl.size == 0:
            continue
        ti = qbi[sl, None] * block + steps[None, :]  # (N, B)
        tj = qbj[sl, None] * block + steps[None, :]
        ok_i = (ti >= c0) & (ti < c1)
        ok_j = tj < t_total
        ti_c, tj_c = np.minimum(ti, t_total - 1), np.minimum(tj, t_total - 1)
        a = pos[qi[sl, None], ti_c]  # (N, B, 3)
        b = pos[qj[sl, None], tj_c]
        d = np.linalg.norm(a[:, :, None, :] - b[:, None, :, :], axis=-1)  # (N, B, B)
        valid = ok_i[:, :, None] & ok_j[:, None, :] & (
            np.abs(ti[:, :, None] - tj[:, None, :]) <= shifts[qi[sl], qj[sl]][:, None, None])
        np.minimum.at(best, pid[sl], np.where(valid, d, np.inf).min(axis=(1, 2)))


class FlownSeparation:
    """The separation of flights over the mission clock [t0_s, t1_s], kept up to date as flights change one at a
    time (:meth:`update`: only the pairs of the changed flight are measured again).

    Every pair must keep its centres r_i + r_j + margin + allowance_i + allowance_j apart at every instant, whatever
    the relative time shift within window_i + window_j (each vehicle may run early or late by its window). Exact
    sphere arithmetic on the separation grid of ``resolution``; shifts on the same grid (between two shifts a
    vehicle moves no more than between two samples). The pairs and instants that can come close are found by a
    space-time broad phase over blocks of samples (:func:`shifted_minima`); if no pair comes within PAD_M of its
    separation the pad grows until one does, so the fleet's smallest margin is always exact."""

    def __init__(self, flights: Sequence[Flight], margin_m: float, resolution: Resolution, *, t0_s: float,
                 t1_s: float) -> None:
        self.flights, self.margin_m, self.resolution = list(flights), margin_m, resolution
        self.t0_s, self.t1_s = t0_s, t1_s
        self.minima: dict[tuple[int, int], float] = {}
        if len(self.flights) >= 2:
            self._sample()
            self._measure_all()

    def _speed(self, f: Flight) -> float:
        probe = np.linspace(self.t0_s, self.t1_s, 800)
        return float(np.max(np.linalg.norm(f.motion.derivatives(probe)[1, :, :3], axis=-1)))

    def _grid_terms(self) -> tuple[float, float, float]:
        """What the sampling grid depends on: the fastest flight, the smallest radius, the longest window."""
        return max(self.speeds), min(f.radius_m for f in self.flights), max(f.window_s for f in self.flights)

    def _sample(self) -> None:
        fl = self.flights
        self.speeds = [self._speed(f) for f in fl]
        self.grid = self._grid_terms()
        self.fastest, smallest, self.w_max = self.grid
        self.dt = self.resolution.separation_dt_s(smallest, self.fastest)
        self.pad = int(math.ceil(2 * self.w_max / self.dt))
        self.n = int(math.ceil((self.t1_s - self.t0_s) / self.dt)) + 1
        self.ts = self.t0_s + self.dt * np.arange(-self.pad, self.n + self.pad)
        self.pos = np.stack([f.motion.positions(self.ts) for f in fl])  # (V, T, 3)
        self._pair_terms()
        self.boxes = block_boxes(self.pos, self.reach)

    def _pair_terms(self) -> None:
        fl = self.flights
        r = np.array([f.radius_m for f in fl])
        a = np.array([f.allowance_m for f in fl])
        w = np.array([f.window_s for f in fl])
        # the pair's required distance and shift range, in the exact arithmetic of the pairwise definition
        self.need = (((r[:, None] + r[None, :]) + self.margin_m) + a[:, None]) + a[None, :]
        self.shifts = np.ceil((w[:, None] + w[None, :]) / self.dt).astype(np.intp)
        self.reach = np.ceil(w / self.dt).astype(np.intp) + 1  # ceil((w_i + w_j) / dt) <= reach_i + reach_j

    def _measure(self, pad_m: float, rows: NDArray[np.intp] | None = None) -> ShiftedMinima:
        return shifted_minima(self.pos, slice(self.pad, self.pad + self.n), self.shifts, self.reach, self.need,
                              pad_m, rows=rows, boxes=self.boxes)

    def _measure_all(self) -> None:
        grow = PAD_M
        while True:
            found = self._measure(grow)
            if found.i.size or not np.isfinite(grow):
                break
            grow = grow * 8.0 if grow < 1e6 else math.inf  # nobody near: grow the pad until the closest pair shows
        self.grow_m = grow  # every pair within its separation + this is recorded (and no other)
        self.minima = {(int(i), int(j)): float(d) for i, j, d in zip(found.i, found.j, found.distance_m, strict=True)}

    def update(self, index: int, flight: Flight) -> SeparationReport:
        """Flight ``index`` flies ``flight`` now: its pairs measured again (all pairs on a new grid when the
        fleet's fastest flight, smallest radius or longest window changes with it, so that the figures are those of
        a separation made anew); the fleet's report."""
        self.flights[index] = flight
        if len(self.flights) < 2:
            return self.report()
        self.speeds[index] = self._speed(flight)
        if flight.motion.t_f > self.t1_s:  # it flies longer than the clock was sampled for: a new grid
            self.t1_s = flight.motion.t_f
            self._sample()
            self._measure_all()
            return self.report()
        if self._grid_terms() != self.grid:
            self._sample()
            self._measure_all()
            return self.report()
        self.pos[index] = flight.motion.positions(self.ts)
        self._pair_terms()
        row = block_boxes(self.pos[index:index + 1], self.reach[index:index + 1])
        for whole, part in zip(self.boxes, row, strict=True):
            whole[index] = part[0]
        self.minima = {k: d for k, d in self.minima.items() if index not in k}
        found = self._measure(self.grow_m, rows=np.array([index]))
        self.minima.update({(int(i), int(j)): float(d) for i, j, d in zip(found.i, found.j, found.distance_m,
                                                                         strict=True)})
        if not self.minima:  # nobody within the pad any more: grow it until the closest pair shows up again
            self._measure_all()
        return self.report()

    def margins_with(self, index: int, flight: Flight) -> dict[int, float] | None:
        """What :meth:`update` would find for flight ``index`` flying ``flight``, without keeping it: the margin
        (m: centre distance - required separation, each with its largest allowance) to every other flight j that
        comes within the pad (the others are further apart than their separation + the pad, so they keep it),
        keyed by j. None when ``flight`` would need a new grid (it flies longer or faster than the grid was
        sampled for, or has a smaller radius or a longer window), as :meth:`update` would make: ask
        :meth:`update` or measure the pairs another way then."""
        if len(self.flights) < 2:
            return {}
        old_flight, old_speed = self.flights[index], self.speeds[index]
        speed = self._speed(flight)
        fastest, smallest, w_max = self.grid
        if (flight.motion.t_f > self.t1_s or speed > fastest or flight.radius_m < smallest
                or flight.window_s > w_max):
            return None
        old_pos = self.pos[index].copy()
        old_rows = [b[index].copy() for b in self.boxes]
        try:
            self.flights[index], self.speeds[index] = flight, speed
            self.pos[index] = flight.motion.positions(self.ts)
            self._pair_terms()
            row = block_boxes(self.pos[index:index + 1], self.reach[index:index + 1])
            for whole, part in zip(self.boxes, row, strict=True):
                whole[index] = part[0]
            found = self._measure(self.grow_m, rows=np.array([index]))
            return {int(j if i == index else i): float(d - self.need[i, j])
                    for i, j, d in zip(found.i, found.j, found.distance_m, strict=True)}
        finally:
            self.flights[index], self.speeds[index] = old_flight, old_speed
            self.pos[index] = old_pos
            for whole, part in zip(self.boxes, old_rows, strict=True):
                whole[index] = part
            self._pair_terms()

    def report(self) -> SeparationReport:
        if len(self.flights) < 2 or not self.minima:
            return SeparationReport(math.inf, None, ())
        keys = sorted(self.minima)
        i = np.array([k[0] for k in keys], np.intp)
        j = np.array([k[1] for k in keys], np.intp)
        margin = np.array([self.minima[k] for k in keys]) - self.need[i, j]
        k = int(np.lexsort((j, i, margin))[0])
        bad = np.flatnonzero(margin < 0)
        conflicts = tuple(Conflict(int(i[c]), int(j[c]), float(margin[c])) for c in bad)  # keys sorted: by (i, j)
        return SeparationReport(float(margin[k]), (self.flights[int(i[k])].id, self.flights[int(j[k])].id),
                                conflicts)


def flown_separation(flights: Sequence[Flight], margin_m: float, resolution: Resolution, *, t0_s: float,
                     t1_s: float) -> SeparationReport:
    """Separation of flights over the mission clock [t0_s, t1_s] (see :class:`FlownSeparation`)."""
    return FlownSeparation(flights, margin_m, resolution, t0_s=t0_s, t1_s=t1_s).report()
