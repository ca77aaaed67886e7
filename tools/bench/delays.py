"""``python -m tools.bench delays``: departure delays against replanning, on the fleet benchmark's generated site.

A measured prototype of another deconfliction (issue 21): the fleet's first wave is planned as ``plan_fleet``
plans it (every vehicle on its own, in parallel); then, instead of replanning the lower-ranked vehicle of each
conflicting pair, each vehicle in rank order takes the shortest departure delay (a hover at its start, on a grid
of ``--step`` s up to ``--max-delay`` s) that keeps its separation from every higher-ranked vehicle as already
delayed. Vehicles no delay separates would be replanned as today. The delayed fleet is then checked by the
fleet's own separation certificate (:func:`uavplan.fleet.separation.separation`, on its grid), independently of
the search's own grid.

Not in the product: a delay is not yet carried by the plans, their certificates (a hover costs energy), the
exports or the as-flown search (which already has NAV_DELAY holds at the start for mission files).
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavplan.fleet.deconflict import Deconfliction
from uavplan.fleet.executors import InlineExecutor, ProcessExecutor
from uavplan.fleet.separation import Plan, box_pairs, separation
from uavplan.fleet.site import build_site
from uavplan.fleet.task import init_worker
from uavplan.trajectory import Trajectory

from .fleet import generate_site, generate_vehicles

MARGIN_M = 0.5  # the fleet benchmark's separation margin
MESHES, TRIANGLES, PITCH_M = 20, 5000, 0.15  # the fleet benchmark's site (python -m tools.bench fleet)
SEARCH_DT_S = 0.1  # the search's time grid when none is given, s
COARSE_DT_S = 0.1  # the first, coarse check of each delay, s (exact where it is not conclusive)


@dataclass(frozen=True)
class Delayed:
    """A trajectory flown ``delay_s`` later: hovering at its start until then (the interface the separation
    certificate reads: t_f, positions, derivatives)."""

    traj: Trajectory
    delay_s: float

    @property
    def t_f(self) -> float:
        return self.traj.t_f + self.delay_s

    def positions(self, t: ArrayLike) -> NDArray[np.float64]:
        out: NDArray[np.float64] = self.traj.positions(np.asarray(t, float) - self.delay_s)
        return out

    def derivatives(self, t: ArrayLike) -> NDArray[np.float64]:
        out: NDArray[np.float64] = self.traj.derivatives(np.asarray(t, float) - self.delay_s)
        return out


@dataclass(frozen=True)
class DelayResult:
    delays_s: NDArray[np.float64]  # per vehicle, in fleet order
    unresolved: list[str]  # vehicles no delay up to the largest separates (they would be replanned)
    search_s: float


def find_delays(fleet: list[Plan], rank: dict[str, int], margin_m: float, max_delay_s: float, step_s: float,
                dt_s: float = SEARCH_DT_S) -> DelayResult:
    """Each vehicle's shortest departure delay (module docstring), in rank order against the higher-ranked ones
    as delayed; the candidates of a vehicle are the higher-ranked ones whose whole-flight boxes come within
    their separation of its own (a delay does not move the path), all checked at once for each delay, shortest
    first: every COARSE_DT_S, then every sample for the pairs whose gap could dip below their separation between
    two coarse samples (at their speeds). Sampled every ``dt_s`` from t = 0, delays rounded to whole samples:
    on the separation certificate's own grid the search sees exactly the samples the certificate checks."""
    t0 = time.perf_counter()
    n = len(fleet)
    grid = np.arange(int(math.ceil((max(t.t_f for _, t, _ in fleet) + max_delay_s) / dt_s)) + 2) * dt_s
    pos = np.stack([t.positions(grid) for _, t, _ in fleet])  # (n, samples, 3), held at the ends
    radius = np.array([r for _, _, r in fleet])
    reach = radius.max() * 2 + margin_m
    lo, hi = pos.min(axis=1) - reach / 2, pos.max(axis=1) + reach / 2
    pi, pj = box_pairs(lo, hi)
    near: list[list[int]] = [[] for _ in range(n)]
    for a, b in zip(pi.tolist(), pj.tolist(), strict=True):
        near[a].append(b)
        near[b].append(a)
    steps = np.unique(np.round(np.arange(0.0, max_delay_s + 1e-9, step_s) / dt_s).astype(int))
    index = np.arange(grid.size)
    stride = max(1, round(COARSE_DT_S / dt_s))  # the coarse check: every stride-th sample of the fine grid
    speed = np.linalg.norm(np.diff(pos, axis=1), axis=-1).max(axis=1) / dt_s  # per vehicle, m/s (sampled)
    order = sorted(range(n), key=lambda k: rank[fleet[k][0]])
    placed = np.zeros(n, bool)
    shift = np.zeros(n, int)  # chosen delay of each placed vehicle, in search samples
    unresolved: list[str] = []

    def theirs(o: NDArray[np.intp], at: NDArray[np.intp]) -> NDArray[np.float64]:
        out: NDArray[np.float64] = pos[o[:, None], np.clip(at[None] - shift[o][:, None], 0, None)]
        return out

    for v in order:  # prioritised: each vehicle against the higher-ranked ones, as they were delayed
        others = [u for u in near[v] if placed[u]]
        if others:
            o = np.array(others)
            coarse = index[::stride]
            them = theirs(o, coarse)  # (m, coarse samples, 3)
            need = radius[o] + radius[v] + margin_m
            pad = (speed[o] + speed[v]) * stride * dt_s / 2  # how far a gap can dip between coarse samples
            for k in steps:  # the shortest delay first: most vehicles need none or a few seconds
                gap = np.linalg.norm(them - pos[v][np.clip(coarse - k, 0, None)][None], axis=-1).min(axis=1) - need
                if np.any(gap < 0):
                    continue  # too close at a sample of the certificate's grid
                close = o[gap < pad]  # the gap may dip below between coarse samples: every fine sample
                if close.size:
                    fine = np.linalg.norm(theirs(close, index) - pos[v][np.clip(index - k, 0, None)][None], axis=-1)
                    if np.any(fine.min(axis=1) < radius[close] + radius[v] + margin_m):
                        continue
                shift[v] = k
                break
            else:
                unresolved.append(fleet[v][0])
        placed[v] = True
    return DelayResult(shift * dt_s, unresolved, time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=300)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-delay", type=float, default=30.0, help="largest departure delay, s")
    ap.add_argument("--step", type=float, default=1.0, help="delay grid, s")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    world = generate_site(args.seed, MESHES, TRIANGLES, PITCH_M, args.workers)
    site = build_site(world)
    tasks = generate_vehicles(args.seed, args.vehicles, site)
    ex = InlineExecutor() if args.workers <= 1 else ProcessExecutor(args.workers, init_worker)
    ex.start(site)
    try:
        d = Deconfliction(site, tasks, separation_margin_m=MARGIN_M, max_rounds=3, executor=ex)
        t0 = time.perf_counter()
        d.wave([(s, []) for s in tasks], 0)
        plan_s = time.perf_counter() - t0
    finally:
        ex.close()
    fleet = d.fleet()
    t0 = time.perf_counter()
    first = separation(fleet, MARGIN_M, site.resolution, with_fcl=False)
    check_s = time.perf_counter() - t0
    losers = {max(fleet[c.i][0], fleet[c.j][0], key=d.rank.__getitem__) for c in first.conflicts}
    vmax = max(float(np.max(np.linalg.norm(t.derivatives(np.linspace(0, t.t_f, 400))[1, :, :3], axis=-1)))
               for _, t, _ in fleet)  # the certificate's own grid (fleet/separation.py, separation)
    dt = site.resolution.separation_dt_s(min(r for _, _, r in fleet), vmax)
    got = find_delays(fleet, d.rank, MARGIN_M, args.max_delay, args.step, dt)
    delayed: list[Plan] = [(vid, Delayed(t, float(s)), r)  # type: ignore[misc]
                           for (vid, t, r), s in zip(fleet, got.delays_s, strict=True)]
    final = separation(delayed, MARGIN_M, site.resolution, with_fcl=False)
    unres = set(got.unresolved)
    own = [c for c in final.conflicts if delayed[c.i][0] not in unres and delayed[c.j][0] not in unres]
    moved = got.delays_s[got.delays_s > 0]
    med, top = (float(np.median(moved)), float(moved.max())) if moved.size else (0.0, 0.0)
    print(f"{args.vehicles} vehicles, wave 0 planned in {plan_s:.1f} s wall ({args.workers} workers); "
          f"separation check {check_s:.1f} s")
    print(f"wave 0: {len(first.conflicts)} conflicting pairs, {len(losers)} vehicles to repair")
    print(f"search grid {dt:.3f} s (the certificate's)")
    print(f"delays (<= {args.max_delay:g} s, step {args.step:g} s): {moved.size} vehicles delayed, median "
          f"{med:.1f} s, max {top:.1f} s; "
          f"{len(got.unresolved)} not separable by a delay (would be replanned); search {got.search_s:.1f} s")
    print(f"separation certificate of the delayed fleet: {len(final.conflicts)} conflicting pairs "
          f"({len(own)} between vehicles the delays separated), min margin "
          f"{final.min_margin_m:.3f} m; t_f grows by {float(np.mean(got.delays_s)):.2f} s on average")
    return 0 if math.isfinite(final.min_margin_m) else 1
