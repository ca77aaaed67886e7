"""The ``uavplan-fleet`` command line: one module per command, one error boundary.

Exit codes: 0 every plan certified, 1 infeasible, 2 bad input or usage, 70 a bug, 130 Ctrl-C, 143 SIGTERM
(:mod:`.boundary`). A failure is one line on stderr: a mission file's own error names file, line and field; every
other one starts ``uavplan-fleet:``; ``--debug`` adds the traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from importlib import import_module

from uavplan import __version__

from . import boundary
from .boundary import EXIT_BUG, EXIT_INTERRUPTED, EXIT_TERMINATED
from .common import EXIT_INFEASIBLE, EXIT_OK, EXIT_USAGE, PROG, Parser

__all__ = ["EXIT_BUG", "EXIT_INFEASIBLE", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_TERMINATED", "EXIT_USAGE",
           "build_parser", "main"]
DEBUG_HELP = "print the traceback of an error (for a bug report)"
COMMANDS = ("paper", "plan", "simulate", "serve", "watch", "replay", "px4", "aging", "validate", "schema")
"""Command modules, in the order ``--help`` lists them; each adds its sub-parsers with ``add_parser``. They are
imported once the signal handlers of the error boundary are in place (:func:`main`), so that Ctrl-C or SIGTERM
while the command loads its modules is one line, as it is later."""


def build_parser() -> Parser:
    parser = Parser(prog=PROG, description="Multi-vehicle mission planning for electric quadrotors.")
    parser.add_argument("--version", action="version", version=f"uavplan {__version__}")
    parser.add_argument("--debug", action="store_true", help=DEBUG_HELP)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        import_module(f".{command}", __name__).add_parser(sub)
    for p in sub.choices.values():  # also after the command: uavplan-fleet plan FILE --debug
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=DEBUG_HELP)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command behind the error boundary (:func:`.boundary.guarded`): its exit code, or one stderr line
    and the code of what went wrong."""
    argv = list(sys.argv[1:] if argv is None else argv)
    boundary.install()
    debug = boundary.debug_requested(argv)

    def run() -> int:
        args = build_parser().parse_args(argv)
        return int(args.run(args))

    return boundary.guarded(run, debug=debug)


if __name__ == "__main__":
    raise SystemExit(main())
