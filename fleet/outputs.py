"""What a certified run is delivered as: a list of outputs, each with its name, the files or folders it writes
into the staged run folder, and one write step.

:data:`OUTPUTS` holds the built-in ones in delivery order: the MAVLink exports (setpoint streams and the mission
files certified as flown), the MCAP archive, the rosbag2 bag, the Zenoh publication, the plans as ROS 2 topics,
and the aging ledger's record. The rules of a
run folder (:func:`is_run_folder`: which folders a new run may replace) follow from the outputs' ``writes``, and
the run's ``summary.json`` from their records. Staged outputs write into the staging folder before it is
committed (all or nothing, :class:`uavplan.io.atomic.StagedFolder`); the ledger record comes after, once
everything a flight needs is in place.
"""

from __future__ import annotations

import fnmatch
import json
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

from uavplan.errors import UavplanError
from uavplan.io.atomic import finite
from uavplan.io.mavlink import export_vehicle
from uavplan.io.zenoh_io import PlanPublisher

from .archive import write_run_archive
from .flights import FlightPlan
from .ledger import Ledger, Record, state_dir
from .mission import adapter
from .publish import publish_run
from .ros2 import BAG, Ros2Plans, settings_of, write_run_bag
from .run import Delivery, FleetRun
from .summary import FleetSummary


@dataclass
class DeliveryContext:
    """What an output's write step sees.

    run: the run being delivered (the flying vehicles only under ``--allow-partial``); summary and flights: its
    summary and exports as flown; folder: where to write (the staging folder of a staged output, the committed
    output folder after the commit; None without an output folder); publisher: the Zenoh publisher, or None;
    commit: the run is recorded in the aging ledger of ``state``; delivered: what the outputs before delivered;
    ros2: the publisher of the plans as ROS 2 topics (on the Zenoh publisher's session), or None.
    """

    run: FleetRun
    summary: FleetSummary
    flights: FlightPlan
    folder: Path | None
    publisher: PlanPublisher | None
    commit: bool
    state: str | None
    delivered: Delivery
    ros2: Ros2Plans | None = None


class Output(ABC):
    """One thing a certified run is delivered as.

    ``name`` keys its record in :class:`uavplan.fleet.run.Delivery`; ``writes`` are the patterns (``fnmatch``, on
    paths relative to the run folder, ``/`` between parts) of every file it writes into the run folder, e.g.
    ``"*.tlog"`` or ``"bag/*"`` for a folder; ``staged`` outputs run before the run folder is committed, the
    others after it.
    """

    name: ClassVar[str]
    writes: ClassVar[tuple[str, ...]] = ()
    staged: ClassVar[bool] = True

    @abstractmethod
    def wanted(self, ctx: DeliveryContext) -> bool:
        """Whether this run delivers the output (e.g. files only with an output folder)."""

    @abstractmethod
    def write(self, ctx: DeliveryContext) -> dict[str, Any]:
        """Deliver the run; returns the output's keys of ``summary.json``."""


class MavlinkExports(Output):
    """Every certified vehicle's setpoint stream (``.tlog``), and its mission files (``.plan``, ``.waypoints``)
    where the as-flown certificate holds."""

    name = "exports"
    writes = ("*.tlog", "*.plan", "*.waypoints")

    def wanted(self, ctx: DeliveryContext) -> bool:
        return ctx.folder is not None

    def write(self, ctx: DeliveryContext) -> dict[str, Any]:
        assert ctx.folder is not None  # wanted() holds
        run, flights = ctx.run, ctx.flights
        out = run.mission.outputs
        start_us = int(round(flights.start_at.timestamp())) * 1_000_000
        exports = {}
        for task in run.tasks:
            plan, f = run.result.plans[task.id], flights.vehicles[task.id]
            if plan.trajectory is None:
                continue
            exports[task.id] = export_vehicle(
                ctx.folder, task.id, plan.trajectory, run.origin, start_at_us=start_us, system_id=f.system_id,
                mission=f.mission if f.mission_file else None, start=flights.start_of(task.id),
                acceptance_radius_m=flights.model.acceptance_radius_m, rate_hz=float(out.setpoint_rate_hz),
                preroll_s=flights.model.settle_s, frame=out.setpoint_frame)
        return {"exports": exports}


class Archive(Output):
    """The MCAP archive of the run (``<site>.mcap``) for Foxglove and post-flight replay."""

    name = "archive"
    writes = ("*.mcap",)

    def wanted(self, ctx: DeliveryContext) -> bool:
        return ctx.folder is not None

    def write(self, ctx: DeliveryContext) -> dict[str, Any]:
        assert ctx.folder is not None  # wanted() holds
        path = write_run_archive(ctx.folder / f"{ctx.run.mission.site.name}.mcap", ctx.run, ctx.summary,
                                 committed=ctx.commit, flights=ctx.flights)
        return {"archive": path.name}


class Publication(Output):
    """Every certified plan and the fleet summary over Zenoh (:func:`uavplan.fleet.publish.publish_run`)."""

    name = "publication"

    def wanted(self, ctx: DeliveryContext) -> bool:
        return ctx.publisher is not None

    def write(self, ctx: DeliveryContext) -> dict[str, Any]:
        assert ctx.publisher is not None  # wanted() holds
        archive = ctx.delivered.get("archive")
        pub = publish_run(ctx.publisher, ctx.run, ctx.summary, {"archive": archive} if archive else None,
                          ctx.flights)
        ctx.delivered.notes.append(pub.note(ctx.run.mission.site.name))
        return {"published": pub.matched, "publication": pub.to_json()}


class Rosbag2Bag(Output):
    """The run as a rosbag2 bag in MCAP storage (``bag/``: plans, PX4 setpoint streams, /tf, the scene) for
    ``ros2 bag play`` (:func:`uavplan.fleet.ros2.write_run_bag`); with the mission's ``outputs.ros2.bag`` or
    ``enabled``."""

    name = "rosbag2"
    writes = (f"{BAG}/*",)

    def __init__(self, enabled: bool | None = None) -> None:
        self.enabled = enabled

    def wanted(self, ctx: DeliveryContext) -> bool:
        spec = ctx.run.mission.outputs.ros2
        return ctx.folder is not None and (self.enabled if self.enabled is not None
                                           else spec is not None and spec.bag)

    def write(self, ctx: DeliveryContext) -> dict[str, Any]:
        assert ctx.folder is not None  # wanted() holds
        out = ctx.run.mission.outputs
        settings = ctx.ros2.settings if ctx.ros2 is not None else settings_of(out.ros2)
        return {"rosbag2": write_run_bag(ctx.folder / BAG, ctx.run, ctx.flights, settings,
                                         rate_hz=float(out.setpoint_rate_hz), preroll_s=ctx.flights.model.settle_s)}


class Ros2Topics(Output):
    """Every certified plan as ROS 2 topics over rmw_zenoh (:class:`uavplan.fleet.ros2.Ros2Plans`)."""

    name = "ros2"

    def wanted(self, ctx: DeliveryContext) -> bool:
        return ctx.ros2 is not None

    def write(self, ctx: DeliveryContext) -> dict[str, Any]:
        assert ctx.ros2 is not None  # wanted() holds
        return {"ros2": ctx.ros2.publish_run(ctx.run, ctx.flights)}


class LedgerRecord(Output):
    """The certified plans recorded as flown in the aging ledger (``--commit``), after every other output: the
    run counts as flown only once everything a flight needs is in place."""

    name = "ledger"
    staged = False

    def wanted(self, ctx: DeliveryContext) -> bool:
        return ctx.commit

    def write(self, ctx: DeliveryContext) -> dict[str, Any]:
        run = ctx.run
        with Ledger(state_dir(ctx.state)) as ledger:
            try:
                after = ledger.commit(ledger_records(run))
            except UavplanError as exc:
                archive = ctx.delivered.get("archive")
                hint = (f"uavplan-fleet replay {ctx.folder / archive} --commit" if archive and ctx.folder
                        else "uavplan-fleet plan --commit")
                raise type(exc)(f"{exc}; the outputs are written but run {run.run_id} is not recorded: "
                                f"record it with '{hint}'") from None
        return {"ledger": {"path": str(ledger.path), "run_id": run.run_id,
                           "after": {k: finite(v.to_dict()) for k, v in after.items()}}}


OUTPUTS: tuple[Output, ...] = (MavlinkExports(), Archive(), Rosbag2Bag(), Publication(), Ros2Topics(),
                                LedgerRecord())
"""The built-in outputs, in delivery order."""


def ledger_records(run: FleetRun, source: str = "plan") -> list[Record]:
    """One ledger record per certified vehicle of the run."""
    out = []
    for task in run.tasks:
        plan = run.result.plans[task.id]
        a = None if plan.certificate is None else plan.certificate.aging
        if a is None or not plan.certified:
            continue
        out.append(Record.from_assessment(
            a.to_dict(), run_id=run.run_id, serial=run.identities[task.id],
            airframe=run.mission.vehicle(task.id).airframe, source=source, site=run.result.site, vehicle=task.id,
            mission_hash=run.mission.content_hash(), **adapter.pack_record(run.mission, task.id)))  # type: ignore[arg-type]
    return out


def deliver(outputs: Sequence[Output], ctx: DeliveryContext, *, staged: bool) -> None:
    """Run the wanted outputs of one phase (``staged``: before the commit) in order, recording each."""
    for output in outputs:
        if output.staged == staged and output.wanted(ctx):
            ctx.delivered.records[output.name] = output.write(ctx)


SUMMARY = "summary.json"
PLOTS = ("*.png", "*/*.png")
"""What ``uavplan-fleet replay --plots`` may add to a run folder."""


def run_patterns(outputs: Sequence[Output]) -> tuple[str, ...]:
    """Every file a run folder of these outputs may hold: the summary, each output's ``writes``, replay's plots."""
    return (SUMMARY, *(p for o in outputs for p in o.writes), *PLOTS)


def is_run_folder(folder: Path, outputs: Sequence[Output] = OUTPUTS) -> bool:
    """Whether ``folder`` holds an earlier uavplan run (its summary.json, with a run id, and only files that a run
    of ``outputs`` writes), which a new run may replace as a whole."""
    patterns = run_patterns(outputs)
    try:
        summary = json.loads((folder / SUMMARY).read_text())
        files = [p for p in folder.rglob("*") if not any(part.startswith(".") for part in p.relative_to(folder).parts)]
    except (OSError, ValueError):
        return False
    if not (isinstance(summary, dict) and "run_id" in summary):
        return False
    for p in files:
        rel = p.relative_to(folder).as_posix()
        if p.is_dir():
            continue
        if not (p.is_file() and any(fnmatch.fnmatchcase(rel, pat) and rel.count("/") == pat.count("/")
                                    for pat in patterns)):
            return False
    return True
