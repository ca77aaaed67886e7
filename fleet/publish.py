"""A certified fleet run over Zenoh: every vehicle's plan payload and the fleet summary, through a
:class:`uavplan.io.zenoh_io.PlanPublisher`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from uavplan.io.messages import plan_payload
from uavplan.io.zenoh_io import PlanPublisher

from .flights import FlightPlan
from .run import FleetRun
from .summary import FleetSummary, VehicleSummary


def aging_payload(run_id: str, row: VehicleSummary) -> dict[str, Any] | None:
    """The predicted aging of one vehicle's plan: serial, the exact increment per component, f5, and the damage
    before and after (life fractions); None without a certified plan."""
    inc = row.aging_increment
    if inc is None:
        return None
    return {"run_id": run_id, "serial": row.serial, "predicted_increment": inc["damage"], "f5": inc["f5"],
            "flight_time_s": inc["flight_time_s"], "depth_of_discharge": inc["depth_of_discharge"],
            "before": row.aging_before, "after": row.aging_after}


@dataclass(frozen=True)
class Publication:
    """What a run's publication reached: plans put, and plans whose key had a remote subscriber at that moment
    (Zenoh's matching status: a yes/no per key; Zenoh does not count subscribers)."""

    sent: int
    matched: int
    via: str = ""
    """How the session reached others (the rendezvous line of :func:`uavplan.io.zenoh_io.open_rendezvous`)."""

    def to_json(self) -> dict[str, Any]:
        return {"sent": self.sent, "matched": self.matched, "via": self.via}

    def note(self, site: str) -> str:
        """The console line: how many plans reached a subscriber, and a warning when none did."""
        key = f"uavplan/{site}/<vehicle>/plan"
        if self.matched == 0 and self.sent:
            return (f"warning: {self.sent} plans published on {key} but no subscriber matched: nobody received "
                    f"them ({self.via}); start 'uavplan-fleet watch' or 'serve' first, or replay the archive with "
                    f"'uavplan-fleet replay FILE.mcap --publish'")
        return f"published {self.sent} plans on {key}, {self.matched} to a matching subscriber ({self.via})"


def publish_run(pub: PlanPublisher, run: FleetRun, summary: FleetSummary,
                extra: dict[str, Any] | None = None, flights: FlightPlan | None = None) -> Publication:
    """Publish every certified vehicle plan of a run and then the fleet summary (with ``extra`` keys, e.g. the
    archive's name); returns how many plans were sent and how many had a matching subscriber. With
    ``flights``, each payload carries its certified mission file's items and says which exports are certified
    as flown."""
    mission = run.mission
    sent = matched = 0
    for task in run.tasks:
        plan = run.result.plans[task.id]
        if not plan.certified or plan.trajectory is None:
            continue
        row = summary.vehicle(task.id)
        items = [] if flights is None else flights.items(task.id, run.origin)
        matched += pub.publish_plan(task.id, plan_payload(
            site=mission.site.name, mission_id=mission.content_hash(), vehicle=task.id,
            airframe=mission.vehicle(task.id).airframe, objectives=row.to_json(), trajectory=plan.trajectory,
            origin=run.origin, mission_items=items, certified=True, aging=aging_payload(run.run_id, row),
            exports=None if flights is None else flights.exports_json(task.id)))
        sent += 1
    pub.publish_fleet({**summary.to_json(), **(extra or {})})
    return Publication(sent, matched, pub.via)
