"""Rules of a mission file across its sections: unique names, known airframes, one physical vehicle per serial,
every start, via and goal inside the flight volume and the geofence."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .errortext import FieldErrors
from .fields import fmt
from .identity import serial_of
from .vehicles import BUILTIN_AIRFRAME, PoseSpec
from .yamlmap import Loc

if TYPE_CHECKING:
    from .model import Mission


def check_mission(m: Mission) -> None:
    """Raise :class:`FieldErrors` naming every rule the mission breaks (at the field that breaks it)."""
    errors: list[tuple[Loc, str]] = []

    def unique(section: str, key: str, values: list[str], what: str) -> None:
        first: dict[str, int] = {}
        for i, v in enumerate(values):
            if v in first:
                errors.append(((section, i, key), f"duplicate {what} {v!r} (first used by "
                                                  f"{section}[{first[v]}])"))
            else:
                first[v] = i

    names = [a.name for a in m.airframes]
    for i, n in enumerate(names):
        if n == BUILTIN_AIRFRAME:
            errors.append((("airframes", i, "name"), f"{BUILTIN_AIRFRAME!r} is the built-in Table 1 airframe "
                                                     f"and may not be redefined; choose another name"))
    unique("airframes", "name", names, "airframe name")
    unique("vehicles", "id", [v.id for v in m.vehicles], "vehicle id")
    unique("obstacles", "name", [o.name for o in m.obstacles], "obstacle name")

    known = [BUILTIN_AIRFRAME, *names]
    users: dict[str, list[int]] = {}
    for i, v in enumerate(m.vehicles):
        users.setdefault(v.airframe, []).append(i)
    for a in m.airframes:
        shared = [i for i in users.get(a.name, []) if m.vehicles[i].serial is None]
        if a.serial is not None and len(shared) > 1:
            ids = ", ".join(m.vehicles[i].id for i in shared)
            errors.append((("vehicles", shared[1], "serial"), f"airframe {a.name!r} has serial {a.serial!r}, "
                           f"which names one physical vehicle, but vehicles {ids} would all fly it: give each "
                           f"vehicle its own serial"))
    bounds, fence = m.site.bounds, m.site.geofence
    for i, v in enumerate(m.vehicles):
        if v.airframe not in known:
            errors.append((("vehicles", i, "airframe"), f"unknown airframe {v.airframe!r} (defined: "
                                                        f"{', '.join(known)})"))
        points: list[tuple[str, Loc, PoseSpec]] = [("start", ("start",), v.start), ("goal", ("goal",), v.goal)]
        points += [(f"via[{j}]", ("via", j), p) for j, p in enumerate(v.via)]
        for label, loc, pose in points:
            here: Loc = ("vehicles", i, *loc, "position_m")
            p = pose.position_m
            if not bounds.contains(p):
                axes = [f"{a} in [{lo:g}, {hi:g}]" for a, x, lo, hi in
                        zip("xyz", p, bounds.min_enu_m, bounds.max_enu_m, strict=True) if not lo <= x <= hi]
                errors.append((here, f"{label} {fmt(p)} m lies outside site.bounds: must have "
                                     f"{' and '.join(axes)} m"))
            elif fence is not None:
                why = fence.violation(p)
                if why is not None:
                    errors.append((here, f"{label} {fmt(p)} m {why}"))
    sysids = [str(v.mavlink_system_id) for v in m.vehicles if v.mavlink_system_id is not None]
    if len(set(sysids)) < len(sysids):
        unique("vehicles", "mavlink_system_id", [str(v.mavlink_system_id) if v.mavlink_system_id is not None
                                                 else f"<auto {i}>" for i, v in enumerate(m.vehicles)],
               "MAVLink system id")
    if not errors:
        unique("vehicles", "serial", [serial_of(m, v.id) for v in m.vehicles], "serial")
    if errors:
        raise FieldErrors(errors)
