"""Signals while the ``uavplan-fleet`` command starts (before its error boundary exists)."""

from __future__ import annotations


def _quiet_start() -> None:
    """When this process is the ``uavplan-fleet`` command, Ctrl-C or SIGTERM while its modules load (1-2 s, before
    its error boundary is set up) end it with one line and exit 130 or 143 instead of an import traceback."""
    import os
    import signal
    import sys

    argv = getattr(sys, "orig_argv", sys.argv)
    command = os.path.basename(sys.argv[0]) == "uavplan-fleet" or any(
        a == "-m" and b.startswith("uavplan.fleet.cli") for a, b in zip(argv, argv[1:], strict=False))
    import multiprocessing

    if not command or multiprocessing.parent_process() is not None \
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return  # a library user, a worker process, or Ctrl-C ignored (a background job): leave signals alone

    def stop(signum: int, frame: object) -> None:
        what = "interrupted (Ctrl-C)" if signum == signal.SIGINT else "terminated (SIGTERM)"
        os.write(2, f"uavplan-fleet: {what} while starting; nothing was written\n".encode())
        os._exit(128 + signum)

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)


_quiet_start()
