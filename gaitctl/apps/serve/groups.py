"""Which campaign or session each run of the overview belongs to, from the files those leave:
a campaign is a folder with campaign.json (its runs are below it); a session is a folder with
its summary.json (the runs it lists) or, while it is still running, its session.log (the runs
it started, one "run N/M: JOB -> RUN_DIR (...)" line each). Runs in neither are loose."""

from __future__ import annotations

import functools
import json
import re
from pathlib import Path
from typing import Any

from gaitctl.apps.campaign.expand import MANIFEST

from .sessions import SUMMARY

SESSION_LOG = "session.log"
_STARTED = re.compile(r"^\S+ \S+ run \d+/\d+: .* -> (.+) \([^()]*\)$")  # execute._run_queue's line


def groups(root: Path, runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """[{id, kind, label, folder, runs: [run ids]}]: each run in its nearest campaign, else in
    the session that ran it; only groups that hold a run."""
    root = Path(root)
    found: dict[str, dict[str, Any]] = {}
    claimed: set[str] = set()
    campaigns: dict[Path, dict[str, Any] | None] = {}  # folder -> its campaign: each manifest read once a poll
    for run in runs:
        campaign = _campaign_of(root, Path(run["path"]), campaigns)
        if campaign is not None:
            _add(found, campaign, run["id"])
            claimed.add(run["id"])
    loose = [r for r in runs if r["id"] not in claimed]
    for session in _sessions(root):
        for run in _members(session.pop("run_dirs"), loose):
            _add(found, session, run["id"])
            claimed.add(run["id"])
        loose = [r for r in loose if r["id"] not in claimed]
    return list(found.values())


def _add(found: dict[str, dict[str, Any]], group: dict[str, Any], run_id: str) -> None:
    found.setdefault(group["id"], {**group, "runs": []})["runs"].append(run_id)


def _campaign_of(root: Path, run_dir: Path, known: dict[Path, dict[str, Any] | None]) -> dict[str, Any] | None:
    """The nearest folder above the run, up to the root, with a campaign manifest."""
    if run_dir == root:
        return None  # the view of one run
    for folder in run_dir.parents:
        if folder not in known:
            manifest = folder / MANIFEST
            known[folder] = {"id": f"campaign:{_ident(root, folder)}", "kind": "campaign", "folder": _ident(root, folder),
                             "label": _manifest_name(manifest) or folder.name} if manifest.is_file() else None
        if known[folder] is not None or folder == root:
            return known[folder]
    return None


def _manifest_name(path: Path) -> str | None:
    try:
        return json.loads(path.read_text()).get("campaign")
    except (OSError, ValueError, AttributeError):
        return None  # being replaced right now: the folder's name until the next poll


def _sessions(root: Path) -> list[dict[str, Any]]:
    """Every session folder below the root with the run folders it names, newest first."""
    folders = {p.parent for p in root.rglob("*") if p.name in (SUMMARY, SESSION_LOG)}  # one walk for both
    found = []
    for folder in sorted(folders, reverse=True):  # <results>/<date>/<name>: later dates first
        summary, log = folder / SUMMARY, folder / SESSION_LOG
        run_dirs = _summary_runs(summary) if summary.is_file() else _log_runs(log, *_stamp(log))
        found.append({"id": f"session:{_ident(root, folder)}", "kind": "session",
                      "label": f"{folder.name} ({folder.parent.name})", "folder": _ident(root, folder),
                      "run_dirs": run_dirs})
    return found


def _summary_runs(path: Path) -> list[str]:
    try:
        return [o["run_dir"] for o in json.loads(path.read_text())["runs"]]
    except (OSError, ValueError, KeyError, TypeError):
        return []  # being written: the next poll reads it whole


def _stamp(path: Path) -> tuple[int, int]:
    try:
        info = path.stat()
    except OSError:
        return (0, 0)
    return (info.st_size, info.st_mtime_ns)


@functools.lru_cache(maxsize=64)  # a night's log grows by a line a trial: read again only when it moved
def _log_runs(path: Path, size: int, mtime_ns: int) -> list[str]:
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError:
        return []
    return [m.group(1) for m in map(_STARTED.match, lines) if m]


def _members(run_dirs: list[str], runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The runs a session names. It names them as its recipes' outputs, relative to the folder
    the session ran in, which the view may not share: a run is matched by its resolved path,
    else by a named folder ending in the run's path below the view's root (two parts or more,
    so that one `seed-1` is not taken for another)."""
    named = [Path(d) for d in run_dirs]
    resolved = {d.resolve() for d in named}
    tails = {d.parts[-n:] for d in named for n in range(2, len(d.parts) + 1)}
    return [r for r in runs if Path(r["path"]).resolve() in resolved
            or tuple(r["id"].split("/")) in tails]


def _ident(root: Path, folder: Path) -> str:
    return folder.relative_to(root).as_posix() if folder != root else "."
