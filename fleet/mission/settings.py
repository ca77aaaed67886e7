"""Settings sections of a mission file: the per-vehicle planner, deconfliction, and outputs (folder, setpoint
rate, Zenoh session)."""

from __future__ import annotations

from typing import Annotated, Literal, Self

from pydantic import BaseModel, Field, model_validator

from uavplan.planner import PlannerSettings
from uavplan.pso import DecompositionPSO, MaxIterations

from .errortext import FieldErrors
from .fields import CONFIG, Int, NonNegative, Positive, ranged


class PlannerSpec(BaseModel):
    """Swarm size, budget and trajectory model of the per-vehicle planner."""

    model_config = CONFIG
    particles: Int = ranged(DecompositionPSO, "n_particles", 48)
    """Swarm size, in [2, 100000]."""
    iterations: Int = ranged(MaxIterations, "n", 100, ge=1, le=100000)
    """PSO iterations, in [1, 100000]."""
    subproblems: Int = ranged(DecompositionPSO, "n_subproblems", 8)
    """Decomposition subproblems m-bar, in [1, 1000] and at most particles."""
    seed: Int = Field(default=0, ge=0)
    """Random seed, >= 0."""
    method: Literal["svr", "bspline"] = "svr"
    """Trajectory model: 'svr' (the paper) or 'bspline' (the earlier method)."""
    time_law: Literal["cruise", "linear"] = "cruise"
    """'cruise': hover to hover; 'linear': paper-faithful SVR in time."""
    waypoints: Int = ranged(PlannerSettings, "n_waypoints", 3)
    """Intermediate waypoints N, in [1, 50]."""

    @model_validator(mode="after")
    def _fits(self) -> Self:
        if self.subproblems > self.particles:
            raise FieldErrors([(("subproblems",), f"must be <= particles ({self.particles}), "
                                                  f"got {self.subproblems}")])
        return self


class DeconflictionSpec(BaseModel):
    """How plans of several vehicles are kept apart."""

    model_config = CONFIG
    separation_margin_m: NonNegative = 0.5
    """Extra distance between two vehicles' safety spheres, m, >= 0."""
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


class OutputsSpec(BaseModel):
    """Where results go."""

    model_config = CONFIG
    dir: Annotated[str, Field(strict=True, min_length=1)] = "out"
    """Output folder, relative to the current directory at run time."""
    setpoint_rate_hz: Positive = Field(default=50.0, le=1000)
    """Rate of the published setpoints, Hz, in (0, 1000]."""
    zenoh: ZenohSpec | None = None
    """Optional Zenoh publishing."""


