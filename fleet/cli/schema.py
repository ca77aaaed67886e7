"""``uavplan-fleet schema``: print the mission file format's JSON Schema."""

from __future__ import annotations

import argparse
import json

from .common import EXIT_OK, Parser


def add_parser(sub: argparse._SubParsersAction[Parser]) -> None:
    s = sub.add_parser("schema", help="print the mission file's JSON Schema",
                       description="Print the JSON Schema of mission files (for editor completion).")
    s.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..mission import mission_json_schema

    print(json.dumps(mission_json_schema(), indent=2))
    return EXIT_OK
