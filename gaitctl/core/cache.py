"""Results that take long to compute and depend on nothing a run holds (a report's reference
controllers on the simulator), kept between invocations by joblib.Memory, keyed by the
arguments and by the source of the code that computes them, so a changed simulator never
serves an old result.

The folder is $GAITCTL_CACHE_DIR, else ~/.cache/gaitctl; deleting it only costs the time to
compute again. Where it cannot be made, nothing is kept."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import joblib

from gaitctl.core import sourcehash

F = TypeVar("F", bound=Callable)


def folder() -> Path:
    default = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "gaitctl"
    return Path(os.environ.get("GAITCTL_CACHE_DIR") or default)


def cached(function: F) -> F:
    """`function` through a joblib.Memory in `folder()` (read when it is called, so a test or a
    user can point it elsewhere), or `function` itself where the folder cannot be made."""
    try:
        location = folder()
        location.mkdir(parents=True, exist_ok=True)
    except OSError:
        return function
    return joblib.Memory(location, verbose=0).cache(function)


def holds(function: Callable, *args, **kwargs) -> bool:
    """Whether `cached(f)`'s result for these arguments is kept already (nothing to compute)."""
    check = getattr(function, "check_call_in_cache", None)
    return bool(check and check(*args, **kwargs))


def code_sha256(*paths: Path) -> str:
    """The hash of the files (or folders' .py and .json files) a cached result depends on:
    pass it to the cached function, so that a change to any of them misses the cache."""
    return sourcehash.source_sha256(sourcehash.source_files(paths), Path(__file__).resolve().parents[1])  # paths inside the gaitctl package
