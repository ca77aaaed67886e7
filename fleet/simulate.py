"""Fly a run's exports in a multirotor simulator before flying them for real: every vehicle's setpoint stream
(``<id>.tlog``) and its waypoint mission (``<id>.plan``) as flown, all vehicles on one mission clock.

The simulator is rotorpy's (https://github.com/spencerfolk/rotorpy): its rigid-body quadrotor
(:class:`rotorpy.vehicles.multirotor.Multirotor`, motor lag, rotor speeds clipped to the airframe's range) under
its geometric SE(3) tracking controller (:class:`rotorpy.controllers.quadrotor_control.SE3Control`), with the
vehicle parameters built from the mission's :class:`uavplan.airframe.Airframe` ('+' rotors at the arm length,
thrust and drag coefficients, inertia, the largest rotor speed from tau_max; no aerodynamic drag, which the
airframe does not describe). What it is told to fly:

- **setpoint stream**: the stream's SET_POSITION_TARGET_LOCAL_NED positions, velocities and accelerations (NED
  about the site origin, read back from the file with pymavlink), on the stream's own clock;
- **mission**: a waypoint navigator reading the ``.plan``'s items as an autopilot does (PX4 flavour): take-off
  climb, NAV_DELAY, each leg at its DO_CHANGE_SPEED with ramps at the model's acceleration, braking for stops,
  and a waypoint counted as reached only once the *simulated* vehicle is within its acceptance radius; then the
  landing. Its missions all start at the fleet's launch time (summary.json: ``flown.launch_s``).

Reported per vehicle and scenario: tracking error (simulated position against what it was told to fly), the
flown clearance (exact FCL distance minus the vehicle's full safety radius) and, per pair, the flown separation
(centre distance minus the mission's required r_i + r_j + margin). A negative clearance or separation is a
violation.
"""

from __future__ import annotations

import json
import math
import tempfile
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml
from numpy.typing import NDArray

from uavplan.airframe import Airframe
from uavplan.autopilot import AutopilotModel, fly
from uavplan.frames import Origin
from uavplan.io.archive import read_archive
from uavplan.io.mavlink import MAV_CMD_NAV_WAYPOINT, mission_from_items, read_plan, read_setpoints, read_waypoints

from .errors import SimulationError

if TYPE_CHECKING:
    from .mission import Mission
    from .site import Site

Array = NDArray[np.float64]
CONTROL_DT_S = 0.01
"""Control and logging step of the simulation, s (100 Hz)."""
MOTOR_TIME_CONSTANT_S = 0.02
"""First-order motor lag, s (small BLDC drives: 10-30 ms); the airframe does not give one."""
POSITION_GAINS = (np.array([2.0, 2.0, 4.0]), np.array([2.5, 2.5, 4.0]))
"""(kp, kd) of the SE(3) controller's position loop, 1/s^2 and 1/s: gentle enough for the Table 1 airframe's
torque authority (thrust/weight 1.31, inertia 10x the usual)."""
ATTITUDE_GAINS = (60.0, 15.0)
"""(kp, kd) of its attitude loop, 1/s^2 and 1/s."""
JERK_MPS3 = 4.0
"""Jerk limit of the navigator's speed changes by default, m/s^3 (autopilots shape their speed changes as
S-curves: PX4 MPC_JERK_AUTO, ArduPilot WPNAV_JERK); the navigator takes the model's (``jerk_mps3``, this by
default). The model's constant-acceleration ramps lead these by about a / (2 j), which its timing allowance
covers."""
SPEED_GAIN = 8.0
STOP_CREEP_MPS = 0.2
"""The least speed of the last centimetres of a stop, m/s (capped by the leg's commanded speed, so a slow final
leg is not flown early)."""
BRAKE_SHARE = 1.0
"""The navigator brakes for a stop at this share of the model's acceleration (below 1 it arrives later and
overshoots less)."""
"""Gain of the navigator's speed loop, 1/s: the acceleration it asks for is this times the speed error."""


def rotorpy_parameters(af: Airframe, *, motor_time_constant_s: float = MOTOR_TIME_CONSTANT_S) -> dict[str, Any]:
    """rotorpy's ``quad_params`` for an airframe: '+' rotors (1 at +x, 2 at +y, 3 at -x, 4 at -y, spinning so
    that the yaw torque is d/b (f1 - f2 + f3 - f4), as :mod:`uavplan.flatness`), rotor speeds in
    [0, sqrt(tau_max / d)] rad/s, no frame or rotor drag."""
    arm = af.arm_m
    return {
        "mass": af.mass_kg, "Ixx": af.ixx_kg_m2, "Iyy": af.iyy_kg_m2, "Izz": af.izz_kg_m2,
        "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0, "num_rotors": 4, "rotor_radius": 0.1,
        "rotor_pos": {"r1": np.array([arm, 0.0, 0.0]), "r2": np.array([0.0, arm, 0.0]),
                      "r3": np.array([-arm, 0.0, 0.0]), "r4": np.array([0.0, -arm, 0.0])},
        "rotor_directions": np.array([1, -1, 1, -1]), "rI": np.zeros(3),
        "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0,
        "k_eta": af.thrust_coef_ns2, "k_m": af.drag_coef_nms2, "k_d": 0.0, "k_z": 0.0, "k_h": 0.0, "k_flap": 0.0,
        "tau_m": motor_time_constant_s, "rotor_speed_min": 0.0,
        "rotor_speed_max": math.sqrt(af.tau_max_nm / af.drag_coef_nms2), "motor_noise_std": 0.0,
        "kp_att": ATTITUDE_GAINS[0], "kd_att": ATTITUDE_GAINS[1],
    }


Reference = Callable[[float, Array], tuple[Array, Array, Array, float]]
"""(mission time s, simulated position) -> (position, velocity, acceleration (3,) ENU, yaw rad) to track."""


def fly_reference(af: Airframe, reference: Reference, times_s: Array, start_m: Array) -> tuple[Array, Array]:
    """Simulate one vehicle tracking ``reference`` over ``times_s`` (uniform, CONTROL_DT_S apart), from rest at
    ``start_m``; returns the simulated positions (T, 3) m and the positions it was told to be at (T, 3)."""
    try:
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError:  # pragma: no cover - the sim extra is part of test and dev
        raise SimulationError("simulate needs rotorpy: pip install 'uavplan[sim]'") from None
    params = rotorpy_parameters(af)
    hover = math.sqrt(af.mass_kg * 9.81 / 4 / af.thrust_coef_ns2)  # rotorpy's own g
    state = {"x": np.asarray(start_m, float).copy(), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]),
             "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, hover)}
    vehicle = Multirotor(params, initial_state=state, aero=False, integrator_kwargs={"method": "RK23"})
    control = SE3Control(params)
    control.kp_pos, control.kd_pos = POSITION_GAINS
    out = np.empty((len(times_s), 3))
    told = np.empty((len(times_s), 3))
    zero = np.zeros(3)
    for k, t in enumerate(times_s):
        out[k] = state["x"]
        p, v, a, yaw = reference(float(t), state["x"])
        told[k] = p
        flat = {"x": p, "x_dot": v, "x_ddot": a, "x_dddot": zero, "x_ddddot": zero, "yaw": yaw, "yaw_dot": 0.0}
        state = vehicle.step(state, control.update(float(t), state, flat), CONTROL_DT_S)
    return out, told


def _fly(job: tuple[Airframe, Reference, Array, Array]) -> tuple[Array, Array]:
    return fly_reference(*job)


class StreamReference:
    """The reference of a setpoint stream read back from its file: linear between its setpoints, on the
    mission clock (``start_at_s`` UTC seconds is t = 0), holding the first and last setpoint outside it."""

    def __init__(self, path: Path, start_at_s: float) -> None:
        t, p, v, a = read_setpoints(path)
        self.t = t - start_at_s
        self.enu = [np.column_stack([x[:, 1], x[:, 0], -x[:, 2]]) for x in (p, v, a)]  # NED -> ENU

    @property
    def first(self) -> Array:
        return self.enu[0][0]

    def __call__(self, tt: float, _: Array) -> tuple[Array, Array, Array, float]:
        t = self.t
        i = int(np.clip(np.searchsorted(t, tt) - 1, 0, len(t) - 2))
        f = float(np.clip((tt - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0)) if len(t) > 1 else 0.0
        pos, vel, acc = ((1 - f) * x[i] + f * x[i + 1] for x in self.enu)
        if tt < t[0] or tt > t[-1]:
            return pos, np.zeros(3), np.zeros(3), 0.0
        return pos, vel, acc, 0.0


class Navigator:
    """A waypoint navigator as an autopilot runs a mission (see the module docstring): an along-track target
    that moves at the leg's commanded speed, ramping at the model's acceleration with the jerk limited to
    JERK_MPS3 (an S-curve), braking for stops, and waits
    at a waypoint until the vehicle is within the acceptance radius."""

    def __init__(self, path: Path, origin: Origin, model: AutopilotModel, launch_s: float, start_at_s: float
                 ) -> None:
        items, _ = read_plan(path) if path.suffix == ".plan" else read_waypoints(path)
        mission, delay = mission_from_items(items, origin)
        self.mission, self.model, self.launch_s = mission, model, launch_s
        self.jerk = model.jerk_mps3  # the autopilot's own jerk limit, set to the model's
        self.radius = next((float(it.params[1]) for it in items if it.command == MAV_CMD_NAV_WAYPOINT),
                           model.acceptance_radius_m)
        wp = mission.waypoints_m
        ground = np.array([wp[0, 0], wp[0, 1], model.ground_z_m])
        land = np.array([wp[-1, 0], wp[-1, 1], model.ground_z_m])
        self.points = np.vstack([ground, wp, land])
        # per leg: commanded speed, stop at its end?, hold after it
        self.speeds = [model.takeoff_speed_mps, *map(float, mission.speeds_mps), model.landing_speed_mps]
        self.stops = [True] + [bool(k == len(mission.speeds_mps) - 1 or mission.holds_s[k + 1] > 0)
                               for k in range(len(mission.speeds_mps))] + [True]
        delay_s = 0.0 if delay is None or delay.params[0] < 0 else float(delay.params[0])
        self.holds = [delay_s] + [float(h) for h in mission.holds_s[1:]] + [0.0]
        self.until: float | None = None  # ArduPilot's NAV_DELAY: until a UTC time of day (mission clock)
        if delay is not None and delay.params[0] < 0:
            h, m, sec = (float(x) for x in delay.params[1:4])
            day = 86400.0
            self.until = ((h * 3600 + m * 60 + sec) - start_at_s % day + day / 2) % day - day / 2
        self.leg, self.s, self.u, self.acc, self.t_last = 0, 0.0, 0.0, 0.0, launch_s
        self.wait_until: float | None = None
        # the mission as certified: its hold at the start is what its NAV_DELAY waits beyond the common start
        climb = model.climb_time_s(float(wp[0, 2]) - model.ground_z_m)
        hold0 = self.until if self.until is not None else delay_s + launch_s + climb if delay is not None else 0.0
        self.mission = replace(mission, holds_s=np.concatenate([[max(round(hold0, 3), 0.0)], mission.holds_s[1:]]))

    def __call__(self, t: float, x: Array) -> tuple[Array, Array, Array, float]:
        dt = t - self.t_last
        self.t_last = t
        a_max = self.model.acceleration_mps2
        acc = 0.0
        if t >= self.launch_s and self.leg < len(self.speeds):
            a, b = self.points[self.leg], self.points[self.leg + 1]
            length = float(np.linalg.norm(b - a))
            if self.wait_until is not None:  # holding (NAV_DELAY, a hold time)
                if t >= self.wait_until:
                    self.wait_until = None
                    self._next()
            elif self.s >= length - 1e-9:  # at the waypoint: reached once the vehicle is within the radius
                if np.linalg.norm(x - b) <= self.radius or self.leg == len(self.speeds) - 1:
                    if self.leg == 0 and self.until is not None:
                        self.wait_until = max(self.until, t)
                        self.u, self.acc = 0.0, 0.0
                    elif self.holds[self.leg] > 0:
                        self.wait_until = t + self.holds[self.leg]
                        self.u, self.acc = 0.0, 0.0
                    else:
                        self._next()
            else:
                target = self.speeds[self.leg]
                if self.stops[self.leg]:  # the fastest speed from which it still stops at the waypoint
                    rest = max(length - self.s - 0.5 * self.u * a_max / self.jerk, 0.0)
                    target = min(target, math.sqrt(2 * BRAKE_SHARE * a_max * rest))
                want = float(np.clip((target - self.u) * SPEED_GAIN, -a_max, a_max))
                self.acc += float(np.clip(want - self.acc, -self.jerk * dt, self.jerk * dt))
                # creep the last centimetres of a stop, never faster than the leg's commanded speed
                floor = min(STOP_CREEP_MPS, self.speeds[self.leg]) if self.stops[self.leg] else 0.0
                self.u = max(self.u + self.acc * dt, floor)
                self.s = min(self.s + self.u * dt, length)
                acc = self.acc
        leg = min(self.leg, len(self.speeds) - 1)
        a, b = self.points[leg], self.points[leg + 1]
        d = b - a
        n = float(np.linalg.norm(d))
        e = d / n if n > 0 else np.zeros(3)
        pos = a + e * min(self.s, n) if self.leg < len(self.speeds) else self.points[-1]
        vel = e * self.u if self.leg < len(self.speeds) and self.wait_until is None else np.zeros(3)
        return pos, vel, e * acc, 0.0

    def _next(self) -> None:
        self.leg += 1
        self.s = 0.0
        if self.leg < len(self.stops) and self.stops[self.leg - 1]:
            self.u, self.acc = 0.0, 0.0


@dataclass(frozen=True)
class VehicleResult:
    """One vehicle in one scenario: what it flew and how well."""

    vehicle: str
    scenario: str
    flew: str
    max_tracking_error_m: float
    """Largest distance between the simulated position and what it was told to fly at that instant, m."""
    rms_tracking_error_m: float
    max_model_deviation_m: float
    """Largest distance from the certified motion (the plan; a mission's nominal flight under the autopilot
    model), allowing the model's timing allowance either way, m."""
    allowance_m: float
    """The spatial allowance the certificate gave this vehicle where it came nearest to leaving it, m (a
    mission's allowance depends on the leg's speed and the turn: :meth:`uavplan.autopilot.FlownPath.allowance_at`)."""
    min_clearance_m: float
    nearest_obstacle: str | None
    model_excess_m: float = -math.inf
    """Largest distance beyond the allowance that applies there, m, over the samples (<= 0: the model holds)."""
    flight_time_s: float = math.nan
    """From the mission start (t = 0) to the first instant within ARRIVED_M of the goal, s (nan: never)."""


@dataclass(frozen=True)
class PairResult:
    scenario: str
    a: str
    b: str
    min_separation_margin_m: float
    """Smallest centre distance minus r_a + r_b + margin, m (< 0: violated)."""


@dataclass(frozen=True)
class SimulationReport:
    """Every vehicle's and pair's figures per scenario; ``times_s`` (mission clock) and ``paths`` (scenario ->
    vehicle -> simulated ENU positions (T, 3)) for the archive."""

    vehicles: tuple[VehicleResult, ...]
    pairs: tuple[PairResult, ...]
    times_s: Array = field(default_factory=lambda: np.zeros(0))
    paths: dict[str, dict[str, Array]] = field(default_factory=dict)

    @property
    def violations(self) -> list[str]:
        """One line per flown clearance below the full safety radius and per pair below the required
        separation."""
        out = [f"{v.scenario}: {v.vehicle} ({v.flew}) comes {-v.min_clearance_m:.3f} m inside its safety radius of "
               f"obstacle {v.nearest_obstacle!r}" for v in self.vehicles if v.min_clearance_m < 0]
        out += [f"{p.scenario}: {p.a} and {p.b} come {-p.min_separation_margin_m:.3f} m closer than the required "
                f"separation" for p in self.pairs if p.min_separation_margin_m < 0]
        return out

    def to_json(self) -> dict[str, Any]:
        return {"vehicles": [asdict(v) for v in self.vehicles], "pairs": [asdict(p) for p in self.pairs],
                "violations": self.violations}


@dataclass
class Exports:
    """A run's output folder as simulate reads it: the mission (from the archive), the site, the summary."""

    folder: Path
    mission: Mission
    site: Site
    summary: dict[str, Any]
    archive: Path


def load_exports(folder: Path) -> Exports:
    """The mission, site and summary of a run's output folder (its archive holds the mission file and meshes)."""
    from .mission import load_mission
    from .site import site_of

    summary_path = folder / "summary.json"
    if not summary_path.is_file():
        raise SimulationError(f"{folder}: no summary.json (run 'uavplan-fleet plan FILE -o {folder}' first)")
    summary = json.loads(summary_path.read_text())
    if not summary.get("success") or summary.get("flown") is None or "archive" not in summary:
        raise SimulationError(f"{summary_path}: the run is not certified (or was written before the exports were "
                              f"certified as flown): nothing to simulate")
    archive = folder / summary["archive"]
    if not archive.is_file():
        raise SimulationError(f"{archive}: the run's archive is missing")
    contents = read_archive(archive)
    tmp = Path(tempfile.mkdtemp(prefix="uavplan-simulate-"))
    main = [n for n in contents.attachments if not n.startswith("meshes/")]
    if len(main) != 1:
        raise SimulationError(f"{archive}: expected the mission file among its attachments, found {main}")
    for name, data in contents.attachments.items():
        (tmp / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp / name).write_bytes(data)
    # the archive stores each obstacle's mesh as meshes/<obstacle><suffix>: point the mission file at those
    doc = yaml.safe_load(contents.attachments[main[0]].decode())
    stored = {Path(n).stem: n for n in contents.attachments if n.startswith("meshes/")}
    for ob in doc.get("obstacles") or []:
        if isinstance(ob, dict) and "mesh" in ob and ob.get("name") in stored:
            ob["mesh"]["file"] = stored[ob["name"]]
    (tmp / main[0]).write_text(yaml.safe_dump(doc, sort_keys=False))
    mission = load_mission(str(tmp / main[0]))
    return Exports(folder, mission, site_of(mission), summary, archive)


ARRIVED_M = 0.2
"""A vehicle has arrived once it is this close to its goal, m (the flight time's end)."""


def _deviation(pos: Array, times: Array, nominal: Any, window_s: float) -> tuple[Array, Array, Array]:
    """Per sample of ``pos`` (T, 3): the distance (m) to the nominal motion at any time within ``window_s``, the
    smallest distance beyond the allowance there (m, <= 0 inside it), and that allowance (m)."""
    k = int(math.ceil(window_s / CONTROL_DT_S))
    grid = times[0] + CONTROL_DT_S * np.arange(-k, len(times) + k)
    ref = nominal.positions(grid)
    allow = nominal.allowance_at(grid)
    best = np.full(len(times), np.inf)
    excess = np.full(len(times), np.inf)
    at = np.zeros(len(times))
    for j in range(2 * k + 1):
        d = np.linalg.norm(pos - ref[j:j + len(times)], axis=1)
        e = d - allow[j:j + len(times)]
        better = e < excess
        excess = np.where(better, e, excess)
        at = np.where(better, allow[j:j + len(times)], at)
        best = np.minimum(best, d)
    return best, excess, at


def _arrival_s(pos: Array, times: Array, goal: Array) -> float:
    """The first mission time >= 0 at which ``pos`` comes within ARRIVED_M of ``goal``, s (nan: never)."""
    near = np.flatnonzero((times >= 0.0) & (np.linalg.norm(pos - goal, axis=1) <= ARRIVED_M))
    return float(times[near[0]]) if near.size else math.nan


def simulate(ex: Exports, *, scenarios: tuple[str, ...] = ("setpoints", "missions"), workers: int = 1,
             progress: Callable[[str], None] | None = None) -> SimulationReport:
    """Fly every vehicle's exports (see the module docstring) and measure tracking, clearance, separation.

    scenarios: "setpoints" (every setpoint stream), "missions" (the ArduPilot-flavour ``.waypoints``, which
    wait for the UTC start; setpoint streams where a mission file is refused), "missions-px4" (the ``.plan``,
    whose NAV_DELAY counts from the end of the climb). workers: processes flying vehicles in parallel (each
    vehicle's flight is independent; they share the clock)."""
    from datetime import datetime

    flown = ex.summary["flown"]
    model = AutopilotModel(**{k: v for k, v in flown["model"].items() if k != "name"})
    start_at = datetime.fromisoformat(flown["start_at"].replace("Z", "+00:00")).timestamp()
    launch = float(flown["launch_s"])
    o = ex.mission.site.origin
    origin = Origin(o.latitude_deg, o.longitude_deg, o.altitude_amsl_m)
    vids = [v.id for v in ex.mission.vehicles if v.id in flown["vehicles"]]
    horizon = max(float(flown["vehicles"][v]["mission_file"].get("touchdown_s") or 0.0) for v in vids)
    end = max(horizon, *(float(r["t_f_s"] or 0.0) for r in ex.summary["vehicles"])) + 2.0
    times = np.asarray(launch + CONTROL_DT_S * np.arange(int(math.ceil((end - launch) / CONTROL_DT_S)) + 1), float)
    from .mission import adapter

    vehicles, pairs = [], []
    paths: dict[str, dict[str, Array]] = {}
    for scenario in scenarios:
        jobs, meta = [], []
        for vid in vids:
            spec = ex.mission.vehicle(vid)
            af = adapter.airframe(ex.mission, spec.airframe)
            plan = ex.folder / (f"{vid}.plan" if scenario == "missions-px4" else f"{vid}.waypoints")
            use_mission = scenario != "setpoints" and flown["vehicles"][vid]["mission_file"]["certified"]
            ref: Reference
            if use_mission:
                if not plan.is_file():
                    raise SimulationError(f"{plan}: summary.json says its mission file is certified, but it is "
                                          f"missing")
                nav = Navigator(plan, origin, model, launch, start_at)
                ref, first, goal = nav, nav.points[0], nav.points[-2]
                nominal: Any = fly(nav.mission, model, launch_s=launch)
                window, allowance = model.timing_allowance_s, nominal.spatial_allowance_m
            else:
                stream = StreamReference(ex.folder / f"{vid}.tlog", start_at)
                ref, first, goal = stream, stream.first, stream.enu[0][-1]
                nominal, window, allowance = None, 0.0, model.tracking_allowance_m
            jobs.append((af, ref, times, np.asarray(first, float)))
            meta.append((vid, use_mission, nominal, window, allowance, goal))
        if progress:
            progress(f"{scenario}: flying {len(jobs)} vehicles on {workers} processes")
        if workers > 1:
            from .executors.local import worker_pool

            with worker_pool(workers) as pool:
                results = list(pool.map(_fly, jobs))
        else:
            results = [_fly(j) for j in jobs]
        flown_pos: dict[str, Array] = paths.setdefault(scenario, {})
        for (vid, use_mission, nominal, window, allowance, goal), (pos, told) in zip(meta, results, strict=True):
            err = np.linalg.norm(pos[1:] - told[:-1], axis=1)
            if nominal is None:
                dev, excess, at = err, err - allowance, np.full(err.shape, allowance)
            else:
                dev, excess, at = _deviation(pos, times, nominal, window)
            worst = int(np.argmax(excess))
            clear = ex.site.fcl.clearance(pos, ex.mission.vehicle(vid).safety_radius_m)
            flown_pos[vid] = pos
            vehicles.append(VehicleResult(vid, scenario, "mission" if use_mission else "setpoints",
                                          float(err.max()), float(np.sqrt(np.mean(err**2))), float(dev.max()),
                                          float(at[worst]), clear.margin_m, clear.binding, float(excess[worst]),
                                          _arrival_s(pos, times, np.asarray(goal, float))))
        margin = ex.mission.deconfliction.separation_margin_m
        for i, a in enumerate(vids):
            for b in vids[i + 1:]:
                need = ex.mission.vehicle(a).safety_radius_m + ex.mission.vehicle(b).safety_radius_m + margin
                d = float(np.min(np.linalg.norm(flown_pos[a] - flown_pos[b], axis=1)))
                pairs.append(PairResult(scenario, a, b, d - need))
    return SimulationReport(tuple(vehicles), tuple(pairs), times, paths)


REPORT_SCHEMA: dict[str, Any] = {"title": "uavplan.SimulationReport", "type": "object",
                                 "description": "uavplan-fleet simulate: tracking error, flown clearance and "
                                                "separation per vehicle, pair and scenario; violations"}
ARCHIVE_DT_S = 0.1
"""Spacing of the archived simulated paths, s."""


def archive_report(ex: Exports, report: SimulationReport) -> None:
    """Add the simulation to the run's archive: ``/simulate/report`` (uavplan.SimulationReport) and, per
    scenario and vehicle, ``/simulate/<scenario>/<vehicle>`` (foxglove.PosesInFrame, the simulated path every
    ARCHIVE_DT_S, log time on the archive's clock)."""
    from uavplan.io import foxglove
    from uavplan.io.archive import ArchiveWriter, extend_archive

    epoch = int(read_archive(ex.archive).metadata.get("uavplan", {}).get("epoch_ns", "0") or 0)
    step = max(int(round(ARCHIVE_DT_S / CONTROL_DT_S)), 1)

    def add(w: ArchiveWriter) -> None:
        w.schema("uavplan.SimulationReport", REPORT_SCHEMA)
        w.schema("foxglove.PosesInFrame", foxglove.schema("foxglove.PosesInFrame"))
        w.channel("/simulate/report", "uavplan.SimulationReport")
        w.put("/simulate/report", epoch, report.to_json())
        for scenario, by_vehicle in report.paths.items():
            for vid, pos in by_vehicle.items():
                topic = f"/simulate/{scenario}/{vid}"
                w.channel(topic, "foxglove.PosesInFrame")
                w.put(topic, epoch, foxglove.poses_in_frame(epoch, pos[::step], np.zeros(len(pos[::step]))))

    extend_archive(ex.archive, add)
