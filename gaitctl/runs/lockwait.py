"""Taking an exclusive flock that another process may hold, for a rig or a run directory.

The wait polls with LOCK_NB in short sleeps rather than blocking in flock: a blocking flock
would say nothing of whom it waits for, and under a SignalGuard, whose first Ctrl-C only sets a
flag, the kernel call is retried (PEP 475) and the wait could not be interrupted.
"""

from __future__ import annotations

import fcntl
import math
import time
from typing import IO, Callable

from .signals import interruptible

POLL_SECONDS = 0.2


def _sleep(seconds: float) -> None:
    time.sleep(seconds)


def holder_of(fh: IO[str]) -> str:
    """What the holder wrote in the lock file (its pid), or "" when it wrote nothing."""
    fh.seek(0)
    return fh.read().strip()


def acquire(fh: IO[str], wait: float = 0.0, on_wait: Callable[[str], None] | None = None) -> bool:
    """Lock the open file `fh`, waiting up to `wait` seconds (math.inf: until it is free) for
    its holder to let go; `on_wait(holder)` is told once when it has to wait. Nothing is in
    progress while it waits, so under a SignalGuard the first Ctrl-C ends the wait (Aborted).
    False when the wait ran out."""
    deadline = time.monotonic() + wait
    if _try(fh):
        return True
    if wait <= 0:
        return False
    if on_wait:
        on_wait(holder_of(fh))
    with interruptible():
        while (left := deadline - time.monotonic()) > 0:
            _sleep(min(POLL_SECONDS, left) if math.isfinite(left) else POLL_SECONDS)
            if _try(fh):
                return True
    return _try(fh)


def _try(fh: IO[str]) -> bool:
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False
