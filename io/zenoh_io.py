"""Plans over Zenoh (eclipse-zenoh 1.x): a safe default session, JSON payloads with a schema version in the
encoding, and a queryable that answers late joiners with the latest plan.

Key expressions: ``uavplan/<site>/<vehicle>/plan`` (encoding ``application/json;uavplan.Plan/1``),
``uavplan/<site>/fleet`` (``application/json;uavplan.FleetSummary/1``).
The default session is a peer that listens on 127.0.0.1 only, with multicast and gossip scouting off (Zenoh's
own default listens on every interface and scouts by multicast).
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Sequence
from typing import Any

import zenoh

PLAN_SCHEMA = "uavplan.Plan/1"
FLEET_SCHEMA = "uavplan.FleetSummary/1"


def plan_json_schema() -> dict[str, Any]:
    """The JSON Schema of plan payloads (shipped in the package as schemas/uavplan.Plan-1.json)."""
    from importlib import resources

    return dict(json.loads(resources.files("uavplan.io").joinpath("schemas", "uavplan.Plan-1.json").read_text()))


def session_config(*, mode: str = "peer", listen: Sequence[str] = ("tcp/127.0.0.1:0",),
                   connect: Sequence[str] = (), config_file: str | None = None) -> zenoh.Config:
    """A Zenoh config: ``config_file`` (a standard JSON5 Zenoh config) passed through unchanged, or the safe
    default: ``mode``, the given endpoints, no multicast or gossip scouting."""
    if config_file is not None:
        return zenoh.Config.from_file(config_file)
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return conf


def plan_key(site: str, vehicle: str) -> str:
    return f"uavplan/{site}/{vehicle}/plan"


class PlanPublisher:
    """Publishes certified plans and keeps the latest per key for a queryable on ``uavplan/<site>/**``."""

    def __init__(self, session: zenoh.Session, site: str) -> None:
        self.session, self.site = session, site
        self._latest: dict[str, tuple[bytes, zenoh.Encoding]] = {}
        self._lock = threading.Lock()
        self._queryable = session.declare_queryable(f"uavplan/{site}/**", self._on_query, complete=True)
        self._publishers: dict[str, zenoh.Publisher] = {}

    def _on_query(self, query: zenoh.Query) -> None:
        ke = zenoh.KeyExpr(str(query.selector.key_expr))
        with self._lock:
            hits = [(k, v) for k, v in self._latest.items() if ke.intersects(zenoh.KeyExpr(k))]
        for k, (payload, enc) in hits:
            query.reply(k, payload, encoding=enc)

    def _put(self, key: str, data: Any, schema: str) -> None:
        payload = json.dumps(data, allow_nan=False).encode()
        enc = zenoh.Encoding.APPLICATION_JSON.with_schema(schema)
        with self._lock:
            self._latest[key] = (payload, enc)
        pub = self._publishers.get(key)
        if pub is None:
            pub = self._publishers[key] = self.session.declare_publisher(
                key, encoding=enc, congestion_control=zenoh.CongestionControl.BLOCK)
        pub.put(payload)

    def publish_plan(self, vehicle: str, payload: dict[str, Any]) -> None:
        self._put(plan_key(self.site, vehicle), payload, PLAN_SCHEMA)

    def publish_fleet(self, summary: dict[str, Any]) -> None:
        self._put(f"uavplan/{self.site}/fleet", summary, FLEET_SCHEMA)

    def close(self) -> None:
        for p in self._publishers.values():
            p.undeclare()
        self._queryable.undeclare()


def wait_for_peers(session: zenoh.Session, n: int = 1, timeout_s: float = 3.0) -> bool:
    """Wait until the session sees n peers or routers (samples put before a link is up are lost)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        info = session.info
        if len(list(info.peers_zid())) + len(list(info.routers_zid())) >= n:
            return True
        time.sleep(0.02)
    return False


def plan_payload(*, site: str, mission_id: str, vehicle: str, airframe: str, objectives: dict[str, Any],
                 trajectory: Any, origin: tuple[float, float, float], mission_items: list[Any],
                 certified: bool, dt_s: float = 0.1, aging: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON of one certified plan: ENU samples every dt_s (t, x, y, z, yaw), the MAVLink items and the
    predicted aging (see :func:`aging_payload`)."""
    import numpy as np

    from uavplan.problem import wrap_angle

    t = np.arange(0.0, trajectory.t_f + 1e-9, dt_s)
    d = trajectory.derivatives(t)
    d[0, :, 3] = wrap_angle(d[0, :, 3])  # a heading, in (-pi, pi]: the planned turn shows in the 10 Hz samples
    return {
        "schema": PLAN_SCHEMA, "site": site, "mission_id": mission_id, "vehicle": vehicle, "airframe": airframe,
        "certified": certified, "objectives": objectives, "t_f_s": float(trajectory.t_f),
        "origin": {"latitude_deg": origin[0], "longitude_deg": origin[1], "altitude_amsl_m": origin[2]},
        "frame": "ENU (x east, y north, z up), m; yaw rad from east towards north, in (-pi, pi]",
        "samples": [[float(t[k]), *map(float, d[0, k, :4])] for k in range(len(t))],
        "mission_items": [{"command": it.command, "frame": it.frame, "params": list(it.params)}
                          for it in mission_items],
        "aging": aging,
    }


def aging_payload(run_id: str, row: dict[str, Any]) -> dict[str, Any] | None:
    """The predicted aging of one vehicle's plan from its fleet-summary row: serial, the exact increment per
    component, f5, and the damage before and after (life fractions)."""
    inc = row.get("aging_increment")
    if inc is None:
        return None
    return {"run_id": run_id, "serial": row["serial"], "predicted_increment": inc["damage"], "f5": inc["f5"],
            "flight_time_s": inc["flight_time_s"], "depth_of_discharge": inc["depth_of_discharge"],
            "before": row["aging_before"], "after": row["aging_after"]}


def publish_run(pub: PlanPublisher, mission: Any, run: Any, data: dict[str, Any]) -> int:
    """Publish every vehicle plan of a certified fleet run and its summary; returns the plans sent."""
    from .mavlink import Origin, mission_items

    o = mission.site.origin
    origin = (o.latitude_deg, o.longitude_deg, o.altitude_amsl_m)
    sent = 0
    for spec in run.specs:
        plan = run.result.plans[spec.id]
        if not plan.certified or plan.trajectory is None:
            continue
        items, _ = mission_items(plan.trajectory, Origin(*origin))
        pub.publish_plan(spec.id, plan_payload(
            site=mission.site.name, mission_id=mission.content_hash(), vehicle=spec.id,
            airframe=mission.vehicle(spec.id).airframe,
            objectives=next(x for x in data["vehicles"] if x["id"] == spec.id), trajectory=plan.trajectory,
            origin=origin, mission_items=items, certified=plan.certified,
            aging=aging_payload(run.run_id, next(x for x in data["vehicles"] if x["id"] == spec.id))))
        sent += 1
    pub.publish_fleet({k: v for k, v in data.items() if k != "exports"})
    return sent
