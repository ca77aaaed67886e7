"""External non-dominated archive of feasible candidates, bounded by crowding distance (Coello et al. 2004)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


EQUAL_RTOL = 1e-12
"""Objectives this close (relative) count as equal: the same trajectory evaluated in two batches of different
size may differ in the last bits (different matrix-product blocking), and must not enter the front twice."""


def nondominated_mask(f: Array) -> Mask:
    """(n,) True where row i of ``f`` (n, k) (minimisation) is dominated by no other row and is the first of its
    duplicates (equal within EQUAL_RTOL)."""
    f = np.asarray(f, float)
    tol = EQUAL_RTOL * np.abs(f)[None, :, :]
    le = np.all(f[:, None, :] <= f[None, :, :] + tol, axis=-1)  # le[i, j]: i is no worse than j everywhere
    eq = le & le.T
    dominated = np.any(le & ~eq, axis=0)  # some i no worse everywhere and not equal: i dominates j
    duplicate = np.any(np.triu(eq, 1), axis=0)
    return ~(dominated | duplicate)


def crowding_distance(f: Array) -> Array:
    """(n,) NSGA-II crowding distance of the rows of ``f`` (n, k), each objective scaled to [0, 1] over the rows;
    inf at each objective's extremes (so with at least 2k rows kept, the extremes survive pruning)."""
    f = np.asarray(f, float)
    n, k = f.shape
    if n <= 2:
        return np.full(n, np.inf)
    span = f.max(axis=0) - f.min(axis=0)
    span = np.where(span > 0, span, 1.0)
    order = np.argsort(f, axis=0, kind="stable")  # (n, k)
    fs = np.take_along_axis(f, order, axis=0) / span
    gap = np.empty((n, k))
    gap[1:-1] = fs[2:] - fs[:-2]
    gap[[0, -1]] = np.inf
    d = np.zeros(n)
    for j in range(k):  # k = 5 objectives: a short loop over columns, vectorised over members
        d[order[:, j]] += gap[:, j]
    return d


class NondominatedArchive:
    """Mutually non-dominated feasible candidates (decision vectors and objectives), at most ``capacity``.

    ``update(x, f)`` merges candidates (already feasible); when the merged front exceeds ``capacity``, the members
    with the smallest crowding distance in objective space normalised over the front are dropped in one pass.
    """

    def __init__(self, capacity: int, n_dim: int, n_obj: int) -> None:
        self.capacity = capacity
        self.x: Array = np.empty((0, n_dim))
        self.f: Array = np.empty((0, n_obj))

    def __len__(self) -> int:
        return int(self.f.shape[0])

    def update(self, x: Array, f: Array) -> None:
        """Offer candidates x (B, n) with objectives f (B, k); all must be feasible."""
        if f.shape[0] == 0:
            return
        if len(self):  # cheap rejection first: candidates no better than some member anywhere
            covered = np.any(np.all(self.f[:, None, :] <= f[None, :, :], axis=-1), axis=0)
            if np.all(covered):
                return
            x, f = x[~covered], f[~covered]
        xs, fs = np.vstack((self.x, x)), np.vstack((self.f, f))
        keep = nondominated_mask(fs)
        xs, fs = xs[keep], fs[keep]
        if fs.shape[0] > self.capacity:
            best = np.argsort(-crowding_distance(fs), kind="stable")[: self.capacity]
            best.sort()
            xs, fs = xs[best], fs[best]
        self.x, self.f = xs, fs
