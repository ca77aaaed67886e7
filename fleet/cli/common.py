"""What every ``uavplan-fleet`` command shares: exit codes, the argument parser's one-line errors, and the
Zenoh session every networked command opens."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, NoReturn

if TYPE_CHECKING:
    import zenoh

    from ..mission import ZenohSpec

from .boundary import EXIT_INFEASIBLE, EXIT_OK, EXIT_USAGE, PROG

__all__ = ["EXIT_INFEASIBLE", "EXIT_OK", "EXIT_USAGE", "PROG", "Parser", "fail", "zenoh_config"]
STATE_HELP = "folder of the aging ledger (default: $UAVPLAN_STATE_DIR, else the user's data folder)"


class Parser(argparse.ArgumentParser):
    """argparse exits 2 on a usage error too; one line, pointing to ``--help`` for the usage."""

    def error(self, message: str) -> NoReturn:
        print(f"{self.prog}: error: {message} (see '{self.prog} --help')", file=sys.stderr)
        raise SystemExit(EXIT_USAGE)


def fail(command: str, text: str) -> int:
    """Print one line on stderr for a usage error of ``command`` and return the usage exit code."""
    print(f"{PROG} {command}: {text}", file=sys.stderr)
    return EXIT_USAGE


def zenoh_config(config_file: str | None, spec: ZenohSpec | None = None, *,
                 listen: Sequence[str] = ("tcp/127.0.0.1:0",), connect: Sequence[str] = ()) -> zenoh.Config:
    """The session a command opens: a Zenoh JSON5 file used unchanged, else the mission's ``outputs.zenoh``
    (its endpoints, or the command's defaults), else a peer on the given endpoints without scouting."""
    from uavplan.io.zenoh_io import session_config

    from ..errors import UsageError
    from .boundary import zenoh_text

    if config_file:
        if not os.path.isfile(config_file):
            raise UsageError(f"--zenoh-config {config_file}: no such file (give a Zenoh JSON5 configuration file)")
        try:
            return session_config(config_file=config_file)
        except Exception as exc:
            if type(exc).__module__.split(".")[0] != "zenoh":
                raise
            raise UsageError(f"--zenoh-config {config_file}: not a valid Zenoh configuration "
                             f"({zenoh_text(exc)})") from None
    try:
        if spec is not None:
            return session_config(mode=spec.mode, listen=spec.listen or listen, connect=spec.connect or connect)
        return session_config(listen=listen, connect=connect)
    except Exception as exc:
        if type(exc).__module__.split(".")[0] != "zenoh":
            raise
        endpoints = ", ".join([*(spec.listen or listen if spec else listen), *(spec.connect or connect if spec
                                                                              else connect)])
        raise UsageError(f"Zenoh endpoints {endpoints}: {zenoh_text(exc)} (an endpoint looks like "
                         f"tcp/127.0.0.1:7447)") from None


def zenoh_session(config_file: str | None, spec: ZenohSpec | None = None, *, host: bool,
                  listen: Sequence[str] | None = None,
                  connect: Sequence[str] | None = None) -> tuple[zenoh.Session, str]:
    """The session a networked command opens and how it reaches others: a Zenoh JSON5 file used unchanged,
    else the mission's ``outputs.zenoh``, else the given endpoints (a peer), else the default loopback
    rendezvous (:func:`uavplan.io.zenoh_io.open_rendezvous`; ``host`` for ``serve`` and ``watch``)."""
    import zenoh

    from uavplan.io.zenoh_io import open_rendezvous, wait_for_peers

    if config_file or spec is not None or listen or connect:
        via = (f"Zenoh config {config_file}" if config_file else "the mission's outputs.zenoh" if spec is not None
               else "endpoints " + ", ".join([*(listen or ()), *(connect or ())]))
        session = zenoh.open(zenoh_config(config_file, spec, listen=listen or ("tcp/127.0.0.1:0",),
                                          connect=connect or ()))
        if connect or (spec is not None and spec.connect):
            wait_for_peers(session)  # samples put before a link is up are lost
        return session, via
    return open_rendezvous(host=host)

