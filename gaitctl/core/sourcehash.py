"""The one hash of source and data files: what a simulator, a function robot's target, a
hardware profile or a cached result depends on."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path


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
