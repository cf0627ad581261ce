"""Where and with what a run was made: recorded in the log's header."""

from __future__ import annotations

import getpass
import hashlib
import json
import uuid
from datetime import datetime, timezone
import platform
import socket
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, version
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .recipe import Experiment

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


def source_files(paths: Iterable[Path]) -> list[Path]:
    """The files `paths` name, a folder standing for its .py and .json files (a package's code
    and the calibration it loads)."""
    files: list[Path] = []
    for path in paths:
        files += [*path.glob("*.py"), *path.glob("*.json")] if path.is_dir() else [path]
    return files


def source_sha256(files: Iterable[Path], root: Path) -> str:
    """The SHA-256 of source or data files: each file's path relative to `root` and its bytes,
    in path order, so the same files give the same hash wherever they are installed and a file
    renamed, added or removed changes it. Each part is length-prefixed: no two file sets can
    hash the same bytes."""
    digest = hashlib.sha256()
    for name, path in sorted((Path(f).relative_to(root).as_posix(), Path(f)) for f in files):
        for part in (name.encode(), path.read_bytes()):
            digest.update(len(part).to_bytes(8, "big") + part)
    return digest.hexdigest()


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
        "recipe_hash": recipe_hash or hashlib.sha256(json.dumps(recipe, sort_keys=True).encode()).hexdigest(),
        "recipe_path": str(path),
        "seed": recipe.get("seed", 0),
        "versions": versions(),
        "git": git_revision(path.parent if path.exists() else Path.cwd()),
        "host": host(),
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "run_dir": str(run_dir),
        **extra,
    }


def recipe_changes(then: Any, now: Any, path: str = "") -> list[str]:
    """The fields in which two resolved recipes differ, one readable line each
    ("budget.trials: 250 -> 300"), in the recipes' own order."""
    if isinstance(then, dict) and isinstance(now, dict):
        changes = []
        for key in [*then, *(k for k in now if k not in then)]:
            where = f"{path}.{key}" if path else str(key)
            if key not in now:
                changes.append(f"{where}: {_shown(then[key])} -> (removed)")
            elif key not in then:
                changes.append(f"{where}: (absent) -> {_shown(now[key])}")
            else:
                changes += recipe_changes(then[key], now[key], where)
        return changes
    return [] if then == now else [f"{path}: {_shown(then)} -> {_shown(now)}"]


def _shown(value: Any) -> str:
    text = json.dumps(value, separators=(", ", ": "))
    return text if len(text) <= 60 else text[:57] + "..."
