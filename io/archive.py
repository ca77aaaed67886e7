"""MCAP archives (zstd chunks), viewable in Foxglove: an atomic writer of JSON messages with JSON Schemas,
attachments and metadata, and a reader that recovers what an unfinished file holds.

The writer knows no fleet: channels, schemas and messages are given to it (``uavplan.fleet.archive`` assembles
a run's archive; ``uavplan-fleet watch --record`` records what it receives). The file is written under a
temporary name and renamed when complete; a writer killed before that leaves no archive behind. Reading an
archive whose writer died anyway (a copy, a disk error) falls back to a linear scan of its complete chunks.
"""

from __future__ import annotations

import json
import struct
import warnings
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import orjson
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from uavplan import __version__
from uavplan.errors import UavplanError

from .atomic import atomic_write


class ArchiveWarning(UserWarning):
    """The archive was not finished (its writer died): only complete chunks were read."""


class ArchiveWriter:
    """Write one MCAP file atomically: ``with ArchiveWriter(path) as w: w.channel(...); w.put(...)``.

    Parameters
    ----------
    path : the archive; written as a temporary file beside it and renamed when the block ends cleanly.
    channel_metadata : metadata of every channel (e.g. the epoch of the log times and the frame).
    library : the writer's name in the file's header.
    chunk_size : bytes per zstd chunk.
    """

    def __init__(self, path: Path, *, channel_metadata: dict[str, str] | None = None,
                 library: str = f"uavplan {__version__}", chunk_size: int = 1 << 20) -> None:
        self.path, self.library, self.chunk_size = path, library, chunk_size
        self.channel_metadata = dict(channel_metadata or {})
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._stack = ExitStack()
        self._writer: Writer | None = None

    def __enter__(self) -> Self:
        fh = self._stack.enter_context(atomic_write(self.path, "wb"))
        self._writer = Writer(fh, compression=CompressionType.ZSTD, chunk_size=self.chunk_size)
        self._writer.start(profile="", library=self.library)
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        try:
            if exc_type is None and self._writer is not None:
                self._writer.finish()
        finally:
            self._writer = None
            self._stack.__exit__(exc_type, exc, tb)  # renames the file into place only on success

    @property
    def _w(self) -> Writer:
        if self._writer is None:
            raise RuntimeError("ArchiveWriter used outside its with block")
        return self._writer

    def schema(self, name: str, text: bytes | dict[str, Any]) -> None:
        """Register a JSON Schema by name (once; later registrations of the name are ignored)."""
        if name not in self._schemas:
            data = text if isinstance(text, bytes) else json.dumps(text).encode()
            self._schemas[name] = self._w.register_schema(name, "jsonschema", data)

    def channel(self, topic: str, schema: str, metadata: dict[str, str] | None = None) -> None:
        """Declare ``topic`` with JSON messages of the registered ``schema`` (once per topic)."""
        if topic not in self._channels:
            meta = {**self.channel_metadata, **(metadata or {})}
            self._channels[topic] = self._w.register_channel(topic, "json", self._schemas[schema], metadata=meta)

    def put(self, topic: str, t_ns: int, message: Any) -> None:
        """One JSON message on a declared topic (orjson: NaN and infinities as null; NumPy arrays as lists),
        logged and published at ``t_ns``."""
        self.put_bytes(topic, t_ns, orjson.dumps(message, option=orjson.OPT_SERIALIZE_NUMPY))

    def put_bytes(self, topic: str, t_ns: int, data: bytes, publish_ns: int | None = None) -> None:
        """One message already encoded as JSON bytes, logged at ``t_ns`` and published at ``publish_ns``
        (default ``t_ns``)."""
        self._w.add_message(self._channels[topic], log_time=t_ns,
                            publish_time=t_ns if publish_ns is None else publish_ns, data=data)

    def attach(self, name: str, media_type: str, data: bytes, t_ns: int = 0) -> None:
        self._w.add_attachment(t_ns, t_ns, name, media_type, data)

    def metadata(self, name: str, values: dict[str, str]) -> None:
        self._w.add_metadata(name, values)


@dataclass
class ArchiveContents:
    """What :func:`read_archive` recovers."""

    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)  # topic -> [(log_time_ns, json)]
    schemas: dict[str, str] = field(default_factory=dict)  # topic -> schema name
    complete: bool = True


def _codec_errors() -> tuple[type[Exception], ...]:
    """Exceptions of the chunk decompressor (zstd: uavplan's archives use no other) on damaged bytes."""
    try:
        import zstandard
    except ImportError:  # pragma: no cover - mcap's zstd support is a dependency
        return ()
    return (zstandard.ZstdError,)


_CODEC_ERRORS = _codec_errors()
_SUMMARY_ERRORS: tuple[type[Exception], ...] = (McapError, ValueError, EOFError, OSError, struct.error, *_CODEC_ERRORS)
_SCAN_ERRORS: tuple[type[Exception], ...] = (McapError, ValueError, EOFError, struct.error, *_CODEC_ERRORS)


def _ends_with_magic(path: Path) -> bool:
    with open(path, "rb") as fh:
        fh.seek(0, 2)
        if fh.tell() < 16:
            return False
        fh.seek(-8, 2)
        return fh.read(8) == _MAGIC


_MAGIC = b"\x89MCAP0\r\n"


class ArchiveError(UavplanError):
    """An archive that cannot be read at all (not MCAP, or damaged from its start)."""


def read_archive(path: Path) -> ArchiveContents:
    """Every channel's messages, metadata and attachments. An unfinished archive (writer killed) is read by a
    linear scan of its complete chunks, with an ArchiveWarning saying so."""
    out = ArchiveContents()
    with open(path, "rb") as fh:
        try:
            reader = make_reader(fh)
            summary = reader.get_summary()
            if summary is None:
                raise McapError("no summary")
            for m in reader.iter_metadata():
                out.metadata[m.name] = dict(m.metadata)
            for a in reader.iter_attachments():
                out.attachments[a.name] = a.data
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                out.schemas[channel.topic] = schema.name if schema else ""
                out.messages.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
            return out
        except _SUMMARY_ERRORS:  # no usable summary: scan instead
            pass
    # linear scan of whatever is complete
    from mcap.records import Attachment, Channel, Message, Metadata, Schema

    with open(path, "rb") as fh:
        if fh.read(8) != _MAGIC:
            raise ArchiveError(f"archive {path}: not an MCAP file (it does not start with the MCAP magic bytes)")
    out = ArchiveContents(complete=False)
    damaged = False
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, int]] = {}
    with open(path, "rb") as fh:
        try:
            for rec in StreamReader(fh, skip_magic=False).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
                elif isinstance(rec, Channel):
                    channels[rec.id] = (rec.topic, rec.schema_id)
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    topic, s = channels[rec.channel_id]
                    out.schemas[topic] = schemas.get(s, "")
                    out.messages.setdefault(topic, []).append((rec.log_time, json.loads(rec.data)))
                elif isinstance(rec, Metadata):
                    out.metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Attachment):
                    out.attachments[rec.name] = rec.data
        except _SCAN_ERRORS as exc:  # the torn end of the file, or a damaged record: stop there
            # a chunk that does not decompress, or a finished file (closing magic bytes) that cannot be read:
            # damaged, not cut short
            damaged = isinstance(exc, _CODEC_ERRORS) or _ends_with_magic(path)
    n = sum(len(v) for v in out.messages.values())
    if n == 0 and damaged:
        raise ArchiveError(f"archive {path}: no readable message (not an MCAP file written by uavplan, or "
                           f"damaged before its first chunk): plan again or use another copy")
    why = "is damaged (a record cannot be read)" if damaged else "was not finished (its writer stopped early)"
    warnings.warn(f"{path}: the archive {why}; recovered {n} messages from its complete chunks", ArchiveWarning,
                  stacklevel=2)
    for v in out.messages.values():
        v.sort(key=lambda m: m[0])
    return out


def extend_archive(path: Path, add: Callable[[ArchiveWriter], None]) -> None:
    """Rewrite the archive at ``path`` with everything it holds (schemas, channels, messages, attachments,
    metadata, byte for byte) and what ``add`` writes into it, atomically: a reader sees the old archive or
    the new one. The archive must be complete (an unfinished one is replayed, not extended)."""
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        if reader.get_summary() is None:
            raise McapError(f"{path}: the archive was not finished; it cannot be extended")
        with ArchiveWriter(path) as w:
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                if schema is not None:
                    w.schema(schema.name, bytes(schema.data))
                    w.channel(channel.topic, schema.name, dict(channel.metadata))
                w.put_bytes(channel.topic, message.log_time, bytes(message.data))
            for a in reader.iter_attachments():
                w.attach(a.name, a.media_type, bytes(a.data), a.log_time)
            for m in reader.iter_metadata():
                w.metadata(m.name, dict(m.metadata))
            add(w)
