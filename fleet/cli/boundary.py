"""The error boundary of every ``uavplan-fleet`` command: each failure becomes one line on stderr and an exit code.

Exit codes (also in the README):

==== =========================================================================================================
0    every plan certified (or the command did what it was asked)
1    a vehicle is infeasible, or a simulated flight breaks a clearance or separation
2    bad input or an environment that cannot be used: a mission file, an option, a file or folder (missing,
     unwritable, a file where a folder is needed, a name too long), a full disk or a file size limit, a Zenoh
     configuration or endpoint, a cluster address, a corrupted archive
70   an unexpected error inside uavplan (a bug): one line naming it; ``--debug`` prints the traceback
130  interrupted (Ctrl-C, SIGINT)
143  terminated (SIGTERM)
141  stdout closed by its reader (output piped into ``head``): stops quietly
==== =========================================================================================================

No traceback is printed unless ``--debug`` is given (or ``UAVPLAN_DEBUG=1`` is set).
"""

from __future__ import annotations

import errno
import os
import re
import signal
import sys
import traceback
import warnings
from collections.abc import Callable
from types import FrameType

from uavplan.errors import UavplanError

from ..errors import MissionFileError

PROG = "uavplan-fleet"
EXIT_OK, EXIT_INFEASIBLE, EXIT_USAGE = 0, 1, 2
EXIT_BUG = 70  # sysexits.h EX_SOFTWARE
EXIT_INTERRUPTED = 128 + signal.SIGINT  # 130
EXIT_TERMINATED = 128 + signal.SIGTERM  # 143
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE  # 141: stdout closed by its reader, as a shell tool reports it
DEBUG_ENV = "UAVPLAN_DEBUG"


class Terminated(BaseException):  # noqa: N818 - a signal, like KeyboardInterrupt
    """SIGTERM arrived: unwinds like Ctrl-C, so that every ``finally`` (staged outputs, sessions) runs."""


_HINTS = {
    errno.ENOSPC: "the disk is full: free some space or write elsewhere",
    errno.EDQUOT: "the disk quota is used up: free some space or write elsewhere",
    errno.EFBIG: "the file is larger than this process may write (see 'ulimit -f'): raise the limit or write "
                 "elsewhere",
    errno.EACCES: "choose a folder you may write (e.g. -o DIR) or change its permissions",
    errno.EPERM: "choose a folder you may write (e.g. -o DIR) or change its permissions",
    errno.EROFS: "the file system is read-only: choose another folder",
    errno.ENOTDIR: "a part of the path is a file, not a folder: choose another path",
    errno.EISDIR: "it is a folder: name a file",
    errno.ENAMETOOLONG: "the name is longer than the file system allows: choose a shorter one",
    errno.ENOENT: "check the path",
    errno.EEXIST: "it exists already: remove it or choose another path",
    errno.EADDRINUSE: "the address is in use: choose another port or stop the process that holds it",
    errno.ECONNREFUSED: "nothing listens there: check the address",
    errno.EMFILE: "too many open files: raise 'ulimit -n'",
}


def one_line(text: str) -> str:
    """``text`` with every run of whitespace (newlines included) as one space, printable on any terminal."""
    return " ".join(str(text).split()).encode("utf-8", "backslashreplace").decode("utf-8")


_RUST_LOCATION = re.compile(r"\s+at \S+\.rs:\d+\.?")


def zenoh_text(exc: BaseException) -> str:
    """A Zenoh error's message without the Rust source locations it carries."""
    text = _RUST_LOCATION.sub("", one_line(str(exc)))
    m = re.search(r'msg: "(.*?)"', text)  # a JSON5 error wraps the message that says what is wrong
    return m.group(1) if m else text


def os_error_text(exc: OSError) -> str:
    """``PATH: what happened (what to do)`` for a file-system or socket error."""
    where = ""
    if exc.filename is not None:
        where = f"{os.fsdecode(exc.filename)}: "
        if exc.filename2 is not None:
            where = f"{os.fsdecode(exc.filename)} -> {os.fsdecode(exc.filename2)}: "
    what = exc.strerror or type(exc).__name__
    hint = _HINTS.get(exc.errno or -1)
    return f"{where}{what}" + (f" ({hint})" if hint else "")


def _module(exc: BaseException) -> str:
    return type(exc).__module__.split(".")[0]


def describe(exc: BaseException) -> tuple[str, int]:
    """The one stderr line and the exit code for ``exc``."""
    if isinstance(exc, MissionFileError):  # names its file and line first, as a compiler would
        return one_line(str(exc)), EXIT_USAGE
    if isinstance(exc, UavplanError):
        return f"{PROG}: {one_line(str(exc))}", EXIT_USAGE
    if isinstance(exc, KeyboardInterrupt):
        return f"{PROG}: interrupted (Ctrl-C): stopped; no output of this run was left half-written", \
            EXIT_INTERRUPTED
    if isinstance(exc, Terminated):
        return f"{PROG}: terminated (SIGTERM): stopped; no output of this run was left half-written", \
            EXIT_TERMINATED
    if isinstance(exc, OSError):
        return f"{PROG}: {one_line(os_error_text(exc))}", EXIT_USAGE
    mod = _module(exc)
    if mod == "zenoh":  # zenoh.ZError: a configuration or endpoint it cannot use
        return (f"{PROG}: Zenoh: {zenoh_text(exc)} (check --zenoh-config, --listen and --connect: an endpoint "
                f"looks like tcp/127.0.0.1:7447)"), EXIT_USAGE
    if mod in ("zstandard", "mcap", "lz4"):
        return f"{PROG}: archive cannot be read ({type(exc).__name__}: {one_line(str(exc))})", EXIT_USAGE
    if mod == "distributed":
        return f"{PROG}: Dask cluster: {type(exc).__name__}: {one_line(str(exc))}", EXIT_USAGE
    if isinstance(exc, MemoryError):
        return (f"{PROG}: out of memory: the mission is too large for this machine (see the limits in "
                f"missions/README.md)"), EXIT_USAGE
    text = one_line(str(exc))
    return (f"{PROG}: internal error ({type(exc).__name__}{': ' + text if text else ''}); this is a bug: run "
            f"again with --debug for the traceback and report it"), EXIT_BUG


_RECEIVED: list[int] = []
"""Signals received while the command ran: an exception that a library made of the unwinding (an import cut
short, a wrapped error) is still reported as the interruption it was."""


def _raise_terminated(signum: int, frame: FrameType | None) -> None:
    _RECEIVED.append(signum)
    raise Terminated()


def _raise_interrupt(signum: int, frame: FrameType | None) -> None:
    _RECEIVED.append(signum)
    raise KeyboardInterrupt()


def _one_line_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                      line: str | None = None) -> str:
    return f"{PROG}: warning: {one_line(str(message))}\n"


def install() -> None:
    """Signals and warnings as the boundary needs them: SIGTERM unwinds like Ctrl-C; SIGXFSZ (a file size limit)
    is ignored so that the write raises EFBIG instead of killing the process; a warning is one line."""
    if hasattr(signal, "SIGXFSZ"):
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        signal.signal(signal.SIGTERM, _raise_terminated)
        if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:  # a background job keeps ignoring Ctrl-C
            signal.signal(signal.SIGINT, _raise_interrupt)
    except ValueError:  # not the main thread (main() called from a test's thread): leave signals alone
        pass
    _RECEIVED.clear()
    warnings.formatwarning = _one_line_warning


def debug_requested(argv: list[str]) -> bool:
    return "--debug" in argv or os.environ.get(DEBUG_ENV, "") not in ("", "0")


def guarded(run: Callable[[], int], *, debug: bool) -> int:
    """``run()``'s exit code, or the exit code of what it raised after one line on stderr (and the traceback
    with ``debug``)."""
    try:
        return int(run())
    except SystemExit:
        raise
    except BaseException as exc:  # noqa: BLE001 - the boundary: every failure becomes one line
        if isinstance(exc, BrokenPipeError) and not debug:  # a reader that stopped reading (| head): quiet
            _silence_stdout()
            return EXIT_BROKEN_PIPE
        line, code = describe(exc)
        if _RECEIVED and code not in (EXIT_INTERRUPTED, EXIT_TERMINATED):  # the signal came first
            line, code = describe(KeyboardInterrupt() if _RECEIVED[0] == signal.SIGINT else Terminated())
        if debug:
            traceback.print_exc()
        try:
            print(line, file=sys.stderr, flush=True)
        except (OSError, ValueError):  # stderr closed: the exit code still says it
            pass
        return code


def _silence_stdout() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
