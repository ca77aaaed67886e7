"""Errors of the fleet wing, below the core's tree (:mod:`uavplan.errors`):

UavplanError
├── MissionError
│   └── MissionFileError   a mission file (or a mesh it names) that cannot be read or does not follow the schema
├── LedgerError            the aging ledger cannot be read or written as asked
├── ReplayError            an archive or flight log that cannot be used as asked
├── SimulationError        a run's output folder that cannot be simulated as asked
└── UsageError             a command-line option that cannot be used (a missing file, a malformed endpoint)
"""

from __future__ import annotations

from collections.abc import Sequence

from uavplan.errors import MissionError, UavplanError


class MissionFileError(MissionError):
    """A mission file that cannot be read or does not follow the schema.

    The message is one line, ``file:line: field.path: what must hold, got what was found``, for the first
    problem by line; ``errors`` holds every problem found as (line, path, text), sorted by line.
    """

    def __init__(self, text: str, *, source: str | None = None, line: int | None = None, path: str = "",
                 errors: Sequence[tuple[int | None, str, str]] | None = None) -> None:
        self.source, self.line, self.path, self.text = source, line, path, text
        self.errors: list[tuple[int | None, str, str]] = list(errors) if errors else [(line, path, text)]
        super().__init__(self._render())

    def _render(self) -> str:
        where = ""
        if self.source is not None:
            where = f"{self.source}:{self.line}: " if self.line is not None else f"{self.source}: "
        msg = where + (f"{self.path}: " if self.path else "") + self.text
        if len(self.errors) > 1:
            n = len(self.errors) - 1
            msg += f" (and {n} more error{'s' if n > 1 else ''})"
        # one line, printable on any terminal
        return " ".join(msg.split()).encode("utf-8", "backslashreplace").decode("utf-8")


class LedgerError(UavplanError):
    """The ledger cannot be read or written as asked."""


class ReplayError(UavplanError):
    """The archive or flight log cannot be used as asked."""


class SimulationError(UavplanError):
    """A run's output folder (summary, archive, exports) that cannot be simulated as asked."""


class UsageError(UavplanError):
    """A command-line option that cannot be used as given (a missing file, a malformed endpoint)."""
