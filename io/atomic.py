"""All-or-nothing file writes: a temporary file beside the target, renamed into place only when complete.

Every file uavplan writes (MAVLink missions and setpoint streams, MCAP archives, summaries, CSV exports, cached
surrogate grids) goes through :func:`atomic_write`, so a reader never sees a half-written file and a failed write
leaves the target as it was.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np


@contextmanager
def atomic_write(path: Path, mode: str = "w", *, newline: str | None = None) -> Iterator[IO[Any]]:
    """Open a temporary file beside ``path`` (mode "w" text or "wb" binary) and rename it to ``path`` when the
    block ends without an exception; on an exception the temporary file is removed and ``path`` is untouched."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, newline=newline) as fh:
            yield fh
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def finite(x: Any) -> Any:
    """JSON has no inf or nan: map them to None, recursively through dicts, lists and tuples."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [finite(v) for v in x]
    return x


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_json(path: Path, data: Any) -> None:
    """``data`` as indented JSON (no NaN; numpy scalars as numbers), written atomically."""
    with atomic_write(path) as fh:
        json.dump(data, fh, indent=2, default=_json_default, allow_nan=False)
