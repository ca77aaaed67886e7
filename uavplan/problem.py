"""A single-vehicle mission: where from, where to, through what, with which limits and preferences; and the two
lists every figure of a plan follows from, its objectives (:data:`OBJECTIVE_SPECS`) and the :class:`Constraint`
interface its limits are written in (the built-in constraints are in :mod:`uavplan.constraints`)."""

from __future__ import annotations

import hashlib
import math
import pickle
import threading
from abc import ABC, abstractmethod
from collections import OrderedDict
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import Interval, check_params
from .aging import AgingModel, PhysicalAging
from .airframe import TABLE1, Airframe
from .angles import YAW_TURNS, turn_angle, wrap_angle  # noqa: F401 - wrap_angle is part of this module's API
from .checks import CLEARANCE, CheckResult, StateCheck, WorldClearance
from .errors import MissionError, ParameterError
from .obstacles import World
from .resolution import Resolution
from .trajectory import Trajectory

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Objective:
    """One objective of the decomposition: its name, the key its figure has in every report (summary, payload,
    archive), unit, console label and format."""

    name: str
    key: str
    unit: str
    doc: str
    digits: int = 2
    """Decimals on the console (0: scientific notation)."""
    surrogate: bool = False
    """The swarm's figure is a surrogate: reports carry the certificate's exact one (and the surrogate beside it
    as ``<key>_surrogate``)."""

    @property
    def label(self) -> str:
        """Console column heading: the key with its unit apart (``length m``, ``t_f s``)."""
        tail = f"_{self.unit}"
        return f"{self.key.removesuffix(tail)} {self.unit}" if self.unit and self.key.endswith(tail) else self.key


OBJECTIVE_SPECS = (
    Objective("length", "length_m", "m", "f1, path length (integral of |v| dt)"),
    Objective("harshness", "harshness", "", "f2, integral of |F'\'\'| over (x, y, z, yaw)"),
    Objective("time", "t_f_s", "s", "f3, flight time t_f"),
    Objective("energy", "energy", "", "f4, integral of tau^T R tau over the rotor drag torques, N^2 m^2 s", 4),
    Objective("aging", "aging", "", "f5, aging: life fraction (arm fatigue, bearings, battery, exposure)", 0,
              surrogate=True),
)
"""Every objective, in the order of every array of objectives: adding one is one entry here and its evaluation
(:data:`uavplan.objectives.OBJECTIVE_EVALUATIONS`); the mission schema, summaries, payloads and console follow."""
OBJECTIVES = tuple(o.name for o in OBJECTIVE_SPECS)
"""Objective order everywhere: f1 length (m), f2 harshness (integral of |F'\'\'|), f3 t_f (s),
f4 energy (integral of tau^T R tau, N^2 m^2 s), f5 aging (life fraction)."""


class _EveryColumn(Mapping[str, Interval]):
    """The same range for every key: the declared constraint of a weight whatever column it names."""

    def __init__(self, interval: Interval) -> None:
        self.interval = interval

    def __getitem__(self, key: str) -> Interval:
        return self.interval

    def __iter__(self) -> Iterator[str]:
        return iter(())

    def __len__(self) -> int:
        return 0


class ViolationWeights:
    """omega of eq. 17 (extended): the weight of each mean violation (a constraint's penalty column, by name) in
    <v_t>; 1 for every column not named. ``ViolationWeights(obstacle=2.0)``."""

    _range: ClassVar[Interval] = Interval(float, 0.0, 1e6)
    _constraints: ClassVar[Mapping[str, Interval]] = _EveryColumn(_range)
    """No fixed fields: the weight of every column, whichever constraint it belongs to, takes :attr:`_range`."""

    def __init__(self, weights: Mapping[str, float] | None = None, /, **named: float) -> None:
        given = {**(weights or {}), **named}
        check_params("ViolationWeights", given, {k: self._range for k in given})
        self._weights = {k: float(v) for k, v in given.items()}

    @classmethod
    def range_of(cls, column: str) -> Interval:
        """The range every weight takes (a mission schema's field reads it)."""
        return cls._range

    def weight(self, column: str) -> float:
        return self._weights.get(column, 1.0)

    def named(self) -> dict[str, float]:
        """The weights given explicitly."""
        return dict(self._weights)

    def as_array(self, columns: tuple[str, ...]) -> Array:
        """The weights of ``columns``, in that order; raises if a weight names a column none of them is."""
        unknown = sorted(set(self._weights) - set(columns))
        if unknown:
            raise ParameterError(f"omega weights {unknown} name no constraint of this problem; its penalty columns "
                                 f"are {list(columns)}")
        return np.array([self.weight(c) for c in columns])

    def _effective(self) -> dict[str, float]:
        return {k: v for k, v in self._weights.items() if v != 1.0}

    def __eq__(self, other: object) -> bool:
        """Equal when every column has the same weight (a weight of 1 given explicitly is the default)."""
        return isinstance(other, ViolationWeights) and self._effective() == other._effective()

    def __hash__(self) -> int:
        return hash(tuple(sorted(self._effective().items())))

    def __repr__(self) -> str:
        return f"ViolationWeights({', '.join(f'{k}={v!r}' for k, v in self._weights.items())})"


@dataclass(frozen=True)
class Weighting:
    """A vehicle's preference: lambda over the objectives (normalised to sum 1), the policy
    coefficient alpha of eq. 19, the relaxation multiplier beta (z1 = f1 (1 + beta <v_t>)) and omega."""

    preference: tuple[float, ...] = (0.2, 0.2, 0.2, 0.2, 0.2)
    """lambda: one non-negative weight per objective in OBJECTIVES order, stored normalised to sum 1."""
    alpha: float = 0.5
    beta: float = 100.0
    omega: ViolationWeights = field(default_factory=ViolationWeights)

    _constraints: ClassVar[dict[str, Interval]] = {"alpha": Interval(float, 0.0, 1.0),
                                                   "beta": Interval(float, 0.0, 1e6)}

    def __post_init__(self) -> None:
        lam = np.asarray(self.preference, float)
        n = len(OBJECTIVES)
        with np.errstate(over="ignore"):
            total = float(lam.sum()) if lam.shape == (n,) else float("nan")
        if lam.shape != (n,) or np.any(~np.isfinite(lam)) or np.any(lam < 0) or not (0 < total < np.inf):
            raise ParameterError(
                f"The 'preference' parameter of Weighting must be {n} non-negative numbers with a positive sum "
                f"({', '.join(OBJECTIVES)}). Got {self.preference!r} instead."
            )
        object.__setattr__(self, "preference", tuple(float(x) for x in lam / lam.sum()))
        check_params("Weighting", {"alpha": self.alpha, "beta": self.beta}, self._constraints)

    @classmethod
    def favouring(cls, objective: str, share: float = 0.96, **kw: Any) -> Weighting:
        """A weighting with ``share`` on one objective and the rest spread evenly."""
        if objective not in OBJECTIVES:
            raise ParameterError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
        lam = np.full(len(OBJECTIVES), (1.0 - share) / float(len(OBJECTIVES) - 1))
        lam[OBJECTIVES.index(objective)] = share
        return cls(preference=tuple(float(x) for x in lam), **kw)


_TRACKS: OrderedDict[bytes, dict[Any, Array]] = OrderedDict()
_TRACKS_LOCK = threading.Lock()
TRACK_CACHE_SIZE = 4096
"""Tabulated tracks a process keeps (:func:`_track`; about 40 kB each for a 30 s flight at 20 ms)."""


def _track(trajectory: Trajectory, dt_s: float) -> dict[Any, Array]:
    """Times every dt_s over [0, t_f] and the positions there (``"grid"``, ``"pos"``), read-only, and what is
    derived from them alone (:meth:`MovingObstacle.window_boxes`); kept per process by the trajectory's content
    (a worker that plans many vehicles against the same others tabulates each of them once)."""
    key = hashlib.blake2b(pickle.dumps((trajectory, dt_s), protocol=5), digest_size=16).digest()
    with _TRACKS_LOCK:
        hit = _TRACKS.get(key)
        if hit is not None:
            _TRACKS.move_to_end(key)
            return hit
    grid = np.arange(0.0, trajectory.t_f + dt_s, dt_s)
    pos = trajectory.positions(grid)
    grid.setflags(write=False)
    pos.setflags(write=False)
    entry: dict[Any, Array] = {"grid": grid, "pos": pos}
    with _TRACKS_LOCK:
        _TRACKS[key] = entry
        while len(_TRACKS) > TRACK_CACHE_SIZE:
            _TRACKS.popitem(last=False)
    return entry


@dataclass(frozen=True)
class MovingObstacle:
    """Another vehicle's planned trajectory, which this one must keep ``separation_m`` from (centre to centre,
    at every common instant; both trajectories start at t = 0 and hover at their goals after t_f)."""

    name: str
    trajectory: Trajectory
    separation_m: float
    _tracks: dict[float, dict[Any, Array]] = field(default_factory=dict, init=False, repr=False, compare=False)
    """Positions tabulated per step (:meth:`tabulate`), kept for the evaluators and the certificate of one plan."""

    def __post_init__(self) -> None:
        if not (self.separation_m > 0 and math.isfinite(self.separation_m)):
            raise ParameterError(f"moving obstacle {self.name!r}: separation_m must be > 0, got {self.separation_m}")

    def __getstate__(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k != "_tracks"}  # tabulations are rebuilt, not sent

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state, _tracks={})

    def positions(self, t_s: ArrayLike) -> Array:
        """(..., 3) positions (m) at times t_s (s), held at the ends outside [0, t_f]."""
        return self.trajectory.positions(t_s)

    def tabulate(self, point_m: ArrayLike, dt_s: float) -> tuple[Array, Array, Array]:
        """Times every dt_s over [0, t_f] (T,), positions there (T, 3), and the closest approach to a point
        from each of those times on (T,): min over t' >= t_k of |position(t') - point|."""
        track = self._entry(dt_s)
        grid, pos = track["grid"], track["pos"]
        d = np.linalg.norm(pos - np.asarray(point_m, float), axis=-1)
        return grid, pos, np.minimum.accumulate(d[::-1])[::-1]

    def _entry(self, dt_s: float) -> dict[Any, Array]:
        track = self._tracks.get(dt_s)
        if track is None:
            track = self._tracks[dt_s] = _track(self.trajectory, dt_s)
        return track

    def window_boxes(self, dt_s: float, window: int) -> Array:
        """(NW, 2, 3) the box (min, max corner, m) of the track tabulated every dt_s over each window of
        ``window`` samples and the first sample of the next (held at its end: NW = ceil(T / window)); kept with
        the tabulation."""
        track = self._entry(dt_s)
        boxes = track.get(("boxes", window))
        if boxes is None:
            pos = track["pos"]
            n_w = -(-pos.shape[0] // window)
            ext = np.concatenate([pos, np.repeat(pos[-1:], n_w * window + 1 - pos.shape[0], axis=0)])
            win = ext[:-1].reshape(n_w, window, 3)
            after = ext[window::window]  # (NW, 3) the next window's first sample
            boxes = np.stack([np.minimum(win.min(axis=1), after), np.maximum(win.max(axis=1), after)], axis=1)
            boxes.setflags(write=False)
            track[("boxes", window)] = boxes
        return boxes

    def suffix_min_distance(self, point_m: ArrayLike, t_s: ArrayLike, dt_s: float = 0.01) -> Array:
        """min over t' >= t of |position(t') - point| for each t in t_s (s): how close this vehicle comes to a
        point from time t on (the other vehicle hovering there after its own t_f)."""
        grid, _, suffix = self.tabulate(point_m, dt_s)
        idx = np.clip(np.searchsorted(grid, np.asarray(t_s, float)), 0, grid.size - 1)
        return suffix[idx]


def _pose(name: str, value: Any) -> tuple[float, float, float, float]:
    a = np.asarray(value, float)
    if a.shape == (3,):
        a = np.append(a, 0.0)
    if a.shape != (4,) or not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} must be (x, y, z) m or (x, y, z, yaw) m/rad, finite; got {value!r}")
    return tuple(float(x) for x in a)  # type: ignore[return-value]


@dataclass(frozen=True)
class MissionProblem:
    """One vehicle from ``start`` to ``goal`` (x, y, z m ENU, yaw rad) through ``world``, hover to hover.

    Parameters
    ----------
    start, goal : (x, y, z) or (x, y, z, yaw)
    world : World, obstacles and flight volume.
    airframe : Airframe, default Table 1.
    safety_radius_m : float, default 0.3. Radius of the sphere around the vehicle that must stay clear.
    v_max_mps : (3,) per-axis speed limits (eq. 12-14), default 2 m/s each.
    t_max_s : float or None. Largest allowed t_f; None means 4 x the straight-line time plus 5 s.
    fixed_altitude : bool. Keep every waypoint at the start altitude (the paper's z = 2 m case).
    optimise_yaw : bool. Let the waypoints' yaw vary; otherwise yaw runs from start to goal yaw.
    torque_weights : (4,) diagonal of R (eq. 7).
    weighting : Weighting, the preference used to select the plan.
    aging : AgingModel for f5.
    """

    start: tuple[float, ...]
    goal: tuple[float, ...]
    world: World = field(default_factory=World)
    airframe: Airframe = TABLE1
    safety_radius_m: float = 0.3
    v_max_mps: tuple[float, float, float] = (2.0, 2.0, 2.0)
    t_max_s: float | None = None
    fixed_altitude: bool = False
    optimise_yaw: bool = False
    torque_weights: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    weighting: Weighting = field(default_factory=Weighting)
    aging: AgingModel = field(default_factory=PhysicalAging)
    name: str = "mission"
    moving_obstacles: tuple[MovingObstacle, ...] = ()
    via: tuple[tuple[float, ...], ...] = ()
    """Points to pass through (not stop at), in order: (x, y, z) m or (x, y, z, yaw) m/rad each."""
    energy_budget_j: float | None = None
    """Largest rotor shaft energy (J) the mission may use (the battery's usable energy), or None."""
    yaw_turns: tuple[str, ...] = ()
    """Per leg (start to the first via point, ..., last via point to goal): how yaw turns to the leg's end pose,
    one of YAW_TURNS; empty: the shorter way on every leg. Headings are angles on the circle: a goal yaw of pi
    and of -pi is the same goal."""
    checks: tuple[StateCheck, ...] = ()
    """Backends of the position checks, by name (:data:`uavplan.checks.CLEARANCE`, ``GEOFENCE``): e.g. exact
    clearance on the original geometry; without one the world's own signed distance (and geofence) is used.
    Injected by the caller: the planner never knows the collision backend."""
    constraints: tuple[Constraint, ...] = ()
    """Constraints beyond the built-in ones (:data:`uavplan.constraints.BUILTIN`): each penalised in the swarm,
    checked by the certificate and named when it makes the mission infeasible."""

    _constraints: ClassVar[dict[str, Interval]] = {
        "safety_radius_m": Interval(float, 0.0, 100.0),
        "energy_budget_j": Interval(float, 1.0, 1e9),  # 1 J is not a second of hover; 1 GJ no battery holds
        "t_max_s": Interval(float, 0.0, 86400.0, closed="right"),  # a day
    }

    @property
    def clearance_check(self) -> StateCheck:
        """The check that measures clearance to the static obstacles (:data:`uavplan.checks.CLEARANCE`)."""
        return next((c for c in self.checks if c.name == CLEARANCE), None) or WorldClearance()

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _pose("start", self.start))
        object.__setattr__(self, "goal", _pose("goal", self.goal))
        object.__setattr__(self, "via", tuple(_pose(f"via[{i}]", v) for i, v in enumerate(self.via)))
        turns = tuple(self.yaw_turns)
        if set(turns) <= {"shorter"}:  # the default, also after dataclasses.replace changed the via points
            turns = ("shorter",) * (len(self.via) + 1)
        if len(turns) != len(self.via) + 1 or any(t not in YAW_TURNS for t in turns):
            raise ParameterError(f"yaw_turns must give one of {YAW_TURNS} per leg ({len(self.via) + 1} legs), got "
                                 f"{self.yaw_turns!r}")
        object.__setattr__(self, "yaw_turns", turns)
        given = {k: getattr(self, k) for k in self._constraints if getattr(self, k) is not None}
        check_params("MissionProblem", given, {k: self._constraints[k] for k in given})
        v = np.asarray(self.v_max_mps, float)
        if v.shape != (3,) or np.any(~(v > 0)) or np.any(~np.isfinite(v)):
            raise ParameterError(f"v_max_mps must be 3 finite speeds > 0 m/s (x, y, z); got {self.v_max_mps!r}")
        object.__setattr__(self, "v_max_mps", tuple(float(x) for x in v))
        r = np.asarray(self.torque_weights, float)
        if r.shape != (4,) or np.any(r < 0) or np.any(~np.isfinite(r)):
            raise ParameterError(f"torque_weights must be 4 non-negative numbers (R diagonal); got {r.tolist()}")
        if self.fixed_altitude and any(v[2] != self.start[2] for v in self.via):
            raise MissionError(f"fixed_altitude needs every via point at the start altitude {self.start[2]} m, got "
                               f"{[v[2] for v in self.via]}")
        if self.fixed_altitude and self.start[2] != self.goal[2]:
            raise MissionError(
                f"fixed_altitude needs start and goal at one altitude, got z = {self.start[2]} m and "
                f"{self.goal[2]} m"
            )
        labelled = [("start", self.start), ("goal", self.goal), *((f"via[{i}]", v) for i, v in enumerate(self.via))]
        for label, pose in labelled:
            p = np.asarray(pose[:3])
            if self.world.bounds_excess(p) > 0:
                raise MissionError(
                    f"{label} {tuple(round(float(x), 3) for x in pose[:3])} lies outside the flight volume "
                    f"{self.world.bounds_min_m} .. {self.world.bounds_max_m}"
                )
            fence = self.world.geofence
            if fence is not None:
                part, d_f = fence.binding(p[None])
                if d_f < self.safety_radius_m:
                    raise MissionError(
                        f"vehicle {self.name!r}: {label} {tuple(round(float(x), 3) for x in pose[:3])} lies within the "
                        f"safety radius {self.safety_radius_m} m of the geofence's {fence.describe(part)} (clearance "
                        f"{d_f - self.safety_radius_m:.2f} m): the safety sphere must stay inside the fence"
                    )
            clear = self.clearance_check.check(p[None, :], self.world, self.safety_radius_m, Resolution())
            if not clear.ok:
                where = f"{label} {tuple(round(float(x), 3) for x in pose[:3])}"
                depth = "" if not math.isfinite(clear.margin_m) else (
                    f" (clearance {clear.margin_m:.2f} m with safety radius {self.safety_radius_m} m)")
                raise MissionError(f"vehicle {self.name!r}: {where} lies inside obstacle {clear.binding!r}{depth}")
        t_min = self.min_time_s
        if self.t_max_s is None:
            object.__setattr__(self, "t_max_s", 4.0 * t_min + 5.0)
        elif self.t_max_s < t_min:
            d = np.abs(np.subtract(self.goal[:3], self.start[:3]))
            raise MissionError(
                f"t_max_s = {self.t_max_s:g} s is too short: covering {np.linalg.norm(d):.3f} m "
                f"(per axis {tuple(round(float(x), 3) for x in d)} m) at v_max_mps {self.v_max_mps} needs at least "
                f"{t_min:.3f} s"
            )

    @property
    def route(self) -> Array:
        """(K + 2, 4) start, via points and goal (yaw as given)."""
        return np.asarray([self.start, *self.via, self.goal], float)

    @property
    def route_unwrapped(self) -> Array:
        """(K + 2, 4) the route with yaw continuous: each pose's yaw reached from the previous one by the turn
        of its leg (``yaw_turns``), starting at the start's yaw. This is what the trajectory's yaw passes."""
        r = self.route
        for k, turn in enumerate(self.yaw_turns):
            r[k + 1, 3] = r[k, 3] + turn_angle(r[k, 3], r[k + 1, 3], turn)
        return r

    @property
    def min_time_s(self) -> float:
        """A lower bound on t_f: the straight legs (start, via points, goal) flown at the per-axis limits (s)."""
        d = np.abs(np.diff(self.route[:, :3], axis=0))
        return float(np.sum(np.max(d / np.asarray(self.v_max_mps), axis=1)))

    @property
    def straight_distance_m(self) -> float:
        return float(np.linalg.norm(np.subtract(self.goal[:3], self.start[:3])))

    @property
    def route_length_m(self) -> float:
        """Length of the straight legs start, via points, goal (m)."""
        return float(np.sum(np.linalg.norm(np.diff(self.route[:, :3], axis=0), axis=1)))

    def waypoint_bounds(self, scale: float = 1.0, include: ArrayLike | None = None) -> tuple[Array, Array]:
        """Search box (3,), (3,) for intermediate waypoints, sized to the route and the obstacles near it.

        The box around the route (and ``include``, e.g. the seed routes: (K, 3) points) grows by ``scale`` x
        (half the route length + 2 m + 2 safety radii); every obstacle whose bounding box comes within its
        clearance (safety radius + 1 m) of the box then widens it to hold that bounding box plus the clearance
        (a detour round it must fit), until no further obstacle is reached; the result is clipped to the flight
        volume. ``scale`` = inf gives the whole flight volume (where it is bounded)."""
        pts = self.route[:, :3]
        if include is not None and np.size(include):
            pts = np.vstack([pts, np.asarray(include, float).reshape(-1, 3)])
        wlo, whi = np.asarray(self.world.bounds_min_m, float), np.asarray(self.world.bounds_max_m, float)
        grow = scale * (0.5 * self.route_length_m + 2.0 + 2.0 * self.safety_radius_m)
        with np.errstate(invalid="ignore"):  # inf - inf where an axis is unbounded
            lo, hi = pts.min(axis=0) - grow, pts.max(axis=0) + grow
        lo = np.where(np.isnan(lo), -np.inf, lo)
        hi = np.where(np.isnan(hi), np.inf, hi)
        boxes = self.world.boxes_m()
        pad = self.safety_radius_m + 1.0
        if boxes.shape[0] and np.isfinite(grow):
            for _ in range(16):  # each pass may reach obstacles beyond the previous box
                near = np.all((boxes[:, 0] <= hi + pad) & (boxes[:, 1] >= lo - pad), axis=1)
                blo, bhi = boxes[near, 0] - pad, boxes[near, 1] + pad
                new_lo = np.minimum(lo, np.where(np.isfinite(blo), blo, lo).min(axis=0, initial=np.inf))
                new_hi = np.maximum(hi, np.where(np.isfinite(bhi), bhi, hi).max(axis=0, initial=-np.inf))
                new_lo, new_hi = np.maximum(new_lo, wlo), np.minimum(new_hi, whi)
                if np.array_equal(new_lo, np.maximum(lo, wlo)) and np.array_equal(new_hi, np.minimum(hi, whi)):
                    break
                lo, hi = new_lo, new_hi
        lo = np.where(np.isfinite(wlo), np.maximum(lo, wlo), lo)
        hi = np.where(np.isfinite(whi), np.minimum(hi, whi), hi)
        return lo, hi


# ---- the constraint interface -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class SwarmSamples:
    """B candidates of ``problem`` as the swarm samples them: what a constraint's penalty reads.

    positions: (x, y, z), each (B, Mp) m, on the position grid (clearance, flight volume, separation);
    positions_tau: (B, Mp) or (1, Mp), their normalised times (t / t_f);
    derivatives: (5, 4, B, Md) time derivatives 0..4 of (x, y, z, yaw) on each candidate's dynamics grid;
    dt: (B, Md) quadrature weights of that grid, s; t_f: (B,) s;
    rotor_torques_nm: (4, B, Md); shaft_energy_j: (B,);
    route: (K + 2, 4) start, via points, goal with yaw continuous (:attr:`MissionProblem.route_unwrapped`);
    clearance_margin_m, limit_margin: how much the sampled limits are tightened (so the dense check passes);
    figures: per-candidate figures a constraint reports besides its penalty, by name (B,);
    compiled: the evaluator runs its compiled kernels (:attr:`uavplan.objectives.Evaluator.compiled`): a built-in
    penalty or objective may use one too (the same figures to round-off); any other may ignore it.
    """

    problem: MissionProblem
    positions: tuple[Array, Array, Array]
    positions_tau: Array
    t_f: Array
    derivatives: Array
    dt: Array
    rotor_torques_nm: Array
    shaft_energy_j: Array
    route: Array
    clearance_margin_m: float
    limit_margin: float
    figures: dict[str, Array] = field(default_factory=dict)
    compiled: bool = False

    @property
    def size(self) -> int:
        return int(self.t_f.size)


@dataclass(frozen=True)
class DenseTrace:
    """One trajectory sampled for the certificate: what a constraint's dense check reads.

    t_s: (N,) s, every ``resolution.dt_s`` or finer (consecutive positions no further apart than the clearance
    step); positions_m, velocities_mps: (N, 3); rotor_torques_nm: (N, 4); shaft_energy_j: trapezoid integral of
    the rotors' shaft power; ends: (3, 2, 4) position, velocity, acceleration of (x, y, z, yaw) at t = 0 and t_f;
    checks: the position backends (:attr:`MissionProblem.checks`); chunk: samples per block for a check that
    evaluates other trajectories at these times (bounded memory, and the same blocks as the certificate's own).
    """

    problem: MissionProblem
    trajectory: Trajectory
    resolution: Resolution
    t_s: Array
    positions_m: Array
    velocities_mps: Array
    rotor_torques_nm: Array
    shaft_energy_j: float
    ends: Array
    rest_to_rest: bool
    position_tol_m: float
    velocity_tol_mps: float
    yaw_tol_rad: float
    checks: tuple[StateCheck, ...]
    chunk: int


@dataclass(frozen=True)
class Infeasibility:
    """What the diagnosis of an infeasible mission tells a constraint: the least-violating candidate's
    trajectory, its mean violation per penalty column, and the column asked about."""

    problem: MissionProblem
    trajectory: Trajectory
    parts: dict[str, float]
    column: str
    shaft_energy_j: float
    """The candidate's rotor shaft energy on the swarm's grid, J."""
    turn_time_floor_s: float
    """The shortest t_f at which the route's yaw turns fit the rotor torques at hover thrust (0: no turn)."""
    clearance_margin_m: float = 0.0
    """The clearance the swarm asked beyond the safety radius (:class:`uavplan.objectives.Evaluator`), m."""

    @property
    def t_max_s(self) -> float:
        return float(self.problem.t_max_s or math.inf)


class Constraint(ABC):
    """A hard constraint of a mission: a batched penalty for the swarm (one or more mean-violation columns, eq.
    10-17), a dense check for the certificate, and a clause for the diagnosis of an infeasible mission (pymoo's
    named constraint outputs; OMPL's state validity checker).

    ``name`` names its check in a certificate; ``columns`` its penalty columns (the keys of omega and of a
    solution's ``violation_parts``), each described by ``docs``.
    """

    name: ClassVar[str]
    columns: ClassVar[tuple[str, ...]]
    docs: ClassVar[tuple[str, ...]]

    def active(self, problem: MissionProblem) -> bool:
        """Whether the constraint applies to ``problem`` (an inactive one has zero penalty and no check)."""
        return True

    def prepare(self, problem: MissionProblem, clearance_margin_m: float, limit_margin: float) -> Any:
        """Whatever the penalty needs that does not change between candidates, computed once per evaluator."""
        return None

    @abstractmethod
    def penalty(self, samples: SwarmSamples, prepared: Any) -> Array:
        """(B, len(columns)) mean violations, >= 0, exactly 0 where the sampled constraint holds."""

    @abstractmethod
    def check(self, trace: DenseTrace) -> CheckResult:
        """The certificate's verdict on the densely sampled trajectory."""

    def explain(self, why: Infeasibility) -> str:
        """One clause naming the limit and what relaxes it, for the mission's infeasibility message."""
        return f"{self.name}: the least-violating candidate violates it ({why.column} {why.parts[why.column]:.3g})"

    def decisive(self, why: Infeasibility) -> str | None:
        """A clause for a physical bound that makes the mission infeasible whatever the swarm found (it takes
        precedence over the largest violation), or None."""
        return None
