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

from .messages import FLEET_SCHEMA, PLAN_SCHEMA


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
