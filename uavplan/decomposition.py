"""The seed paper's worst-case decomposition (eq. 19-21) of the five objectives into scalar subproblems."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import Interval, check_params
from .errors import ParameterError

Array = NDArray[np.float64]


@dataclass(frozen=True)
class WorstCaseDecomposition:
    """g(x | lambda, o*) = alpha max_i lambda_i |f_i - o*_i| + (1 - alpha) sum_i lambda_i |f_i - o*_i|^2.

    Applied to normalised objectives (f - o*) / (nadir - o*), so every term is commensurate.
    """

    alpha: float = 0.5

    def __post_init__(self) -> None:
        check_params("WorstCaseDecomposition", {"alpha": self.alpha}, {"alpha": Interval(float, 0.0, 1.0)})

    def __call__(self, f: ArrayLike, weights: ArrayLike, ideal: ArrayLike | None = None) -> Array:
        """f (..., n) objectives (already normalised unless ideal given), weights broadcastable to f."""
        dev = np.abs(np.asarray(f, float) - (0.0 if ideal is None else np.asarray(ideal, float)))
        lam = np.asarray(weights, float)
        return self.alpha * np.max(lam * dev, axis=-1) + (1.0 - self.alpha) * np.sum(lam * dev**2, axis=-1)


def das_dennis(n_obj: int, divisions: int) -> Array:
    """All weight vectors on the simplex with coordinates k / divisions (Das & Dennis 1998)."""
    pts = [c for c in itertools.product(range(divisions + 1), repeat=n_obj) if sum(c) == divisions]
    return np.asarray(pts, float) / divisions


def subproblem_weights(n_subproblems: int, preference: ArrayLike, *, corner_share: float = 0.96) -> Array:
    """m-bar weight vectors spread over the simplex (m-bar, n_obj); row 0 is ``preference`` itself.

    Then one near-corner vector per objective (``corner_share`` on it, the rest spread evenly), the centroid,
    and lattice points chosen farthest-first from those already taken, until there are m-bar rows.
    """
    check_params("subproblem_weights", {"n_subproblems": n_subproblems},
                 {"n_subproblems": Interval(int, 1, 1000)})
    pref = np.asarray(preference, float)
    if pref.ndim != 1 or pref.size == 0 or not np.all(np.isfinite(pref)) or np.any(pref < 0) or pref.sum() <= 0:
        raise ParameterError(f"subproblem_weights: preference must be non-negative numbers with a positive sum, "
                             f"got {np.asarray(preference).tolist()}")
    n = pref.size
    pref = pref / pref.sum()
    if n == 1:  # one objective: every subproblem is the same scalar problem
        return np.ones((n_subproblems, 1))
    corners = np.full((n, n), (1.0 - corner_share) / (n - 1))
    np.fill_diagonal(corners, corner_share)
    candidates = [corners, np.full((1, n), 1.0 / n)]
    div = 2
    while das_dennis(n, div).shape[0] < n_subproblems + n + 1:
        div += 1
    lattice = das_dennis(n, div)
    lattice = 0.9 * lattice + 0.1 / n  # keep every lambda_i > 0 so that g respects Pareto dominance strictly
    chosen = [pref]
    pool = np.vstack(candidates + [lattice])
    fixed = np.vstack(candidates).shape[0]
    for i in range(fixed):
        if len(chosen) >= n_subproblems:
            break
        if np.min(np.linalg.norm(np.asarray(chosen) - pool[i], axis=1)) > 1e-9:
            chosen.append(pool[i])
    rest = pool[fixed:]
    while len(chosen) < n_subproblems:
        dist = np.min(np.linalg.norm(rest[:, None, :] - np.asarray(chosen)[None], axis=-1), axis=1)
        chosen.append(rest[int(np.argmax(dist))])
    return np.asarray(chosen[:n_subproblems])


class Normaliser:
    """Ideal point o* (best seen per objective) and a nadir estimate (worst over the current subproblem
    bests), both updated as the swarm runs."""

    def __init__(self, n_obj: int) -> None:
        self.ideal = np.full(n_obj, np.inf)
        self.nadir = np.full(n_obj, -np.inf)

    def observe(self, f: Array) -> None:
        self.ideal = np.minimum(self.ideal, f.min(axis=0))

    def set_nadir(self, f: Array) -> None:
        self.nadir = f.max(axis=0)

    def __call__(self, f: Array) -> Array:
        span = self.nadir - self.ideal
        tiny = 1e-9 * np.maximum(np.abs(self.ideal), 1e-3)
        ok = np.isfinite(span) & (span > tiny)
        span = np.where(ok, span, np.where(np.isfinite(self.ideal), np.maximum(np.abs(self.ideal), 1e-12), 1.0))
        return (f - np.where(np.isfinite(self.ideal), self.ideal, 0.0)) / span
