"""One rig, one user: an exclusive lock per rig profile, held for a whole run or session.
Only rigs with real hardware are locked (`RigProfile.exclusive`); a simulated one is shared.

The lock is an flock on the profile's lock file, so the kernel releases it when the holder
dies (even by SIGKILL). Within one process it is re-entrant: a session holds it, and the runs
it starts take it again without blocking on themselves.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from gaitctl.core.errors import BusyError
from gaitctl.core.profiles import RigProfile, load_profile

from .lockwait import acquire, holder_of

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
    try:
        if not acquire(fh, wait):
            raise BusyError(f"rig {profile.rig!r} is in use by {holder_of(fh) or 'another process'}; "
                            f"waited {wait:g} s for it (lock {path})")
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
