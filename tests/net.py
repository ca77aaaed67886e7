"""Loopback helpers of the networked tests: a free TCP port on 127.0.0.1 and waiting for a condition."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_until(pred: Callable[[], object], timeout_s: float, step_s: float = 0.05) -> bool:
    """Poll ``pred`` every ``step_s`` until it is true (True) or ``timeout_s`` has passed (False)."""
    end = time.monotonic() + timeout_s
    while not pred():
        if time.monotonic() > end:
            return False
        time.sleep(step_s)
    return True
