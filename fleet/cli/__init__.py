"""The ``uavplan-fleet`` command line: one module per command, one error boundary.

Exit codes: 0 every plan certified, 1 infeasible, 2 bad input or usage. An expected failure is one line on
stderr: a mission file's own error names file, line and field; every other one starts ``uavplan-fleet:``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from uavplan import __version__
from uavplan.errors import UavplanError

from ..errors import MissionFileError
from . import aging, paper, plan, replay, schema, serve, simulate, validate, watch
from .common import EXIT_INFEASIBLE, EXIT_OK, EXIT_USAGE, PROG, Parser

__all__ = ["EXIT_INFEASIBLE", "EXIT_OK", "EXIT_USAGE", "build_parser", "main"]
COMMANDS = (paper, plan, simulate, serve, watch, replay, aging, validate, schema)
"""Command modules, in the order ``--help`` lists them; each adds its sub-parsers with ``add_parser``."""


def build_parser() -> Parser:
    parser = Parser(prog=PROG, description="Multi-vehicle mission planning for electric quadrotors.")
    parser.add_argument("--version", action="version", version=f"uavplan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args))
    except MissionFileError as exc:  # names its file and line first, as a compiler would
        print(exc, file=sys.stderr)
        return EXIT_USAGE
    except UavplanError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    raise SystemExit(main())
