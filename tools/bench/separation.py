"""Separation certificate at drone-show scale: the space-time broad phase on 10,000 trajectories.

    python -m tools.bench separation                      # 10,000 vehicles, 15 min at 10 Hz, 1,000-vehicle check
    python -m tools.bench separation --vehicles 2000 --minutes 2 --subset 500   # a quick look

The show (synthetic, seeded): every vehicle holds a slot of a formation and flies a smoothstep transition of
TRANSITION_S to its slot in the next one; formations (2 m between neighbours) follow each other every
FORMATION_S: a vertical grid, a sphere, a horizontal grid, a tilted ring of rings, ...; a few cm of position
noise. Safety radius 0.15 m, separation margin 0.5 m (pairs must stay 0.8 m apart, centre to centre).

Measured: wall time and peak memory (tracemalloc peak of traced allocations, and the process's maximum resident
set) of :func:`uavplan.fleet.separation.sampled_pairs` over all samples, positions generated chunk by chunk as
a certificate reads them; then on a subset of the vehicles, the same broad phase against the exact check of
every pair at every sample (scipy's pdist per sample), compared pair by pair.
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import sys
import time
import tracemalloc
from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.distance import pdist

from uavplan.fleet.separation import PAD_M, sampled_pairs

RADIUS_M, MARGIN_M = 0.15, 0.5
FORMATION_S, TRANSITION_S = 60.0, 15.0
SPACING_M = 2.0


def formations(n: int, count: int, seed: int) -> NDArray[np.float64]:
    """(count, n, 3) formation slots in ENU (m), each a shape with neighbours about SPACING_M apart."""
    rng = np.random.default_rng(seed)
    side = int(math.ceil(math.sqrt(n)))
    g = np.arange(side * side)[:n]
    a, b = (g % side) * SPACING_M, (g // side) * SPACING_M
    shapes = []
    for k in range(count):
        kind = k % 4
        if kind == 0:  # vertical grid (x, z)
            p = np.column_stack([a, np.zeros(n), 20.0 + b])
        elif kind == 1:  # sphere, Fibonacci points, area per vehicle SPACING_M^2
            r = math.sqrt(n * SPACING_M**2 / (4 * math.pi))
            i = np.arange(n) + 0.5
            phi, th = np.arccos(1 - 2 * i / n), math.pi * (1 + 5**0.5) * i
            p = np.column_stack([r * np.cos(th) * np.sin(phi), r * np.sin(th) * np.sin(phi),
                                 30.0 + r + r * np.cos(phi)])
        elif kind == 2:  # horizontal grid at 60 m
            p = np.column_stack([a, b, np.full(n, 60.0)])
        else:  # rings of rings in a tilted plane
            ring = np.arange(n) // 200
            j = np.arange(n) % 200
            rr = 40.0 + SPACING_M * ring
            th = 2 * math.pi * j / 200 + 0.1 * ring
            p = np.column_stack([rr * np.cos(th), rr * np.sin(th) * 0.6, 80.0 + 0.8 * rr * np.sin(th)])
        perm = rng.permutation(n) if k else np.arange(n)  # who flies to which slot
        shapes.append(p[perm] - p.mean(axis=0) + (0.0, 0.0, p[:, 2].mean()))
    return np.stack(shapes)


class Show:
    """Every vehicle's position at any time: hold a formation, then a smoothstep transition to the next one."""

    def __init__(self, n: int, minutes: float, seed: int = 0) -> None:
        self.n, self.t_f = n, 60.0 * minutes
        self.slots = formations(n, int(math.ceil(self.t_f / FORMATION_S)) + 2, seed)
        self.noise_phase = np.random.default_rng(seed + 1).uniform(0, 2 * math.pi, (n, 3))

    def positions(self, t: NDArray[np.float64], rows: NDArray[np.intp] | slice = slice(None)) -> NDArray[np.float64]:
        """(V, len(t), 3) positions of the vehicles ``rows`` at times ``t`` (s)."""
        k = np.floor(t / FORMATION_S).astype(int)
        u = np.clip((t - k * FORMATION_S - (FORMATION_S - TRANSITION_S)) / TRANSITION_S, 0.0, 1.0)
        s = u * u * u * (10 - 15 * u + 6 * u * u)  # smoothstep: at rest at both ends
        a, b = self.slots[k][:, rows], self.slots[k + 1][:, rows]  # (T, V, 3)
        p = a + s[:, None, None] * (b - a)
        wobble = 0.03 * np.sin(0.7 * t[:, None, None] + self.noise_phase[rows][None])
        return np.ascontiguousarray((p + wobble).transpose(1, 0, 2))


GENERATION_S = [0.0]  # time spent generating positions inside the measured calls (s), subtracted


def chunks(show: Show, ts: NDArray[np.float64], per: int, rows: NDArray[np.intp] | slice = slice(None)
           ) -> Iterator[NDArray[np.float64]]:
    for c0 in range(0, ts.size, per):
        t0 = time.perf_counter()
        block = show.positions(ts[c0:c0 + per], rows)
        GENERATION_S[0] += time.perf_counter() - t0
        yield block


def exact_pairwise(show: Show, ts: NDArray[np.float64], rows: NDArray[np.intp], pad_m: float
                   ) -> dict[tuple[int, int], float]:
    """Every pair of ``rows`` (indices into rows) within separation + pad_m: smallest margin over all samples,
    from the distance of every pair at every sample."""
    need = 2 * (RADIUS_M + 0.5 * MARGIN_M)
    best = np.full(len(rows) * (len(rows) - 1) // 2, np.inf)
    for c0 in range(0, ts.size, 200):
        block = show.positions(ts[c0:c0 + 200], rows)
        for k in range(block.shape[1]):
            np.minimum(best, pdist(block[:, k]) - need, out=best)
    iu, ju = np.triu_indices(len(rows), 1)  # pdist's order
    close = best <= pad_m
    return {(int(a), int(b)): float(m) for a, b, m in zip(iu[close], ju[close], best[close], strict=True)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--vehicles", type=int, default=10_000)
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--rate", type=float, default=10.0, help="samples per second")
    ap.add_argument("--subset", type=int, default=1000, help="vehicles checked against every pair (0: none)")
    ap.add_argument("--chunk", type=int, default=400, help="samples generated at once")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    show = Show(args.vehicles, args.minutes, args.seed)
    ts = np.arange(int(round(args.minutes * 60 * args.rate)) + 1) / args.rate
    half = np.full(args.vehicles, RADIUS_M + 0.5 * MARGIN_M)
    print(f"show: {args.vehicles} vehicles, {args.minutes:g} min at {args.rate:g} Hz ({ts.size} samples, "
          f"{args.vehicles * ts.size * 3 * 8 / 1e9:.2f} GB as float64 if held at once); separation 0.8 m")
    sys.stdout.flush()
    tracemalloc.start()
    t0, c0 = time.perf_counter(), time.process_time()
    GENERATION_S[0] = 0.0
    found = sampled_pairs(chunks(show, ts, args.chunk), half)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    gen = GENERATION_S[0]
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"broad phase + exact check: {wall - gen:.1f} s wall (+ {gen:.1f} s generating the positions, chunks "
          f"of {args.chunk} samples; {cpu:.1f} s CPU for both, load average {os.getloadavg()[0]:.1f}), "
          f"traced peak {peak / 1e6:.0f} MB, max RSS {rss:.0f} MB; {found.candidates:,} (pair, window) candidates; "
          f"{found.i.size:,} pairs within 0.8 + {PAD_M} m, {int(np.sum(found.margin_m < 0)):,} closer than 0.8 m, "
          f"smallest margin {found.margin_m.min() if found.i.size else math.inf:.3f} m")
    sys.stdout.flush()
    if args.subset:
        rows = np.arange(min(args.subset, args.vehicles))
        t0 = time.perf_counter()
        GENERATION_S[0] = 0.0
        sub = sampled_pairs(chunks(show, ts, args.chunk, rows), half[rows])
        t_sub = time.perf_counter() - t0 - GENERATION_S[0]
        t0, c0 = time.perf_counter(), time.process_time()
        exact = exact_pairwise(show, ts, rows, PAD_M)
        t_exact, c_exact = time.perf_counter() - t0, time.process_time() - c0
        got = {(int(a), int(b)): float(m) for a, b, m in zip(sub.i, sub.j, sub.margin_m, strict=True)}
        same = got.keys() == exact.keys() and all(abs(got[k] - exact[k]) < 1e-9 for k in exact)
        print(f"subset of {rows.size}: broad phase {t_sub:.1f} s, exact pairwise {t_exact:.1f} s "
              f"({c_exact:.1f} s CPU); "
              f"{len(exact):,} pairs within 0.8 + {PAD_M} m, {sum(m < 0 for m in exact.values()):,} conflicts; "
              f"results {'EQUAL' if same else 'DIFFER'}")
        if not same:
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
