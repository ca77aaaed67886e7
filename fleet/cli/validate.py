"""``uavplan-fleet validate FILE``: check a mission file."""

from __future__ import annotations

import argparse

from .common import EXIT_OK, Parser


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    p = sub.add_parser("validate", help="check a mission file and exit", description="Check a mission file: "
                       "exit 0 and one OK line, or exit 2 with one line naming file, line and field.")
    p.add_argument("file", help="mission file (YAML)")
    p.set_defaults(run=run)


def _count(n: int, what: str) -> str:
    return f"{n} {what}" + ("" if n == 1 else "s")


def run(args: argparse.Namespace) -> int:
    """An OK line and 0; a bad file raises its one-line MissionFileError (exit 2)."""
    import sys

    from ..mission import mesh_warnings, validate_file

    mission = validate_file(args.file)
    for note in mesh_warnings(mission):  # an open mesh is flown as closed across its openings: say so
        print(f"uavplan-fleet: warning: {note}", file=sys.stderr)
    print(f"OK: {args.file}: site {mission.site.name!r}, {_count(len(mission.vehicles), 'vehicle')}, "
          f"{_count(len(mission.obstacles), 'obstacle')}")
    return EXIT_OK
