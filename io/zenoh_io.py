"""Plans over Zenoh (eclipse-zenoh 1.x): the loopback rendezvous, JSON payloads with a schema version in the
encoding, zenoh-ext advanced publishers (a cache for late joiners, timestamps, sample-miss detection), and a
queryable that answers plain ``get`` with the latest plan of every vehicle.

Key expressions: ``uavplan/<site>/<vehicle>/plan`` (encoding ``application/json;uavplan.Plan/1``),
``uavplan/<site>/fleet`` (``application/json;uavplan.FleetSummary/1``); the planner service's requests on
:func:`request_key`, a verbatim ``@planner`` chunk that no wildcard over the plans (``uavplan/<site>/**``) can
match.

Default rendezvous, on 127.0.0.1 only, no scouting (neither multicast nor gossip), no config file:
``serve`` and ``watch`` host a Zenoh router on :data:`RENDEZVOUS` (7457; 7447 is the port of ``zenohd``) and
connect it to a ``zenohd`` on :data:`ROUTER` when one runs; if another ``serve``/``watch`` already hosts it, they
join it as clients. ``plan`` joins as a client of :data:`RENDEZVOUS`, else of :data:`ROUTER`; with neither
running it publishes to nobody, and says so.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import zenoh
import zenoh.ext as zx

from .endpoints import RENDEZVOUS, ROUTER
from .endpoints import RENDEZVOUS_PORT as RENDEZVOUS_PORT  # re-exported: the endpoints live in a module without imports
from .messages import FLEET_SCHEMA, PLAN_SCHEMA

MATCH_WAIT_S = 1.0
"""How long a new publisher waits for Zenoh's matching status before its first put, s (a client learns of
remote subscribers a few ms after declaring)."""


def plan_key(site: str, vehicle: str) -> str:
    return f"uavplan/{site}/{vehicle}/plan"


def fleet_key(site: str) -> str:
    return f"uavplan/{site}/fleet"


def plans_selector(site: str | None = None) -> str:
    """Every vehicle's plan of ``site`` (of every site with None)."""
    return f"uavplan/{site or '*'}/*/plan"


def request_key(site: str) -> str:
    """The planner service's request queryable: ``uavplan/<site>/@planner/request``. ``@planner`` is a verbatim
    chunk: ``*`` and ``**`` never match it, so a wildcard query over a site's plans never reaches the planner."""
    return f"uavplan/{site}/@planner/request"


def planner_token(site: str) -> str:
    """The liveliness token of a running planner service."""
    return f"uavplan/{site}/planner"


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


def open_rendezvous(*, host: bool, rendezvous: str = RENDEZVOUS,
                    router: str | None = ROUTER) -> tuple[zenoh.Session, str]:
    """A session on the default loopback rendezvous and one line saying how it got there.

    ``host`` (``serve``, ``watch``): a router listening on ``rendezvous`` and connected to ``router`` (retried in
    the background while none runs); if ``rendezvous`` is taken, a client of it. Otherwise (``plan``): a client
    of ``rendezvous`` or ``router``, whichever answers first; with neither, a session linked to nobody."""
    ends = [rendezvous, *([router] if router else [])]
    if host:
        try:
            return (zenoh.open(session_config(mode="router", listen=[rendezvous], connect=ends[1:])),
                    f"hosting the rendezvous on {rendezvous}")
        except zenoh.ZError as exc:
            if "in use" not in str(exc).lower():
                raise
    try:
        s = zenoh.open(session_config(mode="client", listen=[], connect=ends))
        return s, f"joined {' or '.join(ends)} as a client"
    except zenoh.ZError:
        return (zenoh.open(session_config(listen=[], connect=[])),
                f"no uavplan rendezvous ({rendezvous}) or Zenoh router ({router}) on this machine")


@dataclass
class _Key:
    """One key's advanced publisher and its matching probe (a plain publisher towards remote subscribers only)."""

    pub: zx.AdvancedPublisher
    probe: zenoh.Publisher


class PlanPublisher:
    """Publishes plans through zenoh-ext advanced publishers (a cache of the latest sample per key for
    ``AdvancedSubscriber`` history, explicit timestamps, sample-miss detection with a sporadic heartbeat,
    publisher detection) and keeps the latest per key for a plain queryable on ``uavplan/<site>/**``.

    With ``store``, it also keeps the latest plan and fleet summary of the site published by other sessions (a
    one-shot ``plan``), so plain ``get`` finds them after their publisher has exited.

    ``sent`` counts the plans put; ``matched`` those that had a remote subscriber (Zenoh's matching status, a
    yes/no per publisher: Zenoh does not say how many subscribers there are); ``via`` says how the session
    reached others (for the console)."""

    def __init__(self, session: zenoh.Session, site: str, *, store: bool = False,
                 match_wait_s: float = MATCH_WAIT_S, via: str = "") -> None:
        self.session, self.site, self.match_wait_s, self.via = session, site, match_wait_s, via
        self.sent = self.matched = 0
        self._latest: dict[str, tuple[bytes, zenoh.Encoding, zenoh.Timestamp | None]] = {}
        self._lock = threading.Lock()
        self._keys: dict[str, _Key] = {}
        self._unmatched_once = False
        self._queryable = session.declare_queryable(f"uavplan/{site}/**", self._on_query, complete=True)
        self._store = None if not store else [
            session.declare_subscriber(k, self._adopt, allowed_origin=zenoh.Locality.REMOTE)
            for k in (plans_selector(site), fleet_key(site))]

    def _adopt(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            with self._lock:
                self._latest[str(sample.key_expr)] = (sample.payload.to_bytes(), sample.encoding, sample.timestamp)

    def _on_query(self, query: zenoh.Query) -> None:
        ke = zenoh.KeyExpr(str(query.selector.key_expr))
        with self._lock:
            hits = [(k, v) for k, v in self._latest.items() if ke.intersects(zenoh.KeyExpr(k))]
        for k, (payload, enc, ts) in hits:
            query.reply(k, payload, encoding=enc, timestamp=ts)

    def _declare(self, key: str, enc: zenoh.Encoding) -> _Key:
        pub = zx.declare_advanced_publisher(
            self.session, key, encoding=enc, congestion_control=zenoh.CongestionControl.BLOCK,
            cache=zx.CacheConfig(1), publisher_detection=True,
            sample_miss_detection=zx.MissDetectionConfig(heartbeat=None, sporadic_heartbeat=1.0))
        probe = self.session.declare_publisher(key, allowed_destination=zenoh.Locality.REMOTE)
        return _Key(pub, probe)

    def _matching(self, k: _Key) -> bool:
        # after one key found nobody in the full wait, the others only look briefly
        wait = self.match_wait_s * (0.2 if self._unmatched_once else 1.0)
        end = time.monotonic() + wait
        while not _matching(k.probe):
            if time.monotonic() >= end:
                self._unmatched_once = True
                return False
            time.sleep(0.005)
        return True

    def _put(self, key: str, data: Any, schema: str) -> bool:
        payload = json.dumps(data, allow_nan=False).encode()
        enc = zenoh.Encoding.APPLICATION_JSON.with_schema(schema)
        ts = self.session.new_timestamp()
        with self._lock:
            self._latest[key] = (payload, enc, ts)
        k = self._keys.get(key)
        if k is None:
            k = self._keys[key] = self._declare(key, enc)
        matched = self._matching(k)
        k.pub.put(payload, timestamp=ts)
        return matched

    def publish_plan(self, vehicle: str, payload: dict[str, Any]) -> bool:
        """Publish one plan; True if a remote subscriber matched its key."""
        matched = self._put(plan_key(self.site, vehicle), payload, PLAN_SCHEMA)
        self.sent += 1
        self.matched += matched
        return matched

    def publish_fleet(self, summary: dict[str, Any]) -> bool:
        return self._put(fleet_key(self.site), summary, FLEET_SCHEMA)

    def close(self) -> None:
        for k in self._keys.values():
            k.probe.undeclare()
            k.pub.undeclare()
        for s in self._store or ():
            s.undeclare()
        self._queryable.undeclare()


def _matching(pub: zenoh.Publisher) -> bool:
    """Zenoh's matching status of a publisher (a ``MatchingStatus`` at run time, typed ``bool`` in the stubs)."""
    status = pub.matching_status
    return bool(getattr(status, "matching", status))


def wait_for_peers(session: zenoh.Session, n: int = 1, timeout_s: float = 3.0) -> bool:
    """Wait until the session sees n peers or routers (samples put before a link is up are lost)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        info = session.info
        if len(list(info.peers_zid())) + len(list(info.routers_zid())) >= n:
            return True
        time.sleep(0.02)
    return False
