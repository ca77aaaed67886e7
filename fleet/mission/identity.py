"""Identity of a mission and of the airframes it flies: the content hash of the file and its meshes, and the
serial under which each vehicle's airframe accumulates damage in the aging ledger, and its MAVLink system id."""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

from .obstacles import ObstacleSpec
from .vehicles import AirframeSpec, VehicleSpec


def serial_of(site: str, vehicle: VehicleSpec, airframe: AirframeSpec | None) -> str:
    """The serial that identifies a vehicle's airframe in the aging ledger: the vehicle's own, else its
    airframe's (``airframe``: its section, None for the built-in one), else '<site>/<vehicle id>'."""
    if vehicle.serial is not None:
        return vehicle.serial
    if airframe is not None and airframe.serial is not None:
        return airframe.serial
    return f"{site}/{vehicle.id}"


MAX_SYSTEM_ID = 254
"""Vehicle system ids of one MAVLink network: 1 .. 254 (255 is the ground station's by convention)."""


def system_ids(vehicles: Sequence[VehicleSpec]) -> dict[str, int]:
    """Each vehicle's MAVLink system id: its own ``mavlink_system_id``, else the next id in file order (1, 2,
    ...) that no vehicle takes by its own. A fleet larger than one MAVLink network (254 vehicles) takes the free
    ids again from the smallest for every further 254 or so vehicles: vehicles that share an id must fly on
    different MAVLink networks (links, radios or ROS domains), as any fleet that size does. The ids a file
    gives are unique (the file's rules refuse a repeated one)."""
    taken = {v.mavlink_system_id for v in vehicles if v.mavlink_system_id is not None}
    free = [i for i in range(1, MAX_SYSTEM_ID + 1) if i not in taken] or list(range(1, MAX_SYSTEM_ID + 1))
    out: dict[str, int] = {}
    k = 0
    for v in vehicles:
        if v.mavlink_system_id is not None:
            out[v.id] = v.mavlink_system_id
        else:
            out[v.id] = free[k % len(free)]
            k += 1
    return out


def mission_hash(main: bytes, obstacles: Sequence[ObstacleSpec]) -> str:
    """sha256 (hex) of the mission file's bytes ``main`` (or a mission's canonical JSON) and every referenced
    mesh file's bytes, in file order.

    Each part is framed by its length (and mesh parts by the obstacle name) so that no two different inputs
    concatenate alike."""
    h = hashlib.sha256()
    h.update(b"uavplan-mission\0%d\0" % len(main))
    h.update(main)
    for o in obstacles:
        if o.mesh is not None:
            data = o.mesh.resolved_path.read_bytes()
            h.update(b"\0mesh\0%s\0%d\0" % (o.name.encode(), len(data)))
            h.update(data)
    return h.hexdigest()
