"""Partial fleets (``--allow-partial``): the certified vehicles that are separated from each other fly, the
others stay on the ground, each with its reason.

Which vehicles fly: in rank order (priority, then file order), every certified vehicle whose plan keeps its
separation from every vehicle already chosen; conflicts are those of the fleet's final separation certificate.
The chosen set is certified again on its own (:func:`uavplan.fleet.separation.separation`), so it is separated
from each other and from nothing else that flies. The run still counts as failed (exit 1).
"""

from __future__ import annotations

from dataclasses import replace

from .run import FleetRun
from .separation import separation


def grounded_vehicles(run: FleetRun) -> tuple[list[str], dict[str, str]]:
    """(ids that fly in rank order, {id left on the ground: why}) of a run that is not certified as a whole."""
    plans = run.result.plans
    fleet = [t.id for t in run.tasks if plans[t.id].trajectory is not None]  # the certificate's indices
    clash: dict[str, list[tuple[str, float]]] = {}
    for c in run.result.separation.conflicts:
        a, b = fleet[c.i], fleet[c.j]
        clash.setdefault(a, []).append((b, c.shortfall_m))
        clash.setdefault(b, []).append((a, c.shortfall_m))
    ranked = sorted(run.tasks, key=lambda s: (-s.priority, s.index))
    flying: list[str] = []
    grounded: dict[str, str] = {}
    for t in ranked:
        plan = plans[t.id]
        if not plan.certified:
            grounded[t.id] = f"not certified: {plan.message}"
            continue
        hit = [(o, m) for o, m in clash.get(t.id, []) if o in flying]
        if hit:
            o, m = min(hit, key=lambda x: x[1])
            grounded[t.id] = (f"comes {-m:.2f} m too close to {o!r}, which flies (higher rank)"
                              + (f" and {len(hit) - 1} more" if len(hit) > 1 else ""))
            continue
        flying.append(t.id)
    return flying, grounded


def partial_run(run: FleetRun) -> tuple[FleetRun | None, dict[str, str]]:
    """The run restricted to the vehicles that fly (None if none does), and those left on the ground with why."""
    flying, grounded = grounded_vehicles(run)
    if not flying:
        return None, grounded
    keep = set(flying)
    tasks = [t for t in run.tasks if t.id in keep]
    plans = {t.id: run.result.plans[t.id] for t in tasks}
    fleet = [(t.id, traj, t.problem.safety_radius_m) for t in tasks
             if (traj := plans[t.id].trajectory) is not None]
    margin = run.mission.deconfliction.separation_margin_m
    report = separation(fleet, margin, run.site.resolution)
    result = replace(run.result, plans=plans, separation=report,
                     messages=[*run.result.messages, f"partial fleet: {len(tasks)} of {len(run.tasks)} vehicles fly"])
    sub = replace(run, tasks=tasks, result=result)
    if not result.success:  # cannot happen unless the certificate disagrees with itself: fly nothing
        return None, {**grounded, **{v: "the partial fleet's own separation certificate fails" for v in flying}}
    return sub, grounded
