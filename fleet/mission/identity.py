"""Identity of a mission and of the airframes it flies: the content hash of the file and its meshes, and the
serial under which each vehicle's airframe accumulates damage in the aging ledger, and its MAVLink system id."""

from __future__ import annotations

import hashlib
import json
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .model import Mission


def serial_of(m: Mission, vehicle_id: str) -> str:
    """The serial that identifies this vehicle's airframe in the aging ledger: the vehicle's own, else its
    airframe's, else '<site>/<vehicle id>'."""
    v = m.vehicle(vehicle_id)
    if v.serial is not None:
        return v.serial
    spec = m.airframe_spec(v.airframe)
    if spec is not None and spec.serial is not None:
        return spec.serial
    return f"{m.site.name}/{v.id}"


def system_ids(m: Mission) -> dict[str, int]:
    """Each vehicle's MAVLink system id: its own ``mavlink_system_id``, else the smallest id from its position
    in the file (1, 2, ...) on that no other vehicle takes. Unique (the file's rules refuse a repeated id)."""
    taken = {v.mavlink_system_id for v in m.vehicles if v.mavlink_system_id is not None}
    out: dict[str, int] = {}
    nxt = 1
    for v in m.vehicles:
        if v.mavlink_system_id is not None:
            out[v.id] = v.mavlink_system_id
            continue
        while nxt in taken:
            nxt += 1
        out[v.id] = nxt
        taken.add(nxt)
    return out


def mission_hash(m: Mission, main: bytes | None = None) -> str:
    """sha256 (hex) of the mission file's bytes ``main`` (default: the mission's canonical JSON) and every
    referenced mesh file's bytes, in file order.

    Each part is framed by its length (and mesh parts by the obstacle name) so that no two different inputs
    concatenate alike."""
    if main is None:
        main = json.dumps(m.model_dump(mode="json"), sort_keys=True, separators=(",", ":")).encode()
    h = hashlib.sha256()
    h.update(b"uavplan-mission\0%d\0" % len(main))
    h.update(main)
    for o in m.obstacles:
        if o.mesh is not None:
            data = o.mesh.resolved_path.read_bytes()
            h.update(b"\0mesh\0%s\0%d\0" % (o.name.encode(), len(data)))
            h.update(data)
    return h.hexdigest()
