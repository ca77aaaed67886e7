"""MCAP archive of a fleet plan run (one file per run, zstd chunks), viewable in Foxglove, and its reader.

Channels (JSON messages, JSON Schema): /scene (foxglove.SceneUpdate: meshes as triangle lists, primitives,
planned paths as line strips), /tf (foxglove.FrameTransform map -> <vehicle> along the plan, 10 Hz),
/<vehicle>/trajectory (foxglove.PosesInFrame), /<vehicle>/location (foxglove.LocationFix, 1 Hz),
/<vehicle>/objectives (uavplan.Objectives), /<vehicle>/margins (uavplan.Margins over time, 10 Hz),
/fleet/summary (uavplan.FleetSummary). Frame: one root frame "map" (ENU, z up). Log times: the plan's flight
time (t = 0 at take-off) added to the run's wall-clock start, stated in every channel's metadata ("epoch_ns").
The mission file and its meshes are attachments; seed, version, settings and the mission's content hash are
metadata. The file is written under a temporary name and renamed when complete.
"""

from __future__ import annotations

import json
import math
import os
import struct
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from uavplan import __version__
from uavplan.obstacles import Box, Sphere, VerticalCylinder

FOXGLOVE = ("foxglove.PosesInFrame", "foxglove.FrameTransform", "foxglove.SceneUpdate", "foxglove.LocationFix")
OBJECTIVES_SCHEMA = {
    "title": "uavplan.Objectives", "type": "object",
    "properties": {k: {"type": ["number", "null"]} for k in
                   ("length_m", "harshness", "t_f_s", "energy", "aging", "min_clearance_m", "plan_time_s")},
}
MARGINS_SCHEMA = {
    "title": "uavplan.Margins", "type": "object",
    "properties": {"t_s": {"type": "number"}, "speed_margin_mps": {"type": "number"},
                   "torque_margin_nm": {"type": "number"}, "clearance_m": {"type": "number"},
                   "velocity_mps": {"type": "array", "items": {"type": "number"}},
                   "rotor_torques_nm": {"type": "array", "items": {"type": "number"}},
                   "v_max_mps": {"type": "array", "items": {"type": "number"}}, "tau_max_nm": {"type": "number"}},
}
PARETO_SCHEMA = {"title": "uavplan.ParetoSet", "type": "object"}
SETPOINT_SCHEMA = {
    "title": "uavplan.Setpoint", "type": "object",
    "description": "SET_POSITION_TARGET_LOCAL_NED content: NED position m, velocity m/s, acceleration m/s^2, yaw rad",
    "properties": {"t_s": {"type": "number"}, "position_ned_m": {"type": "array", "items": {"type": "number"}},
                   "velocity_ned_mps": {"type": "array", "items": {"type": "number"}},
                   "acceleration_ned_mps2": {"type": "array", "items": {"type": "number"}},
                   "yaw_ned_rad": {"type": "number"}},
}
CONVERGENCE_SCHEMA = {"title": "uavplan.Convergence", "type": "object",
                      "properties": {"evaluations": {"type": "integer"}, "best_g": {"type": "number"},
                                     "feasible_share": {"type": "number"}}}
PLAN_SCHEMA_NAME = "uavplan.Plan/1"
_DAMAGE = {"type": ["object", "null"], "additionalProperties": {"type": "number"},
           "description": "life fraction per component (arm1..4, bearing1..4, battery, exposure)"}
AGING_SCHEMA = {
    "title": "uavplan.AgingState", "type": "object",
    "description": "an airframe's aging around this run: ledger state before, the plan's exact increment, after",
    "properties": {"run_id": {"type": "string"}, "serial": {"type": "string"}, "airframe": {"type": "string"},
                   "committed": {"type": "boolean"}, "before": _DAMAGE, "after": _DAMAGE,
                   "increment": {"type": ["object", "null"]}, "model": {"type": "object"},
                   "airframe_parameters": {"type": "object"}},
}
SUMMARY_SCHEMA = {"title": "uavplan.FleetSummary", "type": "object"}


class ArchiveWarning(UserWarning):
    """The archive was not finished (its writer died): only complete chunks were read."""


def foxglove_schema(name: str) -> bytes:
    return resources.files("uavplan.io").joinpath("schemas", f"{name}.json").read_bytes()


def _time(t_ns: int) -> dict[str, int]:
    return {"sec": int(t_ns // 1_000_000_000), "nsec": int(t_ns % 1_000_000_000)}


def _quat_yaw(yaw: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}


def _pose(p: Any, yaw: float = 0.0) -> dict[str, Any]:
    return {"position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])}, "orientation": _quat_yaw(yaw)}


def _color(r: float, g: float, b: float, a: float = 1.0) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def _entity(eid: str, t_ns: int, **parts: list[dict[str, Any]]) -> dict[str, Any]:
    base: dict[str, Any] = {"timestamp": _time(t_ns), "frame_id": "map", "id": eid,
                            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False, "metadata": [],
                            "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [],
                            "triangles": [], "texts": [], "models": []}
    base.update(parts)
    return base


def scene_update(world: Any, paths: dict[str, np.ndarray], t_ns: int) -> dict[str, Any]:
    """foxglove.SceneUpdate of the obstacles (meshes as triangle lists) and the planned paths."""
    from uavplan.fleet.world import MeshObstacle

    entities = []
    grey = _color(0.6, 0.6, 0.65, 0.8)
    for o in world.obstacles:
        if isinstance(o, MeshObstacle):
            tri = np.asarray(o.vertices)[np.asarray(o.faces)].reshape(-1, 3)
            pts = [{"x": float(a), "y": float(b), "z": float(c)} for a, b, c in tri]
            entities.append(_entity(o.name, t_ns, triangles=[{"pose": _pose((0, 0, 0)), "points": pts,
                                                                "color": grey, "colors": [], "indices": []}]))
        elif isinstance(o, Box):
            entities.append(_entity(o.name, t_ns, cubes=[{"pose": _pose(o.center_m, o.yaw_rad), "color": grey,
                                                          "size": dict(zip("xyz", o.size_m, strict=True))}]))
        elif isinstance(o, Sphere):
            d = 2 * o.radius_m
            entities.append(_entity(o.name, t_ns, spheres=[{"pose": _pose(o.center_m), "color": grey,
                                                            "size": {"x": d, "y": d, "z": d}}]))
        elif isinstance(o, VerticalCylinder):
            z0 = o.z_min_m if math.isfinite(o.z_min_m) else world.bounds_min_m[2]
            z1 = o.z_max_m if math.isfinite(o.z_max_m) else world.bounds_max_m[2]
            z0, z1 = (0.0, 10.0) if not (math.isfinite(z0) and math.isfinite(z1)) else (z0, z1)
            d = 2 * o.radius_m
            entities.append(_entity(o.name, t_ns, cylinders=[{
                "pose": _pose((*o.center_xy_m, 0.5 * (z0 + z1))), "size": {"x": d, "y": d, "z": z1 - z0},
                "bottom_scale": 1.0, "top_scale": 1.0, "color": grey}]))
    for vid, p in paths.items():
        pts = [{"x": float(a), "y": float(b), "z": float(c)} for a, b, c in p]
        entities.append(_entity(f"path/{vid}", t_ns, lines=[{
            "type": 0, "pose": _pose((0, 0, 0)), "thickness": 0.08, "scale_invariant": False, "points": pts,
            "color": _color(0.9, 0.2, 0.2), "colors": [], "indices": []}]))
    return {"deletions": [], "entities": entities}


@dataclass
class ArchiveContents:
    """What :func:`read_archive` recovers."""

    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)  # topic -> [(log_time_ns, json)]
    schemas: dict[str, str] = field(default_factory=dict)  # topic -> schema name
    complete: bool = True


def write_archive(path: Path, run: Any, *, origin: tuple[float, float, float], mission: Any = None,
                  epoch_ns: int | None = None, chunk_size: int = 1 << 20, committed: bool = False) -> Path:
    """Write the archive of a fleet run (``uavplan.fleet.fleetplan.FleetRun``) to ``path`` atomically.
    ``committed``: the run is being recorded in the aging ledger (its /<vehicle>/aging messages say so)."""
    import pymap3d

    from uavplan.fleet.fleetplan import finite, summary

    epoch = int(time.time() * 1e9) if epoch_ns is None else int(epoch_ns)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            w = Writer(fh, compression=CompressionType.ZSTD, chunk_size=chunk_size)
            w.start(profile="", library=f"uavplan {__version__}")
            sid = {n: w.register_schema(n, "jsonschema", foxglove_schema(n)) for n in FOXGLOVE}
            from .zenoh_io import aging_payload, plan_json_schema

            sid[PLAN_SCHEMA_NAME] = w.register_schema(PLAN_SCHEMA_NAME, "jsonschema",
                                                      json.dumps(plan_json_schema()).encode())
            for s in (OBJECTIVES_SCHEMA, MARGINS_SCHEMA, SUMMARY_SCHEMA, PARETO_SCHEMA, CONVERGENCE_SCHEMA,
                      SETPOINT_SCHEMA, AGING_SCHEMA):
                title = str(s["title"])
                sid[title] = w.register_schema(title, "jsonschema", json.dumps(s).encode())
            meta = {"epoch_ns": str(epoch), "frame": "map (ENU, z up)"}

            def channel(topic: str, schema: str) -> int:
                return w.register_channel(topic, "json", sid[schema], metadata=meta)

            def put(ch: int, t_ns: int, msg: Any) -> None:
                w.add_message(ch, log_time=t_ns, publish_time=t_ns, data=json.dumps(msg, allow_nan=False).encode())

            data = finite(summary(run))
            w.add_metadata("uavplan", {"version": __version__, "seed": str(run.seed), "workers": str(run.workers),
                                       "run_id": run.run_id,
                                       "site": run.result.site, "success": str(run.result.success),
                                       "content_hash": mission.content_hash() if mission is not None else "",
                                       "settings": json.dumps({"specs": [
                                           {"id": s.id, "planner": vars(s.planner), "iterations": s.iterations,
                                            "algorithm": s.algorithm.settings()} for s in run.specs]},
                                           default=str)})
            if mission is not None and mission.source_text is not None:
                w.add_attachment(epoch, epoch, str(mission.source_path.name), "application/yaml",
                                 mission.source_text.encode())
                for ob in mission.mesh_obstacles():
                    p = ob.mesh.resolved_path
                    w.add_attachment(epoch, epoch, f"meshes/{ob.name}{p.suffix}", "model/octet-stream",
                                     p.read_bytes())
            paths = {}
            tf = channel("/tf", "foxglove.FrameTransform")
            for spec in run.specs:
                plan = run.result.plans[spec.id]
                traj = plan.trajectory
                obj_ch = channel(f"/{spec.id}/objectives", "uavplan.Objectives")
                v = next(x for x in data["vehicles"] if x["id"] == spec.id)
                put(obj_ch, epoch, {k: v[k] for k in OBJECTIVES_SCHEMA["properties"]})  # type: ignore[index]
                put(channel(f"/{spec.id}/aging", "uavplan.AgingState"), epoch, finite({
                    "run_id": run.run_id, "serial": v["serial"], "airframe": mission.vehicle(spec.id).airframe
                    if mission is not None else spec.problem.airframe.name, "committed": committed,
                    "before": v["aging_before"], "increment": v["aging_increment"], "after": v["aging_after"],
                    "model": spec.problem.aging.settings(), "airframe_parameters": spec.problem.airframe.to_dict()}))
                ex = plan.extra
                if "pareto" in ex:
                    put(channel(f"/{spec.id}/pareto", "uavplan.ParetoSet"), epoch, {"solutions": ex["pareto"]})
                if "convergence" in ex:
                    cch = channel(f"/{spec.id}/convergence", "uavplan.Convergence")
                    cv = ex["convergence"]
                    for i, (e, g, fs) in enumerate(zip(cv["evaluations"], cv["best_g"], cv["feasible_share"],
                                                       strict=True)):
                        put(cch, epoch + i * 1_000_000, {"evaluations": int(e), "best_g": float(g) if
                                                         math.isfinite(g) else None, "feasible_share": float(fs)})
                if traj is None:
                    continue
                if mission is not None and plan.certified:
                    from .mavlink import Origin, mission_items
                    from .zenoh_io import plan_payload

                    items, _ = mission_items(traj, Origin(*origin))
                    put(channel(f"/{spec.id}/plan", PLAN_SCHEMA_NAME), epoch, plan_payload(
                        site=run.result.site, mission_id=mission.content_hash(), vehicle=spec.id,
                        airframe=mission.vehicle(spec.id).airframe, objectives=v, trajectory=traj, origin=origin,
                        mission_items=items, certified=plan.certified, aging=aging_payload(run.run_id, v)))
                t = np.arange(0.0, traj.t_f + 1e-9, 0.1)
                d = traj.derivatives(t)
                pos, yaw = d[0, :, :3], d[0, :, 3]
                paths[spec.id] = pos
                put(channel(f"/{spec.id}/trajectory", "foxglove.PosesInFrame"), epoch, {
                    "timestamp": _time(epoch), "frame_id": "map",
                    "poses": [_pose(p, float(y)) for p, y in zip(pos, yaw, strict=True)]})
                from uavplan import vehicle_state

                st = vehicle_state(traj.flat_outputs(t), spec.problem.airframe)
                tau = st.rotor_torques_nm
                clear = spec.problem.world.clearance(pos) - spec.problem.safety_radius_m
                from .mavlink import enu_to_ned, yaw_enu_to_ned

                sch = channel(f"/{spec.id}/setpoints", "uavplan.Setpoint")  # 10 Hz here; the .tlog has the full rate
                p_ned, v_ned, a_ned = enu_to_ned(pos), enu_to_ned(d[1, :, :3]), enu_to_ned(d[2, :, :3])
                y_ned = yaw_enu_to_ned(yaw)
                for k, tk in enumerate(t):
                    put(sch, epoch + int(round(tk * 1e9)), {
                        "t_s": float(tk), "position_ned_m": [float(x) for x in p_ned[k]],
                        "velocity_ned_mps": [float(x) for x in v_ned[k]],
                        "acceleration_ned_mps2": [float(x) for x in a_ned[k]], "yaw_ned_rad": float(y_ned[k])})
                mch = channel(f"/{spec.id}/margins", "uavplan.Margins")
                for k, tk in enumerate(t):
                    tn = epoch + int(round(tk * 1e9))
                    put(tf, tn, {"timestamp": _time(tn), "parent_frame_id": "map", "child_frame_id": spec.id,
                                 "translation": dict(zip("xyz", map(float, pos[k]), strict=True)),
                                 "rotation": _quat_yaw(float(yaw[k]))})
                    put(mch, tn, {"t_s": float(tk), "velocity_mps": [float(x) for x in d[1, k, :3]],
                                  "rotor_torques_nm": [float(x) for x in tau[k]],
                                  "v_max_mps": list(spec.problem.v_max_mps),
                                  "tau_max_nm": spec.problem.airframe.tau_max_nm,
                                  "speed_margin_mps": float(np.min(np.asarray(spec.problem.v_max_mps)
                                                                   - np.abs(d[1, k, :3]))),
                                  "torque_margin_nm": float(min(tau[k].min(),
                                                                spec.problem.airframe.tau_max_nm - tau[k].max())),
                                  "clearance_m": float(min(clear[k], 1e6))})
                loc = channel(f"/{spec.id}/location", "foxglove.LocationFix")
                for k in range(0, len(t), 10):
                    lat, lon, alt = pymap3d.enu2geodetic(*pos[k], *origin)
                    tn = epoch + int(round(t[k] * 1e9))
                    put(loc, tn, {"timestamp": _time(tn), "frame_id": "map", "latitude": float(lat),
                                  "longitude": float(lon), "altitude": float(alt),
                                  "position_covariance": [0.0] * 9, "position_covariance_type": 0,
                                  "heading": float((math.pi / 2 - yaw[k]) % (2 * math.pi)),  # clockwise from north
                                  "velocity": dict(zip("xyz", map(float, d[1, k, :3]), strict=True)),
                                  "color": _color(0.9, 0.2, 0.2), "metadata": []})
            put(channel("/scene", "foxglove.SceneUpdate"), epoch, scene_update(run.site.world, paths, epoch))
            put(channel("/fleet/summary", "uavplan.FleetSummary"), epoch, data)
            w.finish()
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_archive(path: Path) -> ArchiveContents:
    """Every channel's messages, metadata and attachments. An unfinished archive (writer killed) is read by a
    linear scan of its complete chunks, with an ArchiveWarning saying so."""
    out = ArchiveContents()
    with open(path, "rb") as fh:
        try:
            reader = make_reader(fh)
            summary = reader.get_summary()
            if summary is None:
                raise McapError("no summary")
            for m in reader.iter_metadata():
                out.metadata[m.name] = dict(m.metadata)
            for a in reader.iter_attachments():
                out.attachments[a.name] = a.data
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                out.schemas[channel.topic] = schema.name if schema else ""
                out.messages.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
            return out
        except (McapError, ValueError, EOFError, OSError, struct.error):  # no usable summary: scan instead
            pass
    # linear scan of whatever is complete
    from mcap.records import Attachment, Channel, Message, Metadata, Schema

    out = ArchiveContents(complete=False)
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int]] = {}
    with open(path, "rb") as fh:
        try:
            for rec in StreamReader(fh, skip_magic=False).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
                elif isinstance(rec, Channel):
                    channels[rec.id] = (rec.topic, rec.schema_id)
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    topic, s = channels[rec.channel_id]
                    out.schemas[topic] = schemas.get(s, "")
                    out.messages.setdefault(topic, []).append((rec.log_time, json.loads(rec.data)))
                elif isinstance(rec, Metadata):
                    out.metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Attachment):
                    out.attachments[rec.name] = rec.data
        except (McapError, ValueError, EOFError, struct.error):  # the torn end of the file: stop there
            pass
    n = sum(len(v) for v in out.messages.values())
    warnings.warn(f"{path}: the archive was not finished (its writer stopped early); recovered {n} messages "
                  f"from its complete chunks", ArchiveWarning, stacklevel=2)
    for v in out.messages.values():
        v.sort(key=lambda m: m[0])
    return out
