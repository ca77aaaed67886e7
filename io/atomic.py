"""All-or-nothing file writes: a temporary file beside the target, renamed into place only when complete.

Every file uavplan writes (MAVLink missions and setpoint streams, MCAP archives, summaries, CSV exports, cached
surrogate grids) goes through :func:`atomic_write`, so a reader never sees a half-written file and a failed write
leaves the target as it was. A run's output folder goes through :class:`StagedFolder`: every file is written in a
temporary folder beside the target, which replaces the target as a whole only when the run is complete. Files and
folders get the modes the process's umask gives (0644 and 0755 under the usual 022), not the 0600 of a
temporary file.
"""

from __future__ import annotations

import errno
import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from uavplan.errors import UavplanError


class OutputError(UavplanError):
    """An output folder that cannot be used as asked (a file in its place, another program's files in it)."""


def umask() -> int:
    """The process's umask (read from /proc where it can be, without changing it; else set and restored)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode a new file gets from ``open`` under the current umask (0644 under 022)."""
    return 0o666 & ~umask()


def folder_mode() -> int:
    """The mode a new folder gets from ``mkdir`` under the current umask (0755 under 022)."""
    return 0o777 & ~umask()


@contextmanager
def atomic_write(path: Path, mode: str = "w", *, newline: str | None = None) -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path`` (mode "w" text or "wb" binary) and rename it to ``path`` when the
    block ends without an exception; on an exception the temporary file is removed and ``path`` is untouched."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    try:
        os.fchmod(fd, file_mode())  # mkstemp's 0600 would hide the file from a ground-station account
        with os.fdopen(fd, mode, newline=newline) as fh:
            yield fh
        os.replace(tmp, path)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        if exc.filename is None:  # a write error (disk full, file size limit) names no file: name the target
            raise OSError(exc.errno, exc.strerror, str(path)) from exc
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def finite(x: Any, digits: int | None = None) -> Any:
    """JSON has no inf or nan: map them to None, recursively through dicts, lists, tuples and numpy arrays and
    scalars (as Python numbers); ``digits``: round floats to that many significant digits (smaller files)."""
    if isinstance(x, float | np.floating):
        if not math.isfinite(x):
            return None
        return float(f"{x:.{digits}g}") if digits is not None else float(x)
    if isinstance(x, dict):
        return {k: finite(v, digits) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [finite(v, digits) for v in x]
    if isinstance(x, np.ndarray):
        return finite(x.tolist(), digits)
    if isinstance(x, np.integer | np.bool_):
        return x.item()
    return x


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json(path: Path, data: Any) -> None:
    """``data`` as indented JSON (no NaN; numpy scalars as numbers), written atomically."""
    with atomic_write(path) as fh:
        json.dump(data, fh, indent=2, default=_json_default, allow_nan=False)


_STAGE, _OLD = "stage", "old"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class StagedFolder:
    """A run's output folder ``target`` written all or nothing.

    The constructor checks ``target`` (a folder or nothing; an existing non-empty folder must satisfy
    ``replaceable``, e.g. hold an earlier run) and creates the staging folder ``path`` beside it, so that an
    unusable target fails before any work. Write every file into ``path``; :meth:`commit` then puts the staged
    folder in the target's place (an earlier folder there is replaced as a whole, never merged), :meth:`abort`
    removes it and leaves the target untouched. Staging folders of processes that died (SIGKILL) are removed
    by the next run into the same target.
    """

    def __init__(self, target: Path, *, replaceable: Callable[[Path], bool], what: str = "output folder") -> None:
        self.target = Path(target)
        self._created: list[Path] = []
        self._done = False
        t = self.target
        if t.exists() and not t.is_dir():
            raise OutputError(f"{what} {t}: is a file, not a folder: choose a folder (-o DIR)")
        if t.is_dir():
            try:
                entries = sorted(os.listdir(t))
            except OSError as exc:
                raise OSError(exc.errno, exc.strerror, str(t)) from None
            if entries and not replaceable(t):
                raise OutputError(f"{what} {t}: holds files that are not a uavplan run's (e.g. {entries[0]!r}): "
                                  f"choose an empty or new folder, or remove them")
        parent = t.absolute().parent
        missing = []
        p = parent
        while not p.exists():
            missing.append(p)
            p = p.parent
        if p.exists() and not p.is_dir():
            raise OutputError(f"{what} {t}: {p} is a file, not a folder: choose another path")
        if len(os.fsencode(t.name)) + 40 > _name_max(p):
            raise OSError(errno.ENAMETOOLONG, os.strerror(errno.ENAMETOOLONG), str(t))
        try:
            for d in reversed(missing):
                d.mkdir()
                self._created.append(d)
            self._sweep(parent)
            self.path = Path(tempfile.mkdtemp(dir=parent, prefix=f".{t.name}.{_STAGE}-{os.getpid()}-"))
        except OSError as exc:
            self._remove_created()
            raise OSError(exc.errno, exc.strerror, str(t)) from None

    def _sweep(self, parent: Path) -> None:
        """Remove staging and replaced folders of this target left by processes that no longer run."""
        for kind in (_STAGE, _OLD):
            for d in parent.glob(f".{self.target.name}.{kind}-*"):
                try:
                    pid = int(d.name[len(f".{self.target.name}.{kind}-"):].split("-")[0])
                except ValueError:
                    continue
                if pid != os.getpid() and not _pid_alive(pid):
                    shutil.rmtree(d, ignore_errors=True)

    def outside(self, name: str | os.PathLike[str]) -> str:
        """``name`` (a path in the staging folder) as the path it gets in the target once committed."""
        text = os.fspath(name)
        staged = os.fspath(self.path)
        if isinstance(text, str) and (text == staged or text.startswith(staged + os.sep)):
            return os.fspath(self.target) + text[len(staged):]
        return str(text)

    def commit(self) -> None:
        """Put the staged folder in the target's place, replacing what was there as a whole."""
        os.chmod(self.path, folder_mode())  # mkdtemp's 0700
        t = self.target
        old = None
        if t.exists():
            old = Path(tempfile.mkdtemp(dir=self.path.parent, prefix=f".{t.name}.{_OLD}-{os.getpid()}-"))
            os.replace(t, old / "run")
        try:
            os.replace(self.path, t)
        except BaseException:
            if old is not None:
                os.replace(old / "run", t)
                old.rmdir()
            raise
        self._done = True
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def abort(self) -> None:
        """Remove the staged folder (and the folders created for it); the target stays as it was."""
        if self._done:
            return
        self._done = True
        shutil.rmtree(self.path, ignore_errors=True)
        self._remove_created()

    def _remove_created(self) -> None:
        for d in reversed(self._created):
            try:
                d.rmdir()
            except OSError:
                break
        self._created.clear()


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255
