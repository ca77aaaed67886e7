"""uavplan's own messages: their JSON Schemas (MCAP channels, Zenoh encodings) and the plan payload.

Every uavplan message is JSON. ``uavplan.Plan/1`` (one certified vehicle plan) is the message ground stations
read over Zenoh and the archive stores on ``/<vehicle>/plan``; its schema ships as ``schemas/uavplan.Plan-1.json``.
The others describe archive channels (``/<vehicle>/objectives``, ``margins``, ``setpoints``, ``pareto``,
``convergence``, ``aging``, ``/fleet/summary``), so Foxglove can plot them by path.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from importlib import resources
from typing import Any

import numpy as np

from uavplan.angles import wrap_angle
from uavplan.frames import Origin
from uavplan.problem import OBJECTIVE_SPECS
from uavplan.trajectory import Trajectory

from .mavlink import MissionItem

PLAN_SCHEMA = "uavplan.Plan/1"
FLEET_SCHEMA = "uavplan.FleetSummary/1"
PLAN_SAMPLE_DT_S = 0.1
"""Spacing of the ENU samples in a plan payload, s."""

_OBJECTIVE_FIELDS = {o.key: {"type": ["number", "null"], "description": o.doc} for o in OBJECTIVE_SPECS}
OBJECTIVES_SCHEMA: dict[str, Any] = {
    "title": "uavplan.Objectives", "type": "object",
    "properties": {**_OBJECTIVE_FIELDS, "min_clearance_m": {"type": ["number", "null"]},
                   "plan_time_s": {"type": ["number", "null"]}},
}
MARGINS_SCHEMA: dict[str, Any] = {
    "title": "uavplan.Margins", "type": "object",
    "properties": {"t_s": {"type": "number"}, "speed_margin_mps": {"type": "number"},
                   "torque_margin_nm": {"type": "number"}, "clearance_m": {"type": "number"},
                   "velocity_mps": {"type": "array", "items": {"type": "number"}},
                   "rotor_torques_nm": {"type": "array", "items": {"type": "number"}},
                   "v_max_mps": {"type": "array", "items": {"type": "number"}}, "tau_max_nm": {"type": "number"}},
}
PARETO_SCHEMA: dict[str, Any] = {"title": "uavplan.ParetoSet", "type": "object"}
SETPOINT_SCHEMA: dict[str, Any] = {
    "title": "uavplan.Setpoint", "type": "object",
    "description": "SET_POSITION_TARGET_LOCAL_NED content: NED position m, velocity m/s, acceleration m/s^2, yaw rad",
    "properties": {"t_s": {"type": "number"}, "position_ned_m": {"type": "array", "items": {"type": "number"}},
                   "velocity_ned_mps": {"type": "array", "items": {"type": "number"}},
                   "acceleration_ned_mps2": {"type": "array", "items": {"type": "number"}},
                   "yaw_ned_rad": {"type": "number"}},
}
CONVERGENCE_SCHEMA: dict[str, Any] = {"title": "uavplan.Convergence", "type": "object",
                                      "properties": {"evaluations": {"type": "integer"}, "best_g": {"type": "number"},
                                                     "feasible_share": {"type": "number"}}}
_DAMAGE = {"type": ["object", "null"], "additionalProperties": {"type": "number"},
           "description": "life fraction per component (arm1..4, bearing1..4, battery, exposure)"}
AGING_SCHEMA: dict[str, Any] = {
    "title": "uavplan.AgingState", "type": "object",
    "description": "an airframe's aging around this run: ledger state before, the plan's exact increment, after",
    "properties": {"run_id": {"type": "string"}, "serial": {"type": "string"}, "airframe": {"type": "string"},
                   "committed": {"type": "boolean"}, "before": _DAMAGE, "after": _DAMAGE,
                   "increment": {"type": ["object", "null"]}, "model": {"type": "object"},
                   "airframe_parameters": {"type": "object"}},
}
SUMMARY_SCHEMA: dict[str, Any] = {"title": "uavplan.FleetSummary", "type": "object"}
CHANNEL_SCHEMAS = (OBJECTIVES_SCHEMA, MARGINS_SCHEMA, SUMMARY_SCHEMA, PARETO_SCHEMA, CONVERGENCE_SCHEMA,
                   SETPOINT_SCHEMA, AGING_SCHEMA)
"""The archive's uavplan.* channel schemas (besides the plan's own)."""


def plan_json_schema() -> dict[str, Any]:
    """The JSON Schema of plan payloads: the one shipped in the package (schemas/uavplan.Plan-1.json), with the
    objectives of :data:`uavplan.problem.OBJECTIVE_SPECS` required in ``objectives``."""
    schema = dict(json.loads(resources.files("uavplan.io").joinpath("schemas", "uavplan.Plan-1.json").read_text()))
    objectives = schema["properties"]["objectives"]
    objectives["required"] = sorted({*objectives.get("required", ()), *_OBJECTIVE_FIELDS})
    objectives["properties"] = {**objectives.get("properties", {}), **_OBJECTIVE_FIELDS}
    return schema


def plan_payload(*, site: str, mission_id: str, vehicle: str, airframe: str, objectives: dict[str, Any],
                 trajectory: Trajectory, origin: Origin, mission_items: Sequence[MissionItem], certified: bool,
                 dt_s: float = PLAN_SAMPLE_DT_S, aging: dict[str, Any] | None = None,
                 exports: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON of one certified plan (``uavplan.Plan/1``): ENU samples every ``dt_s`` (t, x, y, z, yaw), the
    MAVLink mission items (of the certified mission file; none when it is refused), the vehicle's row of the
    fleet summary as its objectives, its predicted aging, and which exports are certified as flown."""
    t = np.arange(0.0, trajectory.t_f + 1e-9, dt_s)
    d = trajectory.derivatives(t)
    d[0, :, 3] = wrap_angle(d[0, :, 3])  # a heading, in (-pi, pi]: the planned turn shows in the samples
    return {
        "schema": PLAN_SCHEMA, "site": site, "mission_id": mission_id, "vehicle": vehicle, "airframe": airframe,
        "certified": certified, "objectives": objectives, "t_f_s": float(trajectory.t_f),
        "origin": {"latitude_deg": origin.latitude_deg, "longitude_deg": origin.longitude_deg,
                   "altitude_amsl_m": origin.altitude_amsl_m},
        "frame": "ENU (x east, y north, z up), m; yaw rad from east towards north, in (-pi, pi]",
        "samples": [[float(t[k]), *map(float, d[0, k, :4])] for k in range(len(t))],
        "mission_items": [{"command": it.command, "frame": it.frame, "params": list(it.params)}
                          for it in mission_items],
        "aging": aging,
        "exports": exports,
    }
