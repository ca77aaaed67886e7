"""The MCAP archive of a fleet run (one file per run), assembled from the run and its summary and written with
:class:`uavplan.io.archive.ArchiveWriter`.

Channels: /scene (foxglove.SceneUpdate: meshes as triangle lists, primitives, planned paths as line strips), /tf
(foxglove.FrameTransforms: map -> every vehicle along its plan, one message per instant, 10 Hz),
/<vehicle>/trajectory (foxglove.PosesInFrame), /<vehicle>/location (foxglove.LocationFix, 1 Hz),
/<vehicle>/objectives, /margins (10 Hz), /setpoints (10 Hz; the .tlog has the full rate), /pareto, /convergence,
/plan (uavplan.Plan/1), /aging, and /fleet/summary. Frame: one root frame "map" (ENU, z up). Log times: the plan's
flight time (t = 0 at take-off) added to the run's wall-clock start, stated in every channel's metadata
("epoch_ns"). The mission file and its meshes are attachments; seed, version, settings and the mission's content
hash are metadata.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pymap3d

from uavplan import __version__, vehicle_state
from uavplan.frames import enu_to_ned, yaw_enu_to_ned
from uavplan.io import foxglove, messages
from uavplan.io.archive import ArchiveWriter
from uavplan.io.atomic import finite

from .flights import FlightPlan
from .publish import aging_payload
from .run import FleetRun
from .summary import FleetSummary

ARCHIVE_DT_S = 0.1
"""Spacing of the archived trajectory, transform, margin and setpoint messages, s."""


def _ns(epoch: int, t_s: float) -> int:
    return epoch + int(round(t_s * 1e9))


CLEARANCE_EXACT_M = 2.0
"""The margins channel's clearance is FCL's exact figure where a lower bound of it (the distance to a mesh's box,
a primitive's exact distance) is within this of the vehicle's safety radius; beyond, that lower bound."""


def _clearance(run: FleetRun, pos: np.ndarray) -> np.ndarray:
    """Distance to the nearest obstacle surface at each position (N, 3), m: FCL (exact, as certified) where a
    lower bound of it is under CLEARANCE_EXACT_M plus the largest safety radius, else that lower bound."""
    world = run.site.world
    if not world.obstacles:
        return np.full(pos.shape[0], np.inf)
    bound = run.site.fcl.lower_bounds(pos)
    reach = CLEARANCE_EXACT_M + max(t.problem.safety_radius_m for t in run.tasks)
    near = bound < reach
    out = np.maximum(bound, 0.0)
    if near.any():
        out[near] = run.site.fcl.distances(pos[near])
    return out


def write_run_archive(path: Path, run: FleetRun, summary: FleetSummary, *, committed: bool = False,
                      epoch_ns: int | None = None, chunk_size: int = 1 << 20, flights: FlightPlan | None = None
                      ) -> Path:
    """Write the archive of a fleet run to ``path`` atomically. ``committed``: the run is being recorded in
    the aging ledger (its /<vehicle>/aging messages say so). ``flights``: the exports as flown (each plan
    message carries its certified mission file's items and which exports are certified)."""
    epoch = int(time.time() * 1e9) if epoch_ns is None else int(epoch_ns)
    mission, origin = run.mission, run.origin
    meta = {"epoch_ns": str(epoch), "frame": "map (ENU, z up)"}
    data = summary.to_json()
    with ArchiveWriter(path, channel_metadata=meta, chunk_size=chunk_size) as w:
        for name in foxglove.SCHEMAS:
            w.schema(name, foxglove.schema(name))
        w.schema(messages.PLAN_SCHEMA, messages.plan_json_schema())
        for s in messages.CHANNEL_SCHEMAS:
            w.schema(str(s["title"]), s)
        w.metadata("uavplan", {"version": __version__, "seed": str(run.seed), "workers": str(run.workers),
                               "run_id": run.run_id, "site": run.result.site, "success": str(run.result.success),
                               "content_hash": mission.content_hash(),
                               "settings": json.dumps({"specs": [
                                   {"id": t.id, "planner": vars(t.planner), "iterations": t.iterations,
                                    "algorithm": t.algorithm.settings()} for t in run.tasks]}, default=str)})
        if mission.source_text is not None and mission.source_path is not None:
            w.attach(mission.source_path.name, "application/yaml", mission.source_text.encode(), epoch)
            for ob in mission.mesh_obstacles():
                if (p := ob.resolved_path) is not None:
                    w.attach(f"meshes/{ob.name}{p.suffix}", "model/octet-stream", p.read_bytes(), epoch)
        paths: dict[str, np.ndarray] = {}
        tracks: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}  # (t, ENU positions, yaw) per vehicle
        for task in run.tasks:
            vid, problem = task.id, task.problem
            plan, row = run.result.plans[vid], summary.vehicle(vid)
            row_json = row.to_json()
            topic = f"/{vid}/"
            w.channel(topic + "objectives", "uavplan.Objectives")
            w.put(topic + "objectives", epoch, {k: row_json[k] for k in messages.OBJECTIVES_SCHEMA["properties"]})
            w.channel(topic + "aging", "uavplan.AgingState")
            w.put(topic + "aging", epoch, finite({
                "run_id": run.run_id, "serial": row.serial, "airframe": mission.vehicle(vid).airframe,
                "committed": committed, "before": row.aging_before, "increment": row.aging_increment,
                "after": row.aging_after, "model": problem.aging.settings(),
                "airframe_parameters": problem.airframe.to_dict()}))
            w.channel(topic + "pareto", "uavplan.ParetoSet")
            w.put(topic + "pareto", epoch, {"solutions": [
                {**m.objectives, "violation": m.violation, "weights": list(m.weights)} for m in plan.pareto]})
            if plan.convergence is not None:
                w.channel(topic + "convergence", "uavplan.Convergence")
                cv = plan.convergence
                for i, (e, g, fs) in enumerate(zip(cv.evaluations, cv.best_g, cv.feasible_share, strict=True)):
                    w.put(topic + "convergence", epoch + i * 1_000_000, {
                        "evaluations": int(e), "best_g": float(g) if math.isfinite(g) else None,
                        "feasible_share": float(fs)})
            traj = plan.trajectory
            if traj is None:
                continue
            if plan.certified:
                items = [] if flights is None else flights.items(vid, origin)
                w.channel(topic + "plan", messages.PLAN_SCHEMA)
                w.put(topic + "plan", epoch, messages.plan_payload(
                    site=run.result.site, mission_id=mission.content_hash(), vehicle=vid,
                    airframe=mission.vehicle(vid).airframe, objectives=row_json, trajectory=traj,
                    origin=origin, mission_items=items, certified=plan.certified,
                    aging=aging_payload(run.run_id, row),
                    exports=None if flights is None else flights.exports_json(vid)))
            t = np.arange(0.0, traj.t_f + 1e-9, ARCHIVE_DT_S)
            d = traj.derivatives(t)
            pos, yaw = d[0, :, :3], d[0, :, 3]
            paths[vid] = pos
            tracks[vid] = (t, pos, yaw)
            w.channel(topic + "trajectory", "foxglove.PosesInFrame")
            w.put(topic + "trajectory", epoch, foxglove.poses_in_frame(epoch, pos, yaw))
            tau = vehicle_state(traj.flat_outputs(t), problem.airframe).rotor_torques_nm
            clear = _clearance(run, pos) - problem.safety_radius_m
            w.channel(topic + "setpoints", "uavplan.Setpoint")
            p_ned, v_ned, a_ned = enu_to_ned(pos).tolist(), enu_to_ned(d[1, :, :3]).tolist(), \
                enu_to_ned(d[2, :, :3]).tolist()
            y_ned = yaw_enu_to_ned(yaw).tolist()
            stamps = [_ns(epoch, tk) for tk in t.tolist()]
            for k, tk in enumerate(t.tolist()):
                w.put(topic + "setpoints", stamps[k], {
                    "t_s": tk, "position_ned_m": p_ned[k], "velocity_ned_mps": v_ned[k],
                    "acceleration_ned_mps2": a_ned[k], "yaw_ned_rad": y_ned[k]})
            w.channel(topic + "margins", "uavplan.Margins")
            v_max, tau_max = np.asarray(problem.v_max_mps), problem.airframe.tau_max_nm
            speed_margin = np.min(v_max - np.abs(d[1, :, :3]), axis=1).tolist()
            torque_margin = np.minimum(tau.min(axis=1), tau_max - tau.max(axis=1)).tolist()
            vel, taus, clear_m = d[1, :, :3].tolist(), tau.tolist(), np.minimum(clear, 1e6).tolist()
            for k, tk in enumerate(t.tolist()):
                w.put(topic + "margins", stamps[k], {
                    "t_s": tk, "velocity_mps": vel[k], "rotor_torques_nm": taus[k],
                    "v_max_mps": list(problem.v_max_mps), "tau_max_nm": tau_max, "speed_margin_mps": speed_margin[k],
                    "torque_margin_nm": torque_margin[k], "clearance_m": clear_m[k]})
            w.channel(topic + "location", "foxglove.LocationFix")
            every = slice(0, len(t), 10)
            lat, lon, alt = pymap3d.enu2geodetic(pos[every, 0], pos[every, 1], pos[every, 2], origin.latitude_deg,
                                                 origin.longitude_deg, origin.altitude_amsl_m)
            for k, la, lo, al in zip(range(len(t))[every], np.atleast_1d(lat).tolist(), np.atleast_1d(lon).tolist(),
                                     np.atleast_1d(alt).tolist(), strict=True):
                w.put(topic + "location", stamps[k],
                      foxglove.location_fix(stamps[k], la, lo, al, float(yaw[k]), d[1, k, :3]))
        # the fleet's poses: one FrameTransforms message per instant, every vehicle in flight then
        w.channel("/tf", "foxglove.FrameTransforms")
        steps = max((len(tr[0]) for tr in tracks.values()), default=0)
        for k in range(steps):
            here = [vid for vid, tr in tracks.items() if k < len(tr[0])]
            tk = float(tracks[here[0]][0][k])
            tn = _ns(epoch, tk)
            w.put("/tf", tn, foxglove.frame_transforms(tn, here, np.array([tracks[v][1][k] for v in here]),
                                                       np.array([tracks[v][2][k] for v in here])))
        world = run.site.world
        lo, hi = world.bounds_min_m[2], world.bounds_max_m[2]
        span = (lo, hi) if math.isfinite(lo) and math.isfinite(hi) else (0.0, 10.0)
        w.channel("/scene", "foxglove.SceneUpdate")
        w.put("/scene", epoch, foxglove.scene_update(world.obstacles, paths, epoch, z_span_m=span))
        w.channel("/fleet/summary", "uavplan.FleetSummary")
        w.put("/fleet/summary", epoch, data)
    return path

