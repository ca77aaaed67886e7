"""How a run says where it is. The pipeline reports to one callable, ``progress(vehicle_id, event)``: a vehicle's
state (``planning``, ``certified``, ``failed: ...``), or with :data:`PHASE` as the vehicle id the start of a phase
(:func:`phase_event`: its name and how many vehicles it concerns). A terminal shows a live table
(:mod:`uavplan.fleet.cli.plan`); a batch job (stderr a log file, CI, a service) gets :class:`ProgressLog`'s plain
lines: one per phase with its time, and at most one every ``every_s`` with the count done and the time left.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol


class TextStream(Protocol):
    """Where the lines go (stderr, a log file)."""

    def write(self, s: str, /) -> int: ...

    def flush(self) -> None: ...


PHASE = ""
"""The vehicle id of a phase event."""
FINAL = ("planned", "certified", "failed")
"""Events that end a vehicle's part of a phase (a ``failed: why`` counts too)."""


def phase_event(name: str, vehicles: int) -> tuple[str, str]:
    """The (vehicle id, event) that starts phase ``name`` over ``vehicles`` vehicles (0: not counted)."""
    return PHASE, f"{name}:{vehicles}"


def parse_phase(event: str) -> tuple[str, int]:
    name, _, n = event.rpartition(":")
    return name, int(n) if n.isdigit() else 0


def _vehicles(n: int) -> str:
    return f"{n} vehicle{'' if n == 1 else 's'}"


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


class ProgressLog:
    """Plain progress lines for a run whose stderr is not a terminal.

    ``uavplan-fleet: <site>: planning 1000 vehicles`` when a phase starts, ``... planning done in 2:31`` when the
    next one does (or :meth:`close`), and within a phase, at most every ``every_s``, ``... planning 340/1000
    vehicles, 0:52 elapsed, about 1:41 left`` (the rate so far, extrapolated). A run that is over within
    ``quiet_s`` prints none of it (its result, or its one error line, says all); one that is not prints the
    lines held back so far as soon as it passes ``quiet_s``.
    """

    def __init__(self, site: str, stream: TextStream, *, every_s: float = 10.0, quiet_s: float = 10.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.site, self.stream, self.every_s, self.quiet_s, self.clock = site, stream, every_s, quiet_s, clock
        self.name: str | None = None
        self.total = 0
        self.done: set[str] = set()
        self.start = self.t0 = self.last = clock()
        self.held: list[str] | None = []  # lines of the quiet start; None once they are out

    def _say(self, text: str) -> None:
        line = f"uavplan-fleet: {self.site}: {text}"
        if self.held is not None and self.clock() - self.start < self.quiet_s:
            self.held.append(line)
            return
        if self.held is not None:
            for earlier in self.held:
                print(earlier, file=self.stream)
            self.held = None
        print(line, file=self.stream, flush=True)

    def _end(self) -> None:
        if self.name is not None:
            self._say(f"{self.name} done in {_clock(self.clock() - self.t0)}")
        self.name = None

    def __call__(self, vehicle_id: str, event: str) -> None:
        now = self.clock()
        if vehicle_id == PHASE:
            self._end()
            self.name, self.total = parse_phase(event)
            self.done, self.t0, self.last = set(), now, now
            self._say(f"{self.name} {_vehicles(self.total)}" if self.total else str(self.name))
            return
        if event.startswith(FINAL):
            self.done.add(vehicle_id)
        if self.name is None or now - self.last < self.every_s:
            if self.held and now - self.start >= self.quiet_s:  # past the quiet start: out with what was held
                self._say(f"{self.name}, {_clock(now - self.t0)} so far")
            return
        self.last = now
        n, elapsed = len(self.done), now - self.t0
        left = "" if not (self.total and n) else (
            f", about {_clock(elapsed / n * (self.total - n))} left" if n < self.total else "")
        count = f"{n}/{_vehicles(self.total)}" if self.total else _vehicles(n)
        self._say(f"{self.name} {count}, {_clock(elapsed)} elapsed{left}")

    def close(self) -> None:
        """End the last phase (its line with the time); a run within the quiet start says nothing."""
        if self.held is not None and self.clock() - self.start < self.quiet_s:
            self.held = None
            return
        self._end()
