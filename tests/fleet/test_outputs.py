"""A new output in one module and one entry: an output defined here, which writes a folder into the run, is
staged, delivered all or nothing and replaced by the next run like the built-in ones."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from tests.fleet.test_ledger import fast_paper
from uavplan.fleet.mission import load_mission
from uavplan.fleet.outputs import OUTPUTS, DeliveryContext, Output, is_run_folder
from uavplan.fleet.pipeline import plan_and_deliver
from uavplan.io.atomic import OutputError


class TrackFolder(Output):
    """A folder ``tracks/`` with one CSV of 1 Hz ENU samples per vehicle and an index naming the run."""

    name = "tracks"
    writes = ("tracks/*",)

    def __init__(self) -> None:
        self.seen: list[Path] = []

    def wanted(self, ctx: DeliveryContext) -> bool:
        return ctx.folder is not None

    def write(self, ctx: DeliveryContext) -> dict[str, Any]:
        assert ctx.folder is not None
        self.seen.append(ctx.folder)
        folder = ctx.folder / "tracks"
        folder.mkdir()
        for task in ctx.run.tasks:
            traj = ctx.run.result.plans[task.id].trajectory
            assert traj is not None
            rows = [f"{t},{','.join(f'{x:.3f}' for x in traj.positions([float(t)])[0])}"
                    for t in range(int(traj.t_f) + 1)]
            (folder / f"{task.id}.csv").write_text("\n".join(rows) + "\n")
        (folder / f"run-{ctx.run.run_id}.txt").write_text(ctx.run.run_id)
        return {"tracks": {"folder": "tracks", "vehicles": len(ctx.run.tasks)}}


class Refuses(Output):
    """An output that fails after the others have written into the staging folder."""

    name = "refuses"

    def wanted(self, ctx: DeliveryContext) -> bool:
        return True

    def write(self, ctx: DeliveryContext) -> dict[str, Any]:
        raise OutputError("the refusing output refuses")


def _tree(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.e2e
def test_an_output_that_writes_a_folder_is_staged_delivered_and_replaced(tmp_path: Path) -> None:
    mission = load_mission(fast_paper(tmp_path))
    out = tmp_path / "run"
    tracks = TrackFolder()
    outputs = (*OUTPUTS, tracks)
    first = plan_and_deliver(mission, out_dir=out, outputs=outputs)
    # written into the staging folder beside the output folder, not into the output folder itself
    assert tracks.seen[0].parent == out.parent and tracks.seen[0].name.startswith(f".{out.name}.")
    assert not tracks.seen[0].exists()  # the staging folder became the output folder
    summary = json.loads((out / "summary.json").read_text())
    assert summary["tracks"] == {"folder": "tracks", "vehicles": 1}
    files = _tree(out)
    expected = {"summary.json", "paper.mcap", "uav1.tlog", "tracks/uav1.csv", f"tracks/run-{first.run.run_id}.txt"}
    assert expected <= set(files)
    traj = first.run.result.plans["uav1"].trajectory
    assert traj is not None
    last = files["tracks/uav1.csv"].decode().splitlines()[-1].split(",")
    assert float(last[0]) == int(traj.t_f)

    # the folder is a run's folder for these outputs (not for the built-in ones alone) and the next run replaces it
    assert is_run_folder(out, outputs) and not is_run_folder(out, OUTPUTS)
    second = plan_and_deliver(mission, out_dir=out, seed=5, outputs=outputs)
    files = _tree(out)
    assert f"tracks/run-{second.run.run_id}.txt" in files and f"tracks/run-{first.run.run_id}.txt" not in files

    # all or nothing: an output failing after this one leaves the output folder exactly as it was
    with pytest.raises(OutputError, match="refuses"):
        plan_and_deliver(mission, out_dir=out, seed=6, outputs=(*outputs, Refuses()))
    assert _tree(out) == files
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(f".{out.name}.")] == []  # nothing staged left
    # and a run of the built-in outputs alone refuses the folder as another program's
    with pytest.raises(OutputError, match="holds files that are not a uavplan run's"):
        plan_and_deliver(mission, out_dir=out, seed=7)
