"""Settings sections of a mission file: the per-vehicle planner, deconfliction, and outputs (folder, setpoint
rate, Zenoh session)."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal, Self

from pydantic import BaseModel, Field, model_validator

from uavplan.autopilot import AutopilotModel
from uavplan.planner import PlannerSettings
from uavplan.pso import DEFAULT_ITERATIONS, DecompositionPSO, MaxIterations

from .errortext import FieldErrors
from .fields import CONFIG, Finite, Int, ranged


class PlannerSpec(BaseModel):
    """Swarm size, budget and trajectory model of the per-vehicle planner."""

    model_config = CONFIG
    particles: Int = ranged(DecompositionPSO, "n_particles", 48)
    """Swarm size, in [2, 100000]."""
    iterations: Int = ranged(MaxIterations, "n", DEFAULT_ITERATIONS, ge=1, le=100000)
    """PSO iterations, in [1, 100000]."""
    subproblems: Int = ranged(DecompositionPSO, "n_subproblems", DecompositionPSO().n_subproblems)
    """Decomposition subproblems m-bar, in [1, 1000] and at most particles."""
    seed: Int = Field(default=0, ge=0, le=2**63 - 1)
    """Random seed, in [0, 2^63 - 1]."""
    method: Literal["svr", "bspline"] = "svr"
    """Trajectory model: 'svr' (the paper) or 'bspline' (the earlier method)."""
    time_law: Literal["adaptive", "cruise", "linear"] = "adaptive"
    """'adaptive': hover to hover, ramps and speed profile searched per candidate; 'cruise': hover to hover with
    a fixed 30 % of t_f speeding up and slowing down; 'linear': paper-faithful SVR in time."""
    waypoints: Int = ranged(PlannerSettings, "n_waypoints", 3)
    """Intermediate waypoints N, in [1, 50]."""
    retime: bool = True
    """Retime the selected plan along its own path to the airframe's limits when the vehicle's preference
    favours it (the certified original stays otherwise)."""

    @model_validator(mode="after")
    def _fits(self) -> Self:
        if self.subproblems > self.particles:
            raise FieldErrors([(("subproblems",), f"must be <= particles ({self.particles}), "
                                                  f"got {self.subproblems}")])
        return self


class DeconflictionSpec(BaseModel):
    """How plans of several vehicles are kept apart."""

    model_config = CONFIG
    separation_margin_m: Finite = Field(default=0.5, ge=0, le=100)
    """Extra distance between two vehicles' safety spheres, m, in [0, 100]."""
    max_rounds: Int = Field(default=3, ge=1, le=20)
    """Replanning rounds before giving up, in [1, 20]."""


Endpoint = Annotated[str, Field(strict=True, pattern=r"^[a-z][a-z0-9-]*/\S+$")]


class ZenohSpec(BaseModel):
    """Zenoh session for publishing plans and setpoints."""

    model_config = CONFIG
    mode: Literal["peer", "client", "router"] = "peer"
    """Session mode."""
    connect: tuple[Endpoint, ...] = ()
    """Endpoints to connect to, e.g. 'tcp/192.168.1.10:7447'."""
    listen: tuple[Endpoint, ...] = ()
    """Endpoints to listen on, e.g. 'tcp/127.0.0.1:0'."""


class AutopilotSpec(BaseModel):
    """How the vehicles' autopilots fly the exported waypoint missions (the model the mission files are
    certified under, :class:`uavplan.autopilot.AutopilotModel`): set the autopilots' own parameters to these."""

    model_config = CONFIG
    acceleration_mps2: Finite = ranged(AutopilotModel, "acceleration_mps2", 2.0)
    """Along-track acceleration and braking, m/s^2 (PX4 MPC_ACC_HOR, ArduPilot WPNAV_ACCEL), in [0.05, 20]."""
    acceptance_radius_m: Finite = ranged(AutopilotModel, "acceptance_radius_m", 0.5)
    """Acceptance radius written into every waypoint, m, in [0.01, 10] (ArduPilot Copter: WPNAV_RADIUS)."""
    takeoff_speed_mps: Finite = ranged(AutopilotModel, "takeoff_speed_mps", 1.0)
    """Climb speed of the take-off, m/s (PX4 MPC_TKO_SPEED, ArduPilot WPNAV_SPEED_UP), in [0.05, 10]."""
    landing_speed_mps: Finite = ranged(AutopilotModel, "landing_speed_mps", 0.5)
    """Descent speed of the landing, m/s (PX4 MPC_LAND_SPEED, ArduPilot LAND_SPEED), in [0.05, 10]."""
    tracking_allowance_m: Finite = ranged(AutopilotModel, "tracking_allowance_m", 0.15)
    """How far a vehicle may stray from what it is told to fly, m, in [0, 10]: plans keep this much more than
    the safety radius from obstacles and from each other, and mission files are certified with it."""
    mission_tracking_allowance_m: Finite = ranged(AutopilotModel, "mission_tracking_allowance_m", 0.15)
    """How far a vehicle flying its waypoint mission may stray from the model's nominal flight on a straight leg
    at constant speed, m, in [0, 10]; near each waypoint the excursion of its turn or stop comes on top."""
    loop_frequency_radps: Finite = ranged(AutopilotModel, "loop_frequency_radps", 1.41)
    """Natural frequency of the vehicles' position loop, rad/s, in [0.1, 100]: with loop_damping, how far a vehicle
    strays after a turn of its mission (``uavplan.autopilot``; fit it to your vehicles: uavplan-fleet simulate's
    SE(3) controller has 1.41)."""
    loop_damping: Finite = ranged(AutopilotModel, "loop_damping", 0.4)
    """Effective damping of that loop, in [0.05, 0.95] (uavplan-fleet simulate's, with its attitude loop's lag:
    0.4)."""
    jerk_mps3: Finite = ranged(AutopilotModel, "jerk_mps3", 4.0)
    """The autopilots' jerk limit, m/s^3 (PX4 MPC_JERK_AUTO, ArduPilot WPNAV_JERK), in [0.1, 100]: a stop needs
    room for its S-curve, and the legs before stops are slowed to leave it."""
    timing_allowance_s: Finite = ranged(AutopilotModel, "timing_allowance_s", 1.0)
    """How far ahead of or behind its mission's nominal timing a vehicle may be, s, in [0, 60]."""

    def model(self) -> AutopilotModel:
        return AutopilotModel(**self.model_dump())


class Ros2Spec(BaseModel):
    """ROS 2 outputs: the plans as ROS 2 topics over rmw_zenoh (on the Zenoh session of ``plan`` and ``serve``)
    and a rosbag2 export of the run (``bag/`` in the output folder)."""

    model_config = CONFIG
    topics: bool = False
    """Publish every certified plan as nav_msgs/Path and trajectory_msgs/MultiDOFJointTrajectory."""
    bag: bool = False
    """Write the run as a rosbag2 bag (MCAP storage) into the output folder."""
    domain_id: Int | None = Field(default=None, ge=0, le=232)
    """ROS domain id, in [0, 232]; null: $ROS_DOMAIN_ID, else 0."""
    frame_id: Annotated[str, Field(strict=True, pattern=r"^[A-Za-z_][A-Za-z0-9_/]*$")] = "map"
    """Frame id of the plans (ENU, z up, about the site origin)."""
    humble: bool = False
    """ROS 2 Humble's rmw_zenoh: 'TypeHashNotSupported' in place of the RIHS01 type hashes."""


class OutputsSpec(BaseModel):
    """Where results go."""

    model_config = CONFIG
    dir: Annotated[str, Field(strict=True, min_length=1)] = "out"
    """Output folder, relative to the current directory at run time."""
    setpoint_rate_hz: Finite = Field(default=50.0, ge=2, le=1000)
    """Rate of the published setpoints, Hz, in [2, 1000] (PX4 leaves offboard mode below 2 Hz)."""
    zenoh: ZenohSpec | None = None
    """Optional Zenoh publishing."""
    start_at: datetime | None = Field(default=None, strict=False)
    """Mission start (t = 0 of every plan), ISO 8601 with a time zone, e.g. '2026-05-01T09:30:00Z', whole
    seconds; null: the next whole minute at least 5 minutes after planning (``plan --start-at`` overrides)."""
    setpoint_frame: Literal["local_ned", "global"] = "local_ned"
    """Setpoint messages: 'local_ned' (SET_POSITION_TARGET_LOCAL_NED about the site origin) or 'global'
    (SET_POSITION_TARGET_GLOBAL_INT, WGS84 with altitude relative to home)."""
    autopilot: AutopilotSpec = AutopilotSpec()
    """The autopilot model the mission files are certified under."""
    ros2: Ros2Spec | None = None
    """Optional ROS 2 outputs (topics over rmw_zenoh, rosbag2 export)."""

    @model_validator(mode="after")
    def _start(self) -> Self:
        s = self.start_at
        if s is not None and (s.tzinfo is None or s.microsecond or s.second != int(s.second)):
            raise FieldErrors([(("start_at",), f"must be an ISO 8601 time with a time zone in whole seconds, "
                                               f"got {s.isoformat()}")])
        return self


