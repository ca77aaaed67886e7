"""A live Foxglove view of received plans: a Foxglove WebSocket server (the ``foxglove-sdk`` package) on
127.0.0.1 that streams the scene, every vehicle's trajectory, its pose along the plan and its certified margins.

The messages are the archive's own JSON messages (:mod:`uavplan.io.foxglove`) under the same JSON Schemas
(``schemas/foxglove.*.json``), so the live view and the MCAP archive cannot drift apart. Channels, all in frame
``map`` (ENU, z up):

- ``/scene`` (``foxglove.SceneUpdate``): the obstacles given to the view and every plan's path as a line strip;
- ``/<vehicle>/trajectory`` (``foxglove.PosesInFrame``): the plan's poses every 0.1 s;
- ``/tf`` (``foxglove.FrameTransform``): ``map`` -> ``<vehicle>`` at the plan's pose now on the mission clock
  (``exports.start_at`` of the plan; before it, the start pose; after ``t_f``, the goal pose);
- ``/<vehicle>/margins`` (:data:`LIVE_MARGINS_SCHEMA`): the certified minimum clearance, its binding obstacle,
  the aging figure; the margins' time series (speed, torque, clearance) stays in the archive.

A Foxglove WebSocket server streams messages to subscribers from the moment they subscribe, so the view
re-sends the scene, trajectories and margins every ``static_period_s`` and the poses every ``pose_period_s``.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import foxglove
import numpy as np
from foxglove import Channel, Schema

from uavplan.obstacles import Obstacle

from . import foxglove as fx

Array = np.ndarray
LIVE_MARGINS_SCHEMA: dict[str, Any] = {
    "title": "uavplan.PlanMargins", "type": "object",
    "description": "the certified margins of one plan: minimum clearance (m) and its obstacle, aging (f5)",
    "properties": {"vehicle": {"type": "string"}, "certified": {"type": "boolean"},
                   "min_clearance_m": {"type": ["number", "null"]}, "nearest_obstacle": {"type": ["string", "null"]},
                   "aging": {"type": ["number", "null"]}, "t_f_s": {"type": "number"}},
    "required": ["vehicle", "certified", "min_clearance_m", "t_f_s"],
}
DEFAULT_PORT = 8765
"""Foxglove's default WebSocket port (the app's default connection string ws://localhost:8765)."""


@dataclass(frozen=True)
class _Plan:
    t_s: Array
    """(n,) s from the plan's t = 0."""
    pos_m: Array
    """(n, 3) ENU, m."""
    yaw_rad: Array
    start_ns: int | None
    """The mission start (t = 0) in ns since the epoch, if the plan says."""
    margins: dict[str, Any]


def _plan_of(payload: Mapping[str, Any]) -> _Plan:
    s = np.asarray(payload["samples"], dtype=float).reshape(-1, 5)
    start = (payload.get("exports") or {}).get("start_at")
    start_ns = None if not start else int(datetime.fromisoformat(start.replace("Z", "+00:00")).timestamp()) * 10**9
    o = payload.get("objectives") or {}
    margins = {"vehicle": str(payload["vehicle"]), "certified": bool(payload.get("certified")),
               "min_clearance_m": o.get("min_clearance_m"), "nearest_obstacle": o.get("nearest_obstacle"),
               "aging": o.get("aging"), "t_f_s": float(payload.get("t_f_s", s[-1, 0] if len(s) else 0.0))}
    return _Plan(s[:, 0], s[:, 1:4], s[:, 4], start_ns, margins)


class LiveView:
    """A Foxglove WebSocket server on ``host``:``port`` (0: a free port) showing every plan given to
    :meth:`add_plan` (a ``uavplan.Plan/1`` payload) among ``obstacles``."""

    def __init__(self, *, host: str = "127.0.0.1", port: int = DEFAULT_PORT, obstacles: Sequence[Obstacle] = (),
                 z_span_m: tuple[float, float] = (0.0, 10.0), pose_period_s: float = 0.1,
                 static_period_s: float = 1.0) -> None:
        self.obstacles, self.z_span_m = tuple(obstacles), z_span_m
        self.pose_period_s, self.static_period_s = pose_period_s, static_period_s
        self.context = foxglove.Context()
        self.server = foxglove.start_server(name="uavplan", host=host, port=port, context=self.context)
        self._channels: dict[str, Channel] = {}
        self._plans: dict[str, _Plan] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="uavplan-foxglove", daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        return int(self.server.port)

    def _channel(self, topic: str, schema_name: str) -> Channel:
        ch = self._channels.get(topic)
        if ch is None:
            data = (json.dumps(LIVE_MARGINS_SCHEMA).encode() if schema_name == LIVE_MARGINS_SCHEMA["title"]
                    else fx.schema(schema_name))
            ch = self._channels[topic] = Channel(topic, schema=Schema(name=schema_name, encoding="jsonschema",
                                                                      data=data),
                                                 message_encoding="json", context=self.context)
        return ch

    def add_plan(self, payload: Mapping[str, Any]) -> None:
        """Show one plan (the latest per vehicle wins)."""
        plan = _plan_of(payload)
        with self._lock:
            self._plans[plan.margins["vehicle"]] = plan
        self._send_static(time.time_ns())

    def _send_static(self, now_ns: int) -> None:
        with self._lock:
            plans = dict(self._plans)
            self._channel("/scene", "foxglove.SceneUpdate").log(
                fx.scene_update(self.obstacles, {v: p.pos_m for v, p in plans.items()}, now_ns,
                                z_span_m=self.z_span_m), log_time=now_ns)
            for vid, p in plans.items():
                self._channel(f"/{vid}/trajectory", "foxglove.PosesInFrame").log(
                    fx.poses_in_frame(now_ns, p.pos_m, p.yaw_rad), log_time=now_ns)
                self._channel(f"/{vid}/margins", LIVE_MARGINS_SCHEMA["title"]).log(p.margins, log_time=now_ns)

    def _send_poses(self, now_ns: int) -> None:
        with self._lock:
            plans = dict(self._plans)
            if not plans:
                return
            tf = self._channel("/tf", "foxglove.FrameTransform")
            for vid, p in plans.items():
                t = 0.0 if p.start_ns is None else (now_ns - p.start_ns) * 1e-9
                t = min(max(t, float(p.t_s[0])), float(p.t_s[-1]))
                pos = [float(np.interp(t, p.t_s, p.pos_m[:, i])) for i in range(3)]
                k = int(np.searchsorted(p.t_s, t, side="right")) - 1
                tf.log(fx.frame_transform(now_ns, vid, pos, float(p.yaw_rad[max(k, 0)])), log_time=now_ns)

    def _run(self) -> None:
        last_static = time.monotonic()
        while not self._stop.wait(self.pose_period_s):
            now_ns = time.time_ns()
            self._send_poses(now_ns)
            if time.monotonic() - last_static >= self.static_period_s:
                last_static = time.monotonic()
                self._send_static(now_ns)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.server.stop()


def layout(vehicles: Sequence[str]) -> str:
    """The Foxglove layout of the live view (and of an archive) for ``vehicles``, built with the SDK's
    ``foxglove.layouts``: a 3D panel in frame ``map`` showing ``/scene``, each ``/<vehicle>/trajectory`` and the
    vehicles' frames, beside the margins of each vehicle as a table. ``io/layouts/uavplan-live.json`` is this
    layout for the bundled site's five vehicles."""
    import foxglove.layouts as fl

    topics: dict[str, Any] = {"/scene": fl.BaseRendererSceneUpdateTopicSettings(visible=True)}
    for v in vehicles:
        topics[f"/{v}/trajectory"] = fl.BaseRendererPosesTopicSettings(visible=True, type="line", line_width=0.1)
    three_d = fl.ThreeDeePanel(title="site (ENU, z up)", config=fl.ThreeDeeConfig(
        follow_tf=fx.FRAME, topics=topics, layers={"grid": fl.BaseRendererGridLayerSettings()}))
    tables = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(content=fl.TablePanel(title=f"{v} margins", config=fl.TableConfig(topic_path=f"/{v}/margins")))
        for v in vehicles])
    return fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=three_d), fl.SplitItem(proportion=1, content=tables)])).to_json()
