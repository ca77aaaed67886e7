"""The MCAP writer and reader on their own: round trip, all-or-nothing writes, recovery of an unfinished file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from uavplan.io.archive import ArchiveWarning, ArchiveWriter, read_archive

SCHEMA = {"title": "test.Point", "type": "object", "properties": {"x": {"type": "number"}}}


def write(path: Path, n: int, chunk_size: int = 512) -> None:
    with ArchiveWriter(path, channel_metadata={"epoch_ns": "0"}, chunk_size=chunk_size) as w:
        w.schema("test.Point", SCHEMA)
        w.channel("/a", "test.Point")
        w.channel("/b", "test.Point", metadata={"unit": "m"})
        w.metadata("run", {"id": "r1"})
        w.attach("notes.txt", "text/plain", b"hello", 5)
        for k in range(n):
            w.put("/a" if k % 2 == 0 else "/b", 1000 * k, {"x": float(k)})


def test_round_trip_with_an_independent_reader(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    write(path, 40)
    got = read_archive(path)
    assert got.complete and got.schemas == {"/a": "test.Point", "/b": "test.Point"}
    assert [m for _, m in got.messages["/a"]] == [{"x": float(k)} for k in range(0, 40, 2)]
    assert [t for t, _ in got.messages["/b"]] == [1000 * k for k in range(1, 40, 2)]
    assert got.metadata == {"run": {"id": "r1"}} and got.attachments == {"notes.txt": b"hello"}
    with path.open("rb") as fh:  # mcap's own seeking reader agrees, schema text and channel metadata included
        summary = make_reader(fh).get_summary()
        assert summary is not None
        channels = {c.topic: c for c in summary.channels.values()}
        assert channels["/b"].metadata == {"epoch_ns": "0", "unit": "m"}
        schema = next(iter(summary.schemas.values()))
        assert schema.encoding == "jsonschema" and json.loads(schema.data) == SCHEMA
        fh.seek(0)
        assert sum(1 for _ in make_reader(fh).iter_messages()) == 40


def test_nan_is_null_in_json(tmp_path: Path) -> None:
    """JSON has no NaN or infinity: a message that holds one stores null there (a reader never meets NaN)."""
    path = tmp_path / "a.mcap"
    with ArchiveWriter(path) as w:
        w.schema("test.Point", SCHEMA)
        w.channel("/a", "test.Point")
        w.put("/a", 0, {"x": float("nan"), "y": float("inf")})
    assert read_archive(path).messages["/a"][0][1] == {"x": None, "y": None}


def test_a_failed_write_leaves_nothing(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"

    def fill() -> None:
        with ArchiveWriter(path) as w:
            w.schema("test.Point", SCHEMA)
            w.channel("/a", "test.Point")
            w.put("/a", 0, {"x": 1.0})
            w.put("/a", 1, {"x": object()})  # no JSON for it: the write fails midway

    with pytest.raises(TypeError, match="not JSON serializable"):
        fill()
    assert list(tmp_path.iterdir()) == []  # neither the archive nor its temporary file


def test_an_earlier_archive_survives_a_failed_rewrite(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    write(path, 4)
    before = path.read_bytes()
    with pytest.raises(KeyError), ArchiveWriter(path) as w:
        w.put("/undeclared", 0, {})
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["a.mcap"]


def test_unfinished_file_is_recovered_chunk_by_chunk(tmp_path: Path) -> None:
    path = tmp_path / "a.mcap"
    write(path, 400, chunk_size=256)
    raw, full = path.read_bytes(), read_archive(path)
    recovered = []
    for frac in (0.1, 0.3, 0.5, 0.7, 0.9):
        cut = tmp_path / f"cut{frac}.mcap"
        cut.write_bytes(raw[: int(len(raw) * frac)])
        with pytest.warns(ArchiveWarning, match="not finished"):
            got = read_archive(cut)
        assert not got.complete
        for topic, msgs in got.messages.items():  # exactly the start of each channel, nothing invented
            assert msgs == full.messages[topic][: len(msgs)]
        recovered.append(sum(len(v) for v in got.messages.values()))
    assert recovered == sorted(recovered) and 0 < recovered[0] < recovered[-1] <= 400  # the summary is the tail
