"""One rig, one user: an exclusive lock per rig profile, held for a whole run or session.
Only rigs with real hardware are locked (`RigProfile.exclusive`); a simulated one is shared.

The lock is an flock on the profile's lock file, so the kernel releases it when the holder
dies (even by SIGKILL). Within one process it is re-entrant: a session holds it, and the runs
it starts take it again without blocking on themselves.
"""

from __future__ import annotations

import fcntl
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import BusyError
from .profiles import RigProfile, load_profile

_POLL_SECONDS = 0.2
_held: dict[str, int] = {}


def lock_path(profile: RigProfile) -> Path:
    if profile.lock_file:
        return Path(profile.lock_file)
    folder = Path(os.environ.get("GAITCTL_LOCK_DIR", Path.home() / ".local" / "state" / "gaitctl" / "locks"))
    return folder / f"{profile.rig}.lock"


@contextmanager
def rig_lock(profile: RigProfile | str | Path, *, wait: float = 0.0, holder: str = "") -> Iterator[RigProfile]:
    """Hold the rig of `profile` (loaded, or its file), waiting up to `wait` seconds for another
    user to finish; a rig that is not exclusive is only loaded."""
    if not isinstance(profile, RigProfile):
        profile = load_profile(profile)
    if not profile.exclusive:
        yield profile
        return
    path = lock_path(profile)
    key = str(path.resolve())
    if key in _held:
        _held[key] += 1
        try:
            yield profile
        finally:
            _held[key] -= 1
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    fh = open(path, "a+")
    deadline = time.monotonic() + wait
    try:
        while True:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    fh.seek(0)
                    who = fh.read().strip() or "another process"
                    raise BusyError(f"rig {profile.rig!r} is in use by {who}; waited {wait:g} s for it "
                                    f"(lock {path})") from None
                time.sleep(min(_POLL_SECONDS, max(0.0, deadline - time.monotonic())))
        fh.seek(0)
        fh.truncate()
        fh.write(f"pid {os.getpid()}" + (f" ({holder})" if holder else ""))
        fh.flush()
        _held[key] = 1
        try:
            yield profile
        finally:
            del _held[key]
            fh.seek(0)
            fh.truncate()
            fcntl.flock(fh, fcntl.LOCK_UN)
    finally:
        fh.close()
