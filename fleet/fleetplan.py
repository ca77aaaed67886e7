"""From a mission file to certified fleet plans: build the site, pose every vehicle's problem, plan, report."""

from __future__ import annotations

import json
import math
import os
import tempfile
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from uavplan import DecompositionPSO, MissionProblem, PlannerSettings, Weighting
from uavplan.aging import WEAR_STEP, Damage, PhysicalAging, check_serviceable, derate, worn_preference
from uavplan.obstacles import World

from .executor import open_executor, parse_executor
from .orchestrate import (
    FleetResult,
    Progress,
    Site,
    VehicleSpecLite,
    _init_worker,
    build_site,
    check_endpoints,
    plan_fleet,
)
from .world import build_meshes

CERTIFY_DT_S = 0.01  # core certificate (speed, torque, boundary) every 10 ms: <= 2 cm at 2 m/s


@dataclass
class FleetRun:
    mission: Any
    site: Site
    specs: list[VehicleSpecLite]
    result: FleetResult
    seed: int
    workers: int
    wear: dict[str, Damage]
    """Accumulated damage per vehicle id at planning time (from the ledger; zero for a new airframe)."""
    identities: dict[str, str]
    """Ledger serial per vehicle id."""
    run_id: str = field(default_factory=lambda: uuid.uuid4().hex)
    """Identity of this planning run: the ledger counts a run once however often it is recorded."""


def build_mission_site(mission: Any, *, pitch_m: float = 0.15, workers: int = 1) -> Site:
    """The site's World (primitives and meshes, each mesh with its surrogate) and its FCL twin."""
    arrays = mission.meshes()  # read and checked once, when the mission was loaded
    items = [(ob.name, arrays[ob.name][0], arrays[ob.name][1]) for ob in mission.mesh_obstacles()]
    meshes = {m.name: m for m in build_meshes(items, pitch_m=pitch_m, workers=workers)}
    primitives = {o.name: o for o in mission.primitive_obstacles()}
    obstacles = [meshes.get(ob.name) or primitives[ob.name] for ob in mission.obstacles]
    b = mission.site.bounds
    gf = mission.site.geofence
    world = World.of(obstacles, tuple(b.min_enu_m), tuple(b.max_enu_m), None if gf is None else gf.to_core())
    if gf is not None:
        poly = shapely.Polygon(gf.polygon_enu_m)
        floor = gf.floor_m if gf.floor_m is not None else -math.inf
        ceil = gf.ceiling_m if gf.ceiling_m is not None else math.inf
        return build_site(world, poly, floor, ceil)
    return build_site(world)


def vehicle_specs(mission: Any, site: Site, *, seed: int, wear: dict[str, Damage] | None = None
                  ) -> list[VehicleSpecLite]:
    """Each vehicle's problem. ``wear`` (by vehicle id), in steps of WEAR_STEP, derates its airframe and raises
    its aging weight (:func:`uavplan.aging.derate`, :func:`uavplan.aging.worn_preference`); a worn-out airframe
    is refused."""
    wear = wear or {}
    env = mission.environment.to_core()
    pl = mission.planner
    algo = DecompositionPSO(n_particles=pl.particles, n_subproblems=pl.subproblems)
    specs = []
    for i, v in enumerate(mission.vehicles):
        start, goal = v.start_pose_rad(), v.goal_pose_rad()
        check_endpoints(site, v.id, "start", start, v.safety_radius_m)
        check_endpoints(site, v.id, "goal", goal, v.safety_radius_m)
        via = v.via_poses_rad()
        for k, pose in enumerate(via):
            check_endpoints(site, v.id, f"via[{k}]", pose, v.safety_radius_m)
        # samples per candidate: the core's rule from the route's shortest-path bound (PlannerSettings)
        planner = PlannerSettings(method=pl.method, time_law=pl.time_law, n_waypoints=pl.waypoints,
                                  certify_dt_s=CERTIFY_DT_S)
        params = mission.aging_parameters(v.airframe)
        check_serviceable(wear.get(v.id, Damage()), params, mission.identity(v.id))
        worn = wear.get(v.id, Damage()).quantised(WEAR_STEP)
        airframe = derate(mission.airframe(v.airframe), worn, params, serial=mission.identity(v.id))
        weighting = v.weighting_core()
        if worn != Damage():
            weighting = Weighting(preference=worn_preference(weighting.preference, worn),  # type: ignore[arg-type]
                                  alpha=weighting.alpha, beta=weighting.beta, omega=weighting.omega)
        problem = MissionProblem(
            start=start, goal=goal, world=site.world, airframe=airframe,
            safety_radius_m=v.safety_radius_m, v_max_mps=tuple(mission.v_max(v.airframe)), t_max_s=v.t_max_s,
            fixed_altitude=v.fixed_altitude, weighting=weighting, name=v.id, via=via,
            energy_budget_j=v.energy_budget_j, yaw_turns=v.yaw_turns(),
            aging=PhysicalAging(parameters=params, environment=env, wear=worn),
        )
        specs.append(VehicleSpecLite(v.id, i, v.priority, problem, planner, algo, pl.iterations, seed))
    return specs


def run_mission(mission: Any, *, seed: int | None = None, workers: int = 1, progress: Progress | None = None,
                wear: dict[str, Damage] | None = None, cluster: str | None = None) -> FleetRun:
    """Plan a loaded mission; ``wear`` is the accumulated damage by vehicle id (see :func:`vehicle_specs`);
    ``cluster`` is ``local:N`` or a Dask scheduler address (then ``workers`` is 1)."""
    seed = mission.planner.seed if seed is None else seed
    wear = {v.id: (wear or {}).get(v.id, Damage()) for v in mission.vehicles}
    identities = {v.id: mission.identity(v.id) for v in mission.vehicles}
    choice = parse_executor(workers, cluster)
    with open_executor(choice, _init_worker) as ex:  # first: an unreachable cluster fails before any work
        site = build_mission_site(mission, workers=choice.build_workers)
        specs = vehicle_specs(mission, site, seed=seed, wear=wear)
        dc = mission.deconfliction
        result = plan_fleet(site, specs, separation_margin_m=dc.separation_margin_m, max_rounds=dc.max_rounds,
                            progress=progress, site_name=mission.site.name, executor=ex)
    return FleetRun(mission, site, specs, result, seed, ex.report.workers, wear, identities)


def summary(run: FleetRun) -> dict[str, Any]:
    r = run.result
    vehicles = []
    for spec in run.specs:
        p = r.plans[spec.id]
        o = p.objectives
        vehicles.append({
            "id": spec.id, "certified": p.certified, "message": p.message,
            "length_m": o.get("length"), "t_f_s": o.get("time"), "energy": o.get("energy"),
            "harshness": o.get("harshness"), "aging": _exact_f5(p), "aging_surrogate": o.get("aging"),
            "min_clearance_m": None if p.clearance is None else p.clearance.min_clearance_m,
            "nearest_obstacle": None if p.clearance is None else p.clearance.nearest_obstacle,
            "plan_time_s": p.plan_time_s, "evaluations": p.evaluations, "round": p.round,
            "attempts": p.attempts, "attempt_log": p.extra.get("attempts", []), "serial": run.identities[spec.id],
            "tau_max_nm": spec.problem.airframe.tau_max_nm, "aging_increment": _increment(p),
            "aging_before": run.wear[spec.id].to_dict(), "aging_after": _after(run.wear[spec.id], p),
        })
    return {
        "site": r.site, "run_id": run.run_id, "success": r.success, "seed": run.seed, "workers": run.workers,
        "min_separation_margin_m": r.min_separation_m, "closest_pair": r.closest_pair,
        "conflicts_resolved": r.conflicts_resolved, "deconfliction_rounds": r.rounds,
        "timings_s": r.timings_s, "triangles": run.site.n_triangles, "messages": r.messages,
        "vehicles": vehicles,
        "execution": r.execution.to_dict() if r.execution is not None else None,
    }


def _exact_f5(plan: Any) -> float | None:
    a = None if plan.certificate is None else plan.certificate.aging
    return None if a is None else a.f5


def _after(before: Damage, plan: Any) -> dict[str, float] | None:
    """Damage after flying the plan: before + its exact increment (the ledger's figure once committed)."""
    inc = _increment(plan)
    return None if inc is None else (before + Damage.from_dict(inc["damage"])).to_dict()


def ledger_records(run: FleetRun, source: str = "plan") -> list[Any]:
    """One ledger record per certified vehicle of the run."""
    from .ledger import Record

    out = []
    for spec in run.specs:
        plan = run.result.plans[spec.id]
        inc = _increment(plan)
        if inc is None:
            continue
        out.append(Record.from_assessment(
            inc, run_id=run.run_id, serial=run.identities[spec.id], airframe=run.mission.vehicle(spec.id).airframe,
            source=source, site=run.result.site, vehicle=spec.id, mission_hash=run.mission.content_hash()))
    return out


def _increment(plan: Any) -> dict[str, Any] | None:
    """The exact aging figures of a certified plan (damage per component, cycles, energy), or None."""
    a = None if plan.certificate is None else plan.certificate.aging
    return None if a is None or not plan.certified else a.to_dict()


def write_json_atomic(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(data, fh, indent=2, default=_json_default, allow_nan=False)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def finite(x: Any) -> Any:
    """JSON has no inf/nan: map them to None, recursively."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [finite(v) for v in x]
    return x
