"""Plan a whole fleet: one certified plan per vehicle, deconflicted in waves, the fleet certified as a whole.

Deconfliction (plan, then repair by priority, in waves):
1. Wave 0 plans every vehicle on its own, all in parallel. A vehicle's plan depends only on the mission, its
   seed (mission seed, vehicle index, wave, attempt) and the plans it must avoid, and every task of a wave
   is given its inputs before the wave starts: so the plans do not depend on the executor (this process,
   local processes, a Dask cluster), the number of workers or the order in which tasks finish.
2. Each plan is certified where it is computed, by the site's checks (exact FCL clearance, geofence) as well
   as every limit; a plan the surrogate passed but the certificate refuses is replanned with a larger clearance
   margin, then reported infeasible (:func:`uavplan.fleet.task.plan_vehicle`).
3. Separation between every pair of vehicles is checked on their time-aligned trajectories (both start at
   t = 0 and hover at their goals after t_f). Of each conflicting pair, the lower-ranked vehicle (priority,
   then file order) is replanned in the next wave, with the higher-ranked vehicles' plans of the previous
   wave as moving obstacles. The vehicles of one wave plan in parallel, and a conflict among them (two
   vehicles replanned in the same wave) is found by the next wave's check and repaired there. Waves repeat
   up to ``max_rounds``; if conflicts remain, a last pass replans the remaining vehicles in rank order against
   every higher-ranked plan within reach (prioritised planning; repeated, up to LAST_PASSES, while the conflicts
   fall: a replanned vehicle may meet a lower-ranked one it did not avoid), in waves of vehicles out of each other's
   reach (:meth:`Deconfliction.independent_waves`): each wave's inputs are fixed before it starts, so the
   plans stay the same whatever the executor or worker count, and the pass takes as many waves as the longest
   chain of vehicles within reach of each other, not one per vehicle.
4. The fleet is certified as a whole at the end: FCL separation over every pair and instant. A fleet is
   reported successful only if that certificate holds, whatever the waves did; otherwise the remaining
   conflicts are named.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from uavplan import digest
from uavplan.trajectory import Trajectory

from .executors import ExecutionReport, Executor, InlineExecutor, ProcessExecutor
from .progress import phase_event
from .separation import Plan, SeparationReport, separation
from .site import Site
from .task import Avoid, VehiclePlan, VehicleTask, init_worker, plan_vehicle

Progress = Callable[[str, str], None]
"""(vehicle id, event text)."""
CORRIDOR_M = 5.0  # how far a replan may stray from its previous swept box before others count as in reach
REACH_WINDOW_S = 5.0  # time windows of the reach test between a replanned vehicle and the plans it avoids
REACH_SLACK_S = 5.0  # least time a replan may shift its passage by (else a quarter of its t_f)
WINDOW_SAMPLES = 16  # samples per reach window: at 2 m/s, 0.6 m apart


@dataclass
class FleetResult:
    """Every vehicle's plan, the fleet's separation certificate and how deconfliction got there."""

    site: str
    plans: dict[str, VehiclePlan]
    separation: SeparationReport
    conflicts_resolved: int
    rounds: int
    timings_s: dict[str, float]
    messages: list[str]
    execution: ExecutionReport | None = None  # where the plans ran; worker losses and re-runs

    @property
    def min_separation_m(self) -> float:
        """Smallest centre distance minus the required separation, over all pairs and times (m)."""
        return self.separation.min_margin_m

    @property
    def closest_pair(self) -> tuple[str, str] | None:
        return self.separation.closest

    @property
    def success(self) -> bool:
        return all(p.certified for p in self.plans.values()) and self.min_separation_m >= 0.0

    def digest(self) -> str:
        """sha256 (hex) of every plan bit for bit (:mod:`uavplan.digest`: trajectory and objectives, by vehicle
        id) and of how it was found and certified (round, attempts, the certificate's verdicts), and of the
        fleet's separation and messages: two runs with one digest planned the same."""
        h = hashlib.sha256()
        for vid in sorted(self.plans):
            p = self.plans[vid]
            digest.update(h, vid, p.trajectory, p.objectives if p.trajectory is not None else None)
            checks = [] if p.certificate is None else [c.to_dict() for c in p.certificate.checks]
            h.update(json.dumps([p.round, p.attempts, p.certified, checks], sort_keys=True, default=repr).encode())
        h.update(json.dumps([self.messages, repr(self.min_separation_m), self.rounds]).encode())
        return h.hexdigest()


LAST_PASSES = 3
"""Last passes at most (prioritised planning of what still conflicts), each only while the conflicts fall."""


class Deconfliction:
    """One fleet's planning run: waves of vehicle plans on ``executor`` until the fleet is separated."""

    def __init__(self, site: Site, tasks: Sequence[VehicleTask], *, separation_margin_m: float, max_rounds: int,
                 executor: Executor, progress: Progress | None = None) -> None:
        self.site, self.tasks, self.executor, self.progress = site, list(tasks), executor, progress
        self.margin_m, self.max_rounds = separation_margin_m, max_rounds
        ranked = sorted(self.tasks, key=lambda s: (-s.priority, s.index))
        self.rank = {s.id: r for r, s in enumerate(ranked)}
        self.by_id = {s.id: s for s in self.tasks}
        self.radius = {s.id: s.problem.safety_radius_m for s in self.tasks}
        self.plans: dict[str, VehiclePlan] = {}
        self._boxes: dict[str, tuple[Trajectory, np.ndarray, np.ndarray]] = {}

    # ---- waves ----------------------------------------------------------------------------------------------
    def wave(self, batch: Sequence[tuple[VehicleTask, list[Avoid]]], round_: int) -> None:
        """Plan ``batch`` (task, plans it must avoid) in parallel; every input is fixed before it starts."""
        for task, _ in batch:
            self._note(task.id, f"planning (round {round_})")
        items = [(task.detached(self.site), avoid, round_) for task, avoid in batch]
        ids = [task.id for task, _ in batch]
        outs = self.executor.map(plan_vehicle, items, ids, context=f"round {round_}",
                                 on_done=lambda k: self._note(ids[k], "planned"))
        self.executor.report.batches[-1]["task_s"] = [p.plan_time_s for p in outs]  # compute time in each task
        for plan in outs:
            self.plans[plan.vehicle_id] = plan
            self._note(plan.vehicle_id, "certified" if plan.certified else f"failed: {plan.message}")

    def _note(self, vehicle_id: str, event: str) -> None:
        if self.progress:
            self.progress(vehicle_id, event)

    def fleet(self) -> list[Plan]:
        """(id, trajectory, safety radius) of every vehicle that has a trajectory, in file order."""
        out = []
        for s in self.tasks:
            traj = self.plans[s.id].trajectory
            if traj is not None:
                out.append((s.id, traj, self.radius[s.id]))
        return out

    def separation_of(self, a: str, b: str) -> float:
        """Centre distance vehicles ``a`` and ``b`` must keep (m)."""
        return self.radius[a] + self.radius[b] + self.margin_m

    # ---- the reach test: whom a replanned vehicle must avoid --------------------------------------------------
    def windows(self, vid: str, n_win: int) -> tuple[np.ndarray, np.ndarray]:
        """(n_win, 3) lower and upper corners of the space vehicle ``vid`` sweeps in each REACH_WINDOW_S of
        time (hovering at its goal after t_f); cached per plan."""
        traj = self.plans[vid].trajectory
        if traj is None:
            raise ValueError(f"vehicle {vid!r} has no plan")
        hit = self._boxes.get(vid)
        if hit is None or hit[0] is not traj or hit[1].shape[0] < n_win:
            per = WINDOW_SAMPLES
            t = np.linspace(0.0, n_win * REACH_WINDOW_S, n_win * per + 1)
            p = traj.positions(t)
            blocks = np.stack([p[k * per:(k + 1) * per + 1] for k in range(n_win)])  # (n_win, per + 1, 3)
            hit = (traj, blocks.min(axis=1), blocks.max(axis=1))
            self._boxes[vid] = hit
        return hit[1][:n_win], hit[2][:n_win]

    def near(self, vid: str, others: Sequence[str]) -> np.ndarray:
        """For each of ``others`` (which have plans), whether it comes within reach of ``vid``'s current plan at
        about the same time. Time is cut into REACH_WINDOW_S windows; the other vehicle counts if in some
        window its swept box comes within separation + CORRIDOR_M of this vehicle's box over that window and
        max(REACH_SLACK_S, 0.25 t_f) either side (a replan may stray in space and time). Vectorised over
        ``others`` and the windows."""
        mine = self.plans[vid].trajectory
        if mine is None or not others:
            return np.ones(len(others), bool)
        trajs = [t for o in others if (t := self.plans[o].trajectory) is not None]
        horizon = max([mine.t_f] + [t.t_f for t in trajs])
        slack = max(REACH_SLACK_S, 0.25 * mine.t_f)
        k = int(math.ceil(slack / REACH_WINDOW_S))
        n_win = int(math.ceil((horizon + slack) / REACH_WINDOW_S)) + 1
        lo, hi = self.windows(vid, n_win)
        pad_lo = np.concatenate([np.repeat(lo[:1], k, 0), lo, np.repeat(lo[-1:], k, 0)])
        pad_hi = np.concatenate([np.repeat(hi[:1], k, 0), hi, np.repeat(hi[-1:], k, 0)])
        grown_lo = np.min(np.stack([pad_lo[i:i + n_win] for i in range(2 * k + 1)]), axis=0)
        grown_hi = np.max(np.stack([pad_hi[i:i + n_win] for i in range(2 * k + 1)]), axis=0)
        olo, ohi = zip(*(self.windows(o, n_win) for o in others), strict=True)
        olo_a, ohi_a = np.stack(olo), np.stack(ohi)  # (n_others, n_win, 3)
        sep = np.array([self.separation_of(vid, o) for o in others])
        reach = (sep + CORRIDOR_M)[:, None, None]
        apart = (olo_a > grown_hi[None] + reach) | (grown_lo[None] > ohi_a + reach)  # per axis
        out: np.ndarray = ~np.all(np.any(apart, axis=-1), axis=-1)  # some window where no axis separates them
        return out

    def avoid(self, vid: str) -> list[Avoid]:
        """Higher-ranked plans this vehicle must avoid: those that come within reach of its current plan at
        about the same time (:meth:`near`). A replan that strays further is caught by the next round's check,
        and the fleet is certified as a whole at the end."""
        others = [o for o in sorted(self.rank, key=self.rank.__getitem__)
                  if self.rank[o] < self.rank[vid] and self.plans[o].trajectory is not None]
        near = self.near(vid, others)
        return [(o, t, self.separation_of(vid, o)) for o, n in zip(others, near, strict=True) if n
                and (t := self.plans[o].trajectory) is not None]

    def independent_waves(self, losers: Sequence[str]) -> list[list[str]]:
        """The last pass's vehicles in waves of independent ones: in rank order, a vehicle goes one wave after
        the latest higher-ranked vehicle of the pass within its reach (:meth:`near`, either way), so that every
        vehicle plans after the higher-ranked ones it may meet (prioritised planning) and no two vehicles of a
        wave are within reach of each other (an independent set of the reach graph). Depends only on the
        current plans: the waves are the same whatever the executor."""
        ranked = sorted(losers, key=self.rank.__getitem__)
        wave_of: dict[str, int] = {}
        for n, v in enumerate(ranked):
            higher = [u for u in ranked[:n] if self.plans[u].trajectory is not None]
            if self.plans[v].trajectory is None:
                wave_of[v] = max((wave_of[u] for u in ranked[:n]), default=-1) + 1  # unknown reach: after all
                continue
            near = self.near(v, higher) if higher else np.zeros(0, bool)
            back = np.array([bool(self.near(u, [v])[0]) for u in higher], bool) if higher else near
            hits = [wave_of[u] for u, a, b in zip(higher, near, back, strict=True) if a or b]
            hits += [wave_of[u] for u in ranked[:n] if self.plans[u].trajectory is None]
            wave_of[v] = max(hits, default=-1) + 1
        waves: list[list[str]] = [[] for _ in range(max(wave_of.values(), default=-1) + 1)]
        for v in ranked:
            waves[wave_of[v]].append(v)
        return waves

    # ---- the run ----------------------------------------------------------------------------------------------
    def run(self, site_name: str, t_start: float | None = None) -> FleetResult:
        """Plan, repair and certify; ``t_start`` (perf_counter) is when the run began (default: now)."""
        t_start = time.perf_counter() if t_start is None else t_start
        messages: list[str] = []
        timings = {"surrogate_build": self.site.surrogate_build_s, "planning": 0.0, "deconfliction": 0.0,
                   "certification": 0.0}
        res = self.site.resolution
        t0 = time.perf_counter()
        self._note(*phase_event("planning", len(self.tasks)))
        self.wave([(s, []) for s in self.tasks], 0)
        timings["planning"] += time.perf_counter() - t0
        resolved, rounds = 0, 0
        t0 = time.perf_counter()
        left = math.inf  # conflicts before the latest last pass
        for round_ in range(1, self.max_rounds + 1 + LAST_PASSES):
            current = self.fleet()
            conflicts = separation(current, self.margin_m, res, with_fcl=False).conflicts
            if not conflicts:
                break
            if round_ > self.max_rounds:  # a last pass replans a higher-ranked vehicle, which may then meet a
                if len(conflicts) >= left:  # lower-ranked one it did not avoid: another pass while they fall
                    break
                left = len(conflicts)
            rounds = round_
            losers = sorted({max(current[c.i][0], current[c.j][0], key=self.rank.__getitem__) for c in conflicts},
                            key=self.rank.__getitem__)
            for c in conflicts:
                messages.append(f"round {round_}: {current[c.i][0]} and {current[c.j][0]} come "
                                f"{-c.shortfall_m:.2f} m too close")
            self._note(*phase_event(f"deconfliction round {round_}", len(losers)))
            if round_ <= self.max_rounds:
                self.wave([(self.by_id[v], self.avoid(v)) for v in losers], round_)
            else:  # last resort: prioritised planning of what still conflicts, in waves of independent vehicles
                for group in self.independent_waves(losers):
                    self.wave([(self.by_id[v], self.avoid(v)) for v in group], round_)
            resolved += len(conflicts)
        timings["deconfliction"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        self._note(*phase_event("separation certificate", 0))
        final = self.fleet()
        report = separation(final, self.margin_m, res)
        timings["certification"] = time.perf_counter() - t0 + sum(
            p.timings_s.get("selection_certification", 0.0) for p in self.plans.values())
        if report.conflicts:
            resolved -= len(report.conflicts)
            for c in report.conflicts:
                messages.append(f"unresolved: {final[c.i][0]} and {final[c.j][0]} come {-c.shortfall_m:.2f} m "
                                f"too close")
        timings["total"] = time.perf_counter() - t_start + self.site.surrogate_build_s
        return FleetResult(site=site_name, plans=self.plans, separation=report, conflicts_resolved=max(resolved, 0),
                           rounds=rounds, timings_s=timings, messages=messages, execution=self.executor.report)


def plan_fleet(site: Site, tasks: Sequence[VehicleTask], *, separation_margin_m: float, max_rounds: int,
               workers: int = 1, progress: Progress | None = None, site_name: str = "site",
               executor: Executor | None = None) -> FleetResult:
    """Plan, deconflict (in waves, see the module docstring) and certify a fleet.

    Parameters
    ----------
    site : the shared world and its checks, built once (:func:`uavplan.fleet.site.build_site`).
    tasks : one per vehicle; their problems travel to workers without the site.
    separation_margin_m : required gap (m) between safety spheres.
    max_rounds : parallel repair waves before the sequential last pass.
    workers : local processes when no ``executor`` is given (1: this process).
    executor : where to run the vehicle plans (kept open: the caller closes it); default from ``workers``.
    """
    t_start = time.perf_counter()
    own = executor is None
    ex: Executor = executor if executor is not None else (
        InlineExecutor() if workers <= 1 else ProcessExecutor(workers, init_worker))
    ex.start(site)
    try:
        return Deconfliction(site, tasks, separation_margin_m=separation_margin_m, max_rounds=max_rounds,
                             executor=ex, progress=progress).run(site_name, t_start)
    finally:
        if own:
            ex.close()
