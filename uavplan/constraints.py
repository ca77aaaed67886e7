"""The built-in constraints of a mission, one entry each: obstacles, speed, rotor torque, flight volume, the ends
(rest at start and goal), separation from other vehicles' plans, the energy budget and the geofence.

Every list that concerns constraints follows from :data:`BUILTIN` and a problem's own
:attr:`uavplan.problem.MissionProblem.constraints`: the swarm's penalty columns and their omega weights
(:func:`columns_of`), the certificate's checks, a solution's violation report and the diagnosis of an infeasible
mission. The penalties are the paper's mean violations (eq. 10-17, the intended penetration form of eq. 11),
tightened by the evaluator's clearance and limit margins so that the dense check between samples passes.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import kernels
from .angles import wrap_angle
from .checks import CLEARANCE, GEOFENCE, CheckResult, WorldClearance, WorldGeofence
from .problem import Constraint, DenseTrace, Infeasibility, MissionProblem, SwarmSamples

Array = NDArray[np.float64]
MOVER_DT_S = 0.02
"""Tabulation step of other vehicles' plans in the swarm's separation penalty, s."""
MOVER_CHUNK = 16
"""Moving obstacles measured at once by the separation penalty (bounded temporaries)."""
MOVER_WINDOW = 100
"""Tabulation samples per window of the separation penalty's broad phase (2 s: on a 300-vehicle replan finer
windows cost more box tests than they save distances)."""
MOVER_CHORD_PAD_M = 0.1
"""How far a mover's path may stray between two samples of its tabulation (m), in the certificate's bounds:
|a| dt^2 / 8 is 1e-3 m at 20 m/s^2 for MOVER_DT_S; the pad holds for |a| up to 2000 m/s^2."""


def _samples_of(why: Infeasibility, n: int = 2001) -> Array:
    traj = why.trajectory
    return traj.positions(np.linspace(0.0, traj.t_f, n))


FADE_M = 1.0
"""Over this distance (m) from the start, the via points and the goal, the swarm's extra clearance fades to none:
a start or goal the safety sphere just clears stays reachable whatever margin a retry asks for."""


class Obstacles(Constraint):
    """The safety sphere clear of every static obstacle: penetration max(0, r_s + m - d) / (R_obs + r_s) per
    sample (eq. 11, intended form), plus the larger clearance a candidate needs whose samples lie further apart
    than the sampling rule assumed. The extra clearance m fades linearly to 0 within FADE_M of the start, the via
    points and the goal (the route must reach them; the certificate holds the safety radius everywhere). Checked
    by the problem's clearance backend (FCL on a fleet's site)."""

    name = CLEARANCE
    columns = ("obstacle",)
    docs = ("Obstacle penetration.",)

    def prepare(self, problem: MissionProblem, clearance_margin_m: float, limit_margin: float) -> Any:
        r, m = problem.safety_radius_m, clearance_margin_m
        # samples closer than this keep the chord between two of them clear (see planner.swarm_sampling)
        boxes: dict[float, Array] = {}  # penetration boxes by the clearance asked, computed once each
        # the obstacles that can measure in a compiled kernel (an obstacle of one's own may not take the keyword)
        compiled = [inspect.signature(o.penetration_xyz).parameters.get("compiled") is not None
                    for o in problem.world.obstacles]
        return problem.world.scales_m + r, 2.0 * np.sqrt(2.0 * r * m + m * m), boxes, compiled

    def penalty(self, s: SwarmSamples, prepared: Any) -> Array:
        prob, pos = s.problem, s.positions
        out = np.zeros((s.size, 1))
        if not prob.world.obstacles:
            s.figures["min_clearance_m"] = np.full(s.size, np.inf)
            return out
        scales, ds_max, box_cache, takes_compiled = prepared
        r = prob.safety_radius_m
        need = r + s.clearance_margin_m
        # a candidate whose samples lie further apart than the sampling rule assumed (a fast adaptive law, a
        # detour longer than the rule's route) needs the larger clearance that keeps its chords clear
        if s.compiled and kernels.AVAILABLE:
            c_lo, c_hi, step = kernels.extent_and_step(*(np.ascontiguousarray(p, dtype=np.float64) for p in pos))
        else:
            step = np.sqrt(np.diff(pos[0]) ** 2 + np.diff(pos[1]) ** 2 + np.diff(pos[2]) ** 2).max(axis=-1)
            c_lo = np.stack([p.min(axis=-1) for p in pos], axis=-1)  # (B, 3) each candidate's box
            c_hi = np.stack([p.max(axis=-1) for p in pos], axis=-1)
        wide = step > ds_max
        need_b = r + np.maximum(s.clearance_margin_m, np.sqrt(r * r + 0.25 * step * step) - r)
        # an obstacle whose penetration box (beyond it every point keeps more than the largest clearance asked)
        # does not meet a candidate's own box adds nothing to that candidate's penalty: only the others are
        # measured, candidate by candidate
        # (the reach rounded up to the next cm: a box for more clearance than asked only measures more obstacles)
        reach = max(need, math.ceil(float(need_b[wide].max(initial=0.0)) * 100.0) / 100.0)
        boxes = box_cache.get(reach)
        if boxes is None:
            boxes = box_cache[reach] = np.array([np.stack(o.penetration_box_m(reach))
                                                 for o in prob.world.obstacles])  # (O, 2, 3)
        if s.compiled and kernels.AVAILABLE:  # (B, O)
            near = kernels.boxes_meet(c_lo, c_hi, boxes)
        else:
            near = np.all((boxes[None, :, 0] <= c_hi[:, None]) & (c_lo[:, None] <= boxes[None, :, 1]), axis=-1)
        min_sd = np.full(s.size, np.inf)
        col = out[:, 0]
        # the margin's fade near the route's fixed points: pen = max(need - d, 0) with the full margin, so with
        # the margin lowered by `relief` it is max(pen - relief, 0) (exact: a sample with pen = 0 has d >= need)
        ends = s.route[:, :3]
        d_end = np.sqrt(np.min([(pos[0] - q[0]) ** 2 + (pos[1] - q[1]) ** 2 + (pos[2] - q[2]) ** 2 for q in ends],
                               axis=0))
        relief = s.clearance_margin_m * np.maximum(1.0 - d_end / FADE_M, 0.0)  # (B, Mp)
        for k in np.flatnonzero(near.any(axis=0)):
            o, scale = prob.world.obstacles[k], scales[k]
            rows = near[:, k]
            fast = s.compiled and takes_compiled[k]
            if rows.all():
                pen, o_min = (o.penetration_xyz(*pos, need, compiled=True) if fast else
                              o.penetration_xyz(*pos, need))
                pen = np.maximum(pen - relief, 0.0)
                col += pen.sum(axis=-1) / pen.shape[-1] / scale  # the mean, without np.mean's overhead
                np.minimum(min_sd, o_min, out=min_sd)
            else:
                sel = (pos[0][rows], pos[1][rows], pos[2][rows])
                pen, o_min = o.penetration_xyz(*sel, need, compiled=True) if fast else o.penetration_xyz(*sel, need)
                pen = np.maximum(pen - relief[rows], 0.0)
                col[rows] += pen.sum(axis=-1) / pen.shape[-1] / scale
                min_sd[rows] = np.minimum(min_sd[rows], o_min)
        if np.any(wide):
            col += np.where(wide, np.maximum(need_b - min_sd, 0.0), 0.0) / float(np.min(scales))
        s.figures["min_clearance_m"] = min_sd - r  # inf where no obstacle comes within reach of the candidate
        return out

    def check(self, trace: DenseTrace) -> CheckResult:
        backend = next((c for c in trace.checks if c.name == CLEARANCE), None) or WorldClearance()
        return backend.check(trace.positions_m, trace.problem.world, trace.problem.safety_radius_m, trace.resolution)

    def explain(self, why: Infeasibility) -> str:
        problem = why.problem
        d = problem.world.signed_distances(_samples_of(why))
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        name = problem.world.obstacles[int(j)].name
        asked = problem.safety_radius_m + why.clearance_margin_m
        return (f"obstacle {name!r}: the least-violating candidate keeps {float(d[i, j]):.2f} m of it, less than the "
                f"{asked:.2f} m asked (safety_radius_m {problem.safety_radius_m:g} m and the planner's margin "
                f"{why.clearance_margin_m:.2f} m between samples): no route found with that clearance (a smaller "
                f"safety_radius_m, a larger site.bounds or a higher site.geofence.ceiling_m may open one)")


class Speed(Constraint):
    """Per-axis speed |v_i| <= v_max,i (eq. 12-14): mean of max(|v_i| / v_lim,i - 1, 0) per axis."""

    name = "speed"
    columns = ("velocity_x", "velocity_y", "velocity_z")
    docs = ("Speed limit, x.", "Speed limit, y.", "Speed limit, z.")

    def prepare(self, problem: MissionProblem, clearance_margin_m: float, limit_margin: float) -> Any:
        return np.asarray(problem.v_max_mps) * (1.0 - limit_margin)

    def penalty(self, s: SwarmSamples, prepared: Any) -> Array:
        v_lim, vel = prepared, s.derivatives[1]
        if s.compiled and kernels.AVAILABLE:
            return kernels.speed_excess(s.derivatives, v_lim)  # type: ignore[no-any-return]
        out = np.empty((s.size, 3))
        for i in range(3):
            out[:, i] = np.maximum(np.abs(vel[i]) * (1.0 / v_lim[i]) - 1.0, 0.0).mean(axis=-1)
        return out

    def check(self, trace: DenseTrace) -> CheckResult:
        vmax = np.abs(trace.velocities_mps).max(axis=0)
        lim = trace.problem.v_max_mps
        slack = np.asarray(lim) - vmax
        bad = [f"speed along {ax} {v:.4f} m/s above the limit {lm} m/s"
               for ax, v, lm in zip("xyz", vmax, lim, strict=True) if v > lm]
        k = int(np.argmin(slack))
        return CheckResult(self.name, not bad, float(slack[k]), "xyz"[k], "; ".join(bad) or None,
                           trace.t_s.size)

    def explain(self, why: Infeasibility) -> str:
        return (f"speed along {why.column[-1]} above v_max_mps {why.problem.v_max_mps}: a longer t_max_s (now "
                f"{why.t_max_s:g} s) relaxes it")


class RotorTorque(Constraint):
    """Every rotor's drag torque in [0, tau_max] (eq. 15-16): mean of the excess over the tightened limits."""

    name = "torque"
    columns = ("torque",)
    docs = ("Rotor torque outside [0, tau_max].",)

    def prepare(self, problem: MissionProblem, clearance_margin_m: float, limit_margin: float) -> Any:
        tau_max = problem.airframe.tau_max_nm
        return tau_max * (1.0 - limit_margin), tau_max * limit_margin, tau_max

    def penalty(self, s: SwarmSamples, prepared: Any) -> Array:
        tau_hi, tau_lo, tau_max = prepared
        tau = s.rotor_torques_nm
        if s.compiled and kernels.AVAILABLE:
            return kernels.torque_excess(tau, tau_hi, tau_lo, tau_max)[:, None]  # type: ignore[no-any-return]
        tv = np.maximum(tau * (1.0 / tau_hi) - 1.0, 0.0) + np.maximum((tau_lo - tau) * (1.0 / tau_max), 0.0)
        return tv.sum(axis=0).mean(axis=-1)[:, None]

    def check(self, trace: DenseTrace) -> CheckResult:
        tau_max = trace.problem.airframe.tau_max_nm
        tmin, tmax = float(trace.rotor_torques_nm.min()), float(trace.rotor_torques_nm.max())
        ok = not (tmin < 0 or tmax > tau_max)
        reason = None if ok else f"rotor torque range [{tmin:.5f}, {tmax:.5f}] N m outside [0, {tau_max}] N m"
        return CheckResult(self.name, ok, min(tmin, tau_max - tmax), None, reason, trace.t_s.size)

    def decisive(self, why: Infeasibility) -> str | None:
        if why.turn_time_floor_s <= why.t_max_s:
            return None
        turn = float(np.ptp(why.problem.route_unwrapped[:, 3]))
        af = why.problem.airframe
        return (f"rotor torque needs t_max_s >= {why.turn_time_floor_s:.1f} s for this turn of "
                f"{math.degrees(turn):.0f} deg in level flight (t_max_s is {why.t_max_s:g} s; climbing and "
                f"descending during the turn may save a little; or a larger tau_max_nm than {af.tau_max_nm:g} N m)")

    def explain(self, why: Infeasibility) -> str:
        af = why.problem.airframe
        return (f"rotor torque leaves [0, tau_max_nm {af.tau_max_nm:g}] N m on the least-violating candidate "
                f"(t_f {why.trajectory.t_f:.1f} s): a longer t_max_s (now {why.t_max_s:g} s) or a larger tau_max_nm "
                f"relaxes it")


class FlightVolume(Constraint):
    """Inside the site's flight volume (its bounds): mean excess outside the box, m."""

    name = "bounds"
    columns = ("bounds",)
    docs = ("Leaving the flight volume.",)

    def active(self, problem: MissionProblem) -> bool:
        return problem.world.bounded

    def penalty(self, s: SwarmSamples, prepared: Any) -> Array:
        w = s.problem.world
        if s.compiled and kernels.AVAILABLE:
            x, y, z = (np.ascontiguousarray(p, dtype=np.float64) for p in s.positions)
            lo, hi = np.asarray(w.bounds_min_m, np.float64), np.asarray(w.bounds_max_m, np.float64)
            return kernels.bounds_excess(x, y, z, lo, hi)[:, None]  # type: ignore[no-any-return]
        return w.bounds_excess_xyz(*s.positions).mean(axis=-1)[:, None]

    def check(self, trace: DenseTrace) -> CheckResult:
        bex = float(trace.problem.world.bounds_excess(trace.positions_m).max())
        reason = None if bex <= 0 else f"leaves the flight volume by {bex:.4f} m"
        return CheckResult(self.name, bex <= 0, -bex, None, reason, trace.t_s.size)

    def explain(self, why: Infeasibility) -> str:
        ex = float(why.problem.world.bounds_excess(_samples_of(why)).max())
        return f"the route leaves site.bounds by {ex:.2f} m: a larger site.bounds relaxes it"


class Ends(Constraint):
    """The trajectory starts and ends at the given poses (yaw continuous from the start, so a goal yaw of pi and
    of -pi is one heading, reached by the leg's turn) and, hover to hover, at rest."""

    name = "boundary"
    columns = ("boundary",)
    docs = ("Start and goal boundary error.",)

    def penalty(self, s: SwarmSamples, prepared: Any) -> Array:
        d = s.derivatives
        start, goal = s.route[0], s.route[-1]
        bnd = np.abs(d[0, :, :, 0].T - start).sum(-1) + np.abs(d[0, :, :, -1].T - goal).sum(-1)
        return np.where(bnd > 1e-9, bnd, 0.0)[:, None]  # round-off of an exact interpolation is not a violation

    def check(self, trace: DenseTrace) -> CheckResult:
        problem, ends = trace.problem, trace.ends
        pos_err = max(float(np.linalg.norm(ends[0, 0, :3] - problem.start[:3])),
                      float(np.linalg.norm(ends[0, 1, :3] - problem.goal[:3])))
        vel_err = float(np.max(np.linalg.norm(ends[1, :, :3], axis=-1))) if trace.rest_to_rest else 0.0
        target = problem.route_unwrapped
        yaw_err = max(abs(float(wrap_angle(ends[0, 0, 3] - target[0, 3]))), abs(float(ends[0, 1, 3] - target[-1, 3])))
        bad = []
        if pos_err >= trace.position_tol_m:
            bad.append(f"boundary position error {pos_err:.2e} m (>= {trace.position_tol_m} m)")
        if yaw_err >= trace.yaw_tol_rad:
            bad.append(f"boundary yaw error {yaw_err:.2e} rad (>= {trace.yaw_tol_rad} rad)")
        if vel_err >= trace.velocity_tol_mps:
            bad.append(f"boundary velocity {vel_err:.2e} m/s (>= {trace.velocity_tol_mps} m/s)")
        return CheckResult(self.name, not bad, trace.position_tol_m - pos_err, None, "; ".join(bad) or None, 2)


class Separation(Constraint):
    """Other vehicles' plans (:attr:`uavplan.problem.MissionProblem.moving_obstacles`) kept at their separation
    at every common instant, and while this vehicle hovers at its goal after its own t_f."""

    name = "separation"
    columns = ("separation",)
    docs = ("Shortfall of separation from other vehicles' plans.",)

    def active(self, problem: MissionProblem) -> bool:
        return bool(problem.moving_obstacles)

    def prepare(self, problem: MissionProblem, clearance_margin_m: float, limit_margin: float) -> Any:
        # other vehicles' plans, tabulated once: positions every MOVER_DT_S (linear interpolation in between errs
        # by at most |a| dt^2 / 8 < 1e-3 m for |a| < 20 m/s^2) and their closest approach to this vehicle's goal
        # from each instant on
        goal = np.asarray(problem.goal[:3])
        tables = [mo.tabulate(goal, MOVER_DT_S) for mo in problem.moving_obstacles]
        seps = np.array([mo.separation_m for mo in problem.moving_obstacles])
        sizes = np.array([tg.size for tg, _, _ in tables], np.intp)
        n = int(sizes.max(initial=1))
        padded = np.zeros((len(tables), n, 3))  # every track, held at its end
        suffixes = np.zeros((len(tables), n))
        for a, (tg, pg, suffix) in enumerate(tables):
            padded[a, :tg.size], padded[a, tg.size:] = pg, pg[-1]
            suffixes[a, :tg.size], suffixes[a, tg.size:] = suffix, suffix[-1]
        # each track's box per window of MOVER_WINDOW samples (and the first sample of the next: interpolation
        # between two windows reads both), so that a mover far from every candidate at the time is skipped; a
        # track held at its end beyond its own windows is a point there
        n_w = -(-n // MOVER_WINDOW)
        boxes = np.empty((len(tables), n_w, 2, 3))
        for a, mo in enumerate(problem.moving_obstacles):
            own = mo.window_boxes(MOVER_DT_S, MOVER_WINDOW)
            boxes[a, :own.shape[0]] = own
            boxes[a, own.shape[0]:] = padded[a, -1]
        return seps, sizes, padded, suffixes, boxes

    def penalty(self, s: SwarmSamples, prepared: Any) -> Array:
        """Mean shortfall of separation from every moving obstacle, over the samples, plus the shortfall of the
        others' closest approach to this vehicle's goal after its own t_f (it hovers there). Only what comes
        within reach at about the same time is measured: a mover whose track keeps, over a window of
        MOVER_WINDOW tabulation steps, further than its separation from the box of the candidates' samples in
        that window adds exactly nothing there (the compiled kernel tests each candidate's run of samples in a
        window; the array form each mover over all candidates, a chunk of movers at a time)."""
        seps, sizes, padded, suffixes, boxes = prepared
        pos, t_f = s.positions, s.t_f
        t = t_f[:, None] * s.positions_tau  # (B, M) absolute times of the position samples
        needs = seps + s.clearance_margin_m + 1e-3  # + the tabulation's interpolation error
        n_a = seps.size
        mean = np.zeros((n_a, t_f.size))
        if s.compiled and kernels.AVAILABLE:
            x, y, z = (np.ascontiguousarray(p, dtype=np.float64) for p in pos)
            mean[:] = kernels.separation_shortfall(padded, sizes, boxes, MOVER_WINDOW, np.arange(n_a), needs,
                                                   np.ascontiguousarray(t), x, y, z, MOVER_DT_S)
        else:
            # the candidates' samples' box per window of time (a row's windows are runs of its increasing times)
            n_w = boxes.shape[1]
            w_of = np.minimum((t / (MOVER_DT_S * MOVER_WINDOW)).astype(np.intp), n_w - 1)  # (B, M)
            starts = np.ones(w_of.shape, bool)
            starts[:, 1:] = w_of[:, 1:] != w_of[:, :-1]
            first = np.flatnonzero(starts.ravel())
            seg_w = w_of.ravel()[first]
            c_lo = np.full((n_w, 3), np.inf)
            c_hi = np.full((n_w, 3), -np.inf)
            for k in range(3):
                np.minimum.at(c_lo[:, k], seg_w, np.minimum.reduceat(pos[k].ravel(), first))
                np.maximum.at(c_hi[:, k], seg_w, np.maximum.reduceat(pos[k].ravel(), first))
            g = needs[:, None, None]
            near = np.flatnonzero(np.any(np.all((boxes[:, :, 0] - g <= c_hi[None]) & (c_lo[None] <= boxes[:, :, 1] + g),
                                                axis=-1), axis=1))
            for c0 in range(0, near.size, MOVER_CHUNK):
                a = near[c0:c0 + MOVER_CHUNK]
                top = (sizes[a] - 1.0)[:, None, None]
                f = np.clip(t[None] / MOVER_DT_S, 0.0, top)  # (A, B, M)
                i0 = np.minimum(f.astype(np.intp), np.maximum(sizes[a] - 2, 0)[:, None, None])
                w = np.where(top > 0, f - i0, 0.0)
                i1 = np.minimum(i0 + 1, (sizes[a] - 1)[:, None, None])
                rows = a[:, None, None]
                d2 = 0.0
                for k in range(3):
                    q = padded[rows, i0, k] * (1.0 - w) + padded[rows, i1, k] * w
                    d2 = d2 + (pos[k][None] - q) ** 2
                mean[a] = np.maximum(needs[a, None, None] - np.sqrt(d2), 0.0).mean(axis=-1)
        k_after = np.minimum(np.clip(np.ceil(t_f / MOVER_DT_S).astype(np.intp), 0, None)[None], (sizes - 1)[:, None])
        after = np.maximum(needs[:, None] - np.take_along_axis(suffixes, k_after, axis=1), 0.0)  # (A, B)
        total = np.zeros(t_f.size)
        for m in range(n_a):  # in the movers' order, as the sum was always taken
            total += mean[m] / seps[m]
            total += after[m] / seps[m]
        return total[:, None]

    def check(self, trace: DenseTrace) -> CheckResult:
        """The smallest margin over every mover, exactly (each mover's positions at the trace's own times, and
        its approach to this vehicle's goal after t_f every 10 ms). Movers are measured nearest first, by a
        lower bound of their margin from their tabulation (the box gap per window to the trace's samples there,
        less MOVER_CHORD_PAD_M for the path between tabulated samples), until the bound exceeds the smallest
        margin found: the others cannot lower it."""
        problem = trace.problem
        movers = problem.moving_obstacles
        t = trace.t_s
        bounds = self._lower_bounds(trace)
        sep = math.inf
        for a in np.argsort(bounds, kind="stable"):
            if bounds[a] >= sep:
                break
            mo = movers[a]
            for i0 in range(0, t.size, trace.chunk):  # the certificate's own blocks of samples
                tt = t[i0:i0 + trace.chunk]
                d = np.linalg.norm(trace.positions_m[i0:i0 + trace.chunk] - mo.positions(tt), axis=-1)
                sep = min(sep, float((d - mo.separation_m).min()))
            # the others' approach to this vehicle hovering at its goal
            after = float(mo.suffix_min_distance(problem.goal[:3], [trace.trajectory.t_f])[0]) - mo.separation_m
            sep = min(sep, after)
        reason = None if sep >= 0 else f"separation from another vehicle {sep:.4f} m short of the required distance"
        return CheckResult(self.name, sep >= 0, sep, None, reason, t.size)

    def _lower_bounds(self, trace: DenseTrace) -> Array:
        """Per mover, a lower bound of its margin over the trace (m): from the tabulation of :meth:`prepare`, the
        least box gap over the windows between the trace's samples and the track there, and the track's least
        distance to the goal after t_f, each less MOVER_CHORD_PAD_M, less the separation."""
        seps, sizes, padded, suffixes, boxes = self.prepare(trace.problem, 0.0, 0.0)
        n_w = boxes.shape[1]
        t, pos = trace.t_s, trace.positions_m
        w_of = np.minimum((t / (MOVER_DT_S * MOVER_WINDOW)).astype(np.intp), n_w - 1)
        lo = np.full((n_w, 3), np.inf)
        hi = np.full((n_w, 3), -np.inf)
        for k in range(3):
            np.minimum.at(lo[:, k], w_of, pos[:, k])
            np.maximum.at(hi[:, k], w_of, pos[:, k])
        used = np.isfinite(lo[:, 0])
        # a window's box holds its samples and the chords between them (and to the next window's first sample)
        gap = np.maximum(np.maximum(boxes[:, used, 0] - hi[None, used], lo[None, used] - boxes[:, used, 1]), 0.0)
        near = np.sqrt((gap * gap).sum(axis=-1)).min(axis=1)  # (A,)
        # after t_f: the track's least distance to the goal from the sample at or before t_f on; a point of a
        # chord is no nearer than its nearer end less half the chord
        k0 = np.minimum(int(trace.trajectory.t_f / MOVER_DT_S), sizes - 1)
        half_chord = 0.5 * np.linalg.norm(np.diff(padded, axis=1), axis=-1).max(axis=1, initial=0.0)
        after = suffixes[np.arange(sizes.size), k0] - half_chord
        return np.minimum(near, after) - MOVER_CHORD_PAD_M - seps

    def explain(self, why: Infeasibility) -> str:
        return "separation from a higher-priority vehicle's plan: another priority or start time relaxes it"


class EnergyBudget(Constraint):
    """Rotor shaft energy within the vehicle's budget (the battery's usable energy), J."""

    name = "energy_budget"
    columns = ("energy_budget",)
    docs = ("Shaft energy above the vehicle's energy_budget_j.",)

    def active(self, problem: MissionProblem) -> bool:
        return problem.energy_budget_j is not None

    def prepare(self, problem: MissionProblem, clearance_margin_m: float, limit_margin: float) -> Any:
        return float(problem.energy_budget_j or math.inf) * (1.0 - limit_margin)

    def penalty(self, s: SwarmSamples, prepared: Any) -> Array:
        return np.maximum(s.shaft_energy_j / prepared - 1.0, 0.0)[:, None]

    def check(self, trace: DenseTrace) -> CheckResult:
        budget = float(trace.problem.energy_budget_j or math.inf)
        energy = trace.shaft_energy_j
        ok = not energy > budget
        reason = None if ok else f"shaft energy {energy:.1f} J above the budget {budget:g} J"
        return CheckResult(self.name, ok, budget - energy, None, reason, trace.t_s.size)

    def explain(self, why: Infeasibility) -> str:
        return (f"shaft energy {why.shaft_energy_j:.0f} J on the least-violating candidate above energy_budget_j "
                f"{why.problem.energy_budget_j:g} J: a larger energy_budget_j relaxes it")


class Geofence(Constraint):
    """The safety sphere inside the site's geofence (polygon, floor, ceiling, exclusion zones), as for an
    obstacle (eq. 11): max(0, r_s + m - d_fence) / (1 m + r_s)."""

    name = GEOFENCE
    columns = ("geofence",)
    docs = ("Safety sphere outside the geofence (polygon, floor, ceiling, exclusion zones).",)

    def active(self, problem: MissionProblem) -> bool:
        return problem.world.geofence is not None

    def penalty(self, s: SwarmSamples, prepared: Any) -> Array:
        prob, fence = s.problem, s.problem.world.geofence
        if fence is None:
            return np.zeros((s.size, 1))
        need = prob.safety_radius_m + s.clearance_margin_m
        fence_d = fence.signed_distance_xyz(*s.positions)
        return (np.maximum(need - fence_d, 0.0).mean(axis=-1) / (prob.safety_radius_m + 1.0))[:, None]

    def check(self, trace: DenseTrace) -> CheckResult:
        backend = next((c for c in trace.checks if c.name == GEOFENCE), None) or WorldGeofence()
        return backend.check(trace.positions_m, trace.problem.world, trace.problem.safety_radius_m, trace.resolution)

    def explain(self, why: Infeasibility) -> str:
        fence = why.problem.world.geofence
        if fence is None:
            return super().explain(why)
        part, gap = fence.binding(_samples_of(why))
        return (f"the geofence's {fence.describe(part)}: the least-violating candidate keeps {gap:.2f} m, less than "
                f"safety_radius_m {why.problem.safety_radius_m:g} m (site.geofence relaxes it)")


BUILTIN: tuple[Constraint, ...] = (Obstacles(), Speed(), RotorTorque(), FlightVolume(), Ends(), Separation(),
                                   EnergyBudget(), Geofence())
"""The built-in constraints, in the order of their penalty columns."""


def constraints_of(problem: MissionProblem) -> tuple[Constraint, ...]:
    """Every constraint of ``problem``: the built-in ones, then its own (:attr:`MissionProblem.constraints`)."""
    return BUILTIN + tuple(problem.constraints)


def columns_of(constraints: Sequence[Constraint]) -> tuple[str, ...]:
    """The penalty columns of ``constraints``, in order (raises if two constraints share a column)."""
    cols = tuple(c for con in constraints for c in con.columns)
    if len(set(cols)) != len(cols):
        from .errors import ParameterError

        dup = sorted({c for c in cols if cols.count(c) > 1})
        raise ParameterError(f"constraints share the penalty columns {dup}: each column names one constraint")
    return cols


VIOLATIONS = columns_of(BUILTIN)
"""The built-in penalty columns (a problem's own constraints add theirs after these)."""


def column_owner(constraints: Sequence[Constraint], column: str) -> Constraint:
    """The constraint whose penalty column is ``column``."""
    return next(c for c in constraints if column in c.columns)
