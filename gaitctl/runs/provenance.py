"""Where and with what a run was made: recorded in the log's header."""

from __future__ import annotations

import getpass
import platform
import socket
import subprocess
import sys
import uuid
from datetime import datetime, timezone
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gaitctl.core.recipe import recipe_hash as hash_of

if TYPE_CHECKING:
    from gaitctl.core.recipe import Experiment

FORMAT = 1

_PACKAGES = ("gaitctl", "numpy", "scipy", "scikit-learn", "pydantic", "pyyaml", "pyserial", "mujoco")


def versions() -> dict[str, str]:
    found = {"python": platform.python_version()}
    for name in _PACKAGES:
        try:
            found[name] = version(name)
        except PackageNotFoundError:
            continue
    return found


def git_revision(folder: Path) -> dict[str, Any] | None:
    """Revision of the git checkout holding `folder` (the recipe's), if there is one."""
    try:
        def git(*args: str) -> str:
            return subprocess.run(["git", "-C", str(folder), *args], capture_output=True, text=True,
                                  timeout=5, check=True).stdout.strip()
        return {"revision": git("rev-parse", "HEAD"), "dirty": bool(git("status", "--porcelain"))}
    except (OSError, subprocess.SubprocessError):
        return None


def host() -> dict[str, str]:
    try:
        user = getpass.getuser()
    except (KeyError, OSError):
        user = "unknown"
    return {"name": socket.gethostname(), "platform": platform.platform(), "user": user,
            "argv": " ".join(sys.argv)}


def header(experiment: Experiment, run_dir: Path, **extra: Any) -> dict[str, Any]:
    """Fields of the header record of a run of `experiment`."""
    return header_fields(experiment.resolved(), experiment.source, run_dir, recipe_hash=experiment.hash(),
                         components=experiment.components(), **extra)


def header_fields(recipe: dict[str, Any], source: str, run_dir: Path, *, recipe_hash: str | None = None,
                  **extra: Any) -> dict[str, Any]:
    """Fields of a header record for a resolved recipe (also for runs imported from elsewhere)."""
    path = Path(source)
    return {
        "format": FORMAT,
        "run_id": uuid.uuid4().hex,
        "recipe": recipe,
        "recipe_hash": recipe_hash or hash_of(recipe),
        "recipe_path": str(path),
        "seed": recipe.get("seed", 0),
        "versions": versions(),
        "git": git_revision(path.parent if path.exists() else Path.cwd()),
        "host": host(),
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "run_dir": str(run_dir),
        **extra,
    }


