"""The site every vehicle of a fleet plans in: the world (primitives, meshes with their distance surrogates, the
geofence, which the planner and the certificate both respect: :class:`uavplan.geofence.Geofence`), the checks the
certificate applies (exact FCL clearance; the geofence's own) and the one resolution they run at."""

from __future__ import annotations

import time
from dataclasses import dataclass

from uavplan.checks import StateCheck
from uavplan.obstacles import World
from uavplan.resolution import Resolution

from .collision import FCLClearance, FCLWorld
from .mission import Mission, adapter, mission_meshes
from .world import MeshObstacle, build_meshes

FLEET_RESOLUTION = Resolution(dt_s=0.01)
"""Fleet plans are certified every 10 ms (<= 2 cm at 2 m/s), positions at the clearance step."""


@dataclass
class Site:
    """What every vehicle's problem shares, built once per run and sent once to every worker."""

    world: World
    fcl: FCLWorld
    resolution: Resolution
    surrogate_build_s: float
    n_triangles: int

    @property
    def checks(self) -> tuple[StateCheck, ...]:
        """The certificate's injected state checks at this site: exact clearance (FCL); the world's geofence is
        checked by the core's own :class:`uavplan.certificate.WorldGeofence` (exact polygon and prism distances)."""
        return (FCLClearance(self.fcl),)

    @property
    def bare_world(self) -> World:
        """The world without its obstacles (same flight volume and geofence): what a task carries to a worker."""
        return World.of([], self.world.bounds_min_m, self.world.bounds_max_m, self.world.geofence)


def build_site(world: World, *, resolution: Resolution = FLEET_RESOLUTION) -> Site:
    """The site of ``world`` (its geofence included): its FCL twin (built here) and the resolution of every
    check."""
    t0 = time.perf_counter()
    fw = FCLWorld(world)
    meshes = [o for o in world.obstacles if isinstance(o, MeshObstacle)]
    build = sum(m.build_time_s for m in meshes) + (time.perf_counter() - t0)
    return Site(world=world, fcl=fw, resolution=resolution, surrogate_build_s=build,
                n_triangles=sum(m.n_triangles for m in meshes))


def site_of(mission: Mission, *, pitch_m: float = 0.15, workers: int = 1,
            resolution: Resolution = FLEET_RESOLUTION) -> Site:
    """The site of a mission: primitives and meshes (each with its surrogate, built on ``workers`` processes)
    in file order, the flight volume and the geofence."""
    arrays = mission_meshes(mission)  # read and checked once, when the mission was loaded
    items = [(ob.name, arrays[ob.name][0], arrays[ob.name][1]) for ob in mission.mesh_obstacles()]
    meshes = {m.name: m for m in build_meshes(items, pitch_m=pitch_m, workers=workers)}
    primitives = {o.name: o for o in adapter.primitives(mission)}
    obstacles = [meshes.get(ob.name) or primitives[ob.name] for ob in mission.obstacles]
    b = mission.site.bounds
    gf = mission.site.geofence
    world = World.of(obstacles, tuple(b.min_enu_m), tuple(b.max_enu_m), None if gf is None else adapter.geofence(gf))
    return build_site(world, resolution=resolution)
