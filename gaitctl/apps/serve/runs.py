"""What the live view shows, as JSON-ready data: every run below a folder and each run's
trials, read through the report's extraction and never written.

Each run's log is followed (`report.run.FollowedRun`): when its size or modification time
moved, only the records appended since are parsed, under a lock of the run's own, so pages
polling together cost one parse; a log being appended is read up to its last whole record,
as every reader of logs does. A run's page data is kept for its last few versions, so a page
that holds one of them is sent only what changed since; a long run's page data is bounded
(its last trials, its curves thinned for display, best so far exact)."""

from __future__ import annotations

import os
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitctl.core.errors import InputError, RunStateError
from gaitctl.core.paramtext import format_params, format_value
from gaitctl.report.extract import RunReport
from gaitctl.report.render import short_names
from gaitctl.report.run import FollowedRun, Run
from gaitctl.runs.log import LOCK_NAME, LOG_NAME
from gaitctl.runs.online import RECENT
from gaitctl.runs.progress import eta_seconds

from .delta import changes
from .posterior import PosteriorCache

KEPT_VERSIONS = 4  # pages ask once a second, so these are what the few pages watching a run hold
TABLE_BLOCK = 500  # a run's page lists its trials from a multiple of this on: 500 to 999 rows of a long run
CURVE_POINTS = 2000  # at most about this many points of each curve; more are not told apart on a chart


def _stamp(run_dir: Path) -> str | None:
    try:
        info = (run_dir / LOG_NAME).stat()
    except OSError:
        return None
    return f"{info.st_size}-{info.st_mtime_ns}"


def _holder_alive(run_dir: Path) -> bool:
    """Whether the process whose pid the run's lock file names is alive: read, not locked,
    so the view can never keep a run from starting."""
    try:
        pid = int((run_dir / LOCK_NAME).read_text().strip() or 0)
    except (OSError, ValueError):
        return False
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


@dataclass
class _Followed:
    """One run as the view holds it; everything but `lock` is read and written under it."""

    log: FollowedRun
    lock: threading.Lock = field(default_factory=threading.Lock)
    stamp: str | None = None  # the log's version that `run` and `facts` are of
    run: Run | None = None
    facts: dict[str, Any] | None = None  # its overview row, but for what a live pid changes
    details: dict[str, dict[str, Any]] = field(default_factory=dict)  # version -> its page's data, oldest first


class RunIndex:
    """The runs below `root`, each read on from where it was at each change of its log."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self._runs: dict[Path, _Followed] = {}
        self._lock = threading.Lock()  # of _runs and _refused
        self._refused: set[Path] = set()  # linked logs, told once
        self._posteriors = PosteriorCache()
        self._posterior_lock = threading.Lock()  # one rebuild at a time; optimisers are not thread-safe
        self._unreadable: dict[Path, str] = {}  # logs refused (a newer format), by the version told

    def run_dirs(self) -> list[Path]:
        """The run directories below the folder. A log that is a link, or resolves outside
        the folder, is not served (as a linked folder is not walked into), and the console
        says so once."""
        found = [self.root / LOG_NAME] if (self.root / LOG_NAME).is_file() else sorted(self.root.rglob(LOG_NAME))
        return [log.parent for log in found if self._inside(log)]

    def _inside(self, log: Path) -> bool:
        if not log.is_symlink() and log.resolve().is_relative_to(self.root.resolve()):
            return True
        with self._lock:
            told, _ = log in self._refused, self._refused.add(log)
        if not told:
            why = "it is a link" if log.is_symlink() else "it resolves outside the folder"
            print(f"gaitctl serve: not serving {log}: {why}, and only logs below {self.root} are served",
                  file=sys.stderr)
        return False

    def ident(self, run_dir: Path) -> str:
        return run_dir.relative_to(self.root).as_posix() if run_dir != self.root else "."

    def _entry(self, run_dir: Path) -> _Followed:
        with self._lock:
            if run_dir not in self._runs:
                self._runs[run_dir] = _Followed(FollowedRun(run_dir))
            return self._runs[run_dir]

    def _current(self, entry: _Followed) -> _Followed | None:
        """The run's entry brought up to its log (called under its lock): None while the log
        cannot be read or has no header yet."""
        run_dir = entry.log.path
        stamp = _stamp(run_dir)
        if stamp is None:
            return None
        if stamp != entry.stamp:
            try:
                entry.run = entry.log.update()
            except (InputError, OSError):
                return None  # a log whose header is not written yet, or one gone meanwhile
            except RunStateError as exc:  # a newer format, a damaged header: said once on the console
                if self._unreadable.get(run_dir) != stamp:
                    self._unreadable[run_dir] = stamp
                    print(f"warning: not shown: {exc}", file=sys.stderr)
                return None
            entry.stamp, entry.facts = stamp, _facts(run_dir, entry.run, entry.log.updated)
        return entry

    def load(self, run_dir: Path) -> tuple[str, Run] | None:
        """(the log's version, the run as it stands), read on from the last change."""
        entry = self._entry(run_dir)
        with entry.lock:
            current = self._current(entry)
            return (current.stamp, current.run) if current else None

    def overview(self) -> list[dict[str, Any]]:
        rows = [(d, self._row_of(d)) for d in self.run_dirs()]
        rows = [(d, row) for d, row in rows if row]
        names = short_names([str(d) for d, _ in rows]) if rows else {}
        return [{**row, "id": self.ident(d), "label": names[str(d)]} for d, row in rows]

    def _row_of(self, run_dir: Path) -> dict[str, Any] | None:
        entry = self._entry(run_dir)
        with entry.lock:
            current = self._current(entry)
            return {**_live(run_dir, current.facts, current.run), "version": current.stamp} if current else None

    def detail(self, ident: str) -> dict[str, Any] | None:
        """Everything the run's page draws; None for an unknown id (nothing else is served)."""
        found = self._page(ident)
        return found[1] if found else None

    def since(self, ident: str, version: str) -> dict[str, Any] | None:
        """The answer to a page that holds `version` of the run: {"unchanged"} while that is
        the run's version; what changed since it ({"id", "base", "version", "changes"}, see
        delta.changes) when it is one of the last KEPT_VERSIONS built; else the whole run (a
        first load, a version long gone or another run's). None for an unknown id."""
        found = self._page(ident)
        if found is None:
            return None
        held, data = found
        if version == data["version"]:
            return {"unchanged": True, "version": version}
        if held.get(version) is None:
            return data
        return {"id": ident, "base": version, "version": data["version"], "changes": changes(held[version], data)}

    def _page(self, ident: str) -> tuple[dict[str, dict[str, Any]], dict[str, Any]] | None:
        """(the run's kept versions, its page data now), drawn once per version of its log."""
        run_dir = self._find(ident)
        if run_dir is None:
            return None
        entry = self._entry(run_dir)
        with entry.lock:
            current = self._current(entry)
            if current is None:
                return None
            kept = current.details
            held = dict(kept)  # the versions a page may hold, before this one is added
            if current.stamp not in kept:
                kept[current.stamp] = _draw(run_dir, ident, current)  # never changed after: pages hold it
                while len(kept) > KEPT_VERSIONS:
                    del kept[next(iter(kept))]
            return held, kept[current.stamp]

    def posterior(self, ident: str) -> dict[str, Any] | None:
        run_dir = self._find(ident)
        if run_dir is None:
            return None
        entry = self._entry(run_dir)
        with entry.lock:  # the trials as they stand, taken while no update adds to them
            current = self._current(entry)
            if current is None:
                return None
            stamp, run, finals = current.stamp, current.run, list(current.run.state.final.values())
        with self._posterior_lock:
            return {"version": stamp, "posterior": self._posteriors.slices(run, finals)}

    def _find(self, ident: str) -> Path | None:
        return next((d for d in self.run_dirs() if self.ident(d) == ident), None)


def _facts(run_dir: Path, run: Run, updated: float) -> dict[str, Any]:
    """The run's overview row as its log stands (_live adds what a live pid changes)."""
    s = run.summary
    return {"name": s.name, "optimiser": s.optimiser, "robot": s.robot, "status": s.status,
            "trials": s.trials, "completed": s.completed, "budget": s.budget, "abandoned": s.abandoned,
            "best": s.best, "confirm": s.confirm, "score_unit": s.score_unit,
            "updated": updated, "damaged": s.damaged, "path": str(run_dir),
            # an online learner shows its recent mean and final parameters, not its best step
            "online": s.online, "recent": s.recent, "recent_window": RECENT,
            "params_text": format_params(s.result_params, s.units) if s.result_params else ""}


def _live(run_dir: Path, facts: dict[str, Any], run: Run) -> dict[str, Any]:
    status = facts["status"]
    if status == "unfinished":
        status = "running" if _holder_alive(run_dir) else "unfinished"
    state, budget = run.state, run.recipe["budget"]
    eta = eta_seconds(state.elapsed, len(state.final), budget["trials"], budget.get("wall_clock")) \
        if status == "running" else None
    return {**facts, "status": status, "eta_s": eta}
def _shown(row: dict[str, Any], dims: dict[str, Any]) -> dict[str, Any]:
    """A trial's row with its structured parameters as their summaries (the page lists every trial)."""
    return {k: format_value(v) if k in dims and isinstance(v, (dict, list)) else v for k, v in row.items()}


def _dimension(name: str, spec: dict[str, Any]) -> dict[str, Any]:
    if "value" in spec:
        kind = "fixed"
    elif "structured" in spec and spec.get("structured"):
        kind = "structured"
    elif "choices" in spec and not all(isinstance(c, (int, float)) for c in spec["choices"]):
        kind = "categorical"
    else:
        kind = "numeric"
    return {"name": name, "unit": spec.get("unit", ""), "kind": kind,
            **({"choices": spec["choices"]} if "choices" in spec else {})}


def _draw(run_dir: Path, ident: str, current: _Followed) -> dict[str, Any]:
    run = current.run
    s = run.summary
    dims = run.recipe["space"]["dimensions"]
    first = max(0, (s.trials - TABLE_BLOCK) // TABLE_BLOCK * TABLE_BLOCK)  # moves seldom: pages get new rows only
    return {**_live(run_dir, current.facts, run), "id": ident, "label": ident, "version": current.stamp,
            "dimensions": [_dimension(name, spec) for name, spec in dims.items()], "curve": _curve(s),
            "trials_from": first, "trials_table": [_shown(row, dims) for row in run.trial_rows(first=first)],
            "bayesian": s.optimiser == "bayesian"}


def _curve(s: RunReport) -> dict[str, list[Any]]:
    """The learning curve as the page draws it. Scores (and an online run's moving mean) at
    every k-th completed trial and the last, k the least power of two that leaves at most
    CURVE_POINTS: a growing run keeps the points it had until k doubles, so a page is sent
    the new ones. Best so far exact: the trials where it rose, and the last."""
    n, stride = len(s.scores), 1
    while n > stride * CURVE_POINTS:
        stride *= 2
    shown = [*range(0, n - 1, stride), n - 1] if n else []
    rose = [i for i in range(n) if i == 0 or s.best_so_far[i] > s.best_so_far[i - 1]]
    if rose and rose[-1] != n - 1:
        rose.append(n - 1)
    return {"trial": [s.trial_index[i] for i in shown], "score": [s.scores[i] for i in shown],
            "moving_mean": [s.moving_mean[i] for i in shown] if s.moving_mean else [],
            "best_trial": [s.trial_index[i] for i in rose], "best_so_far": [s.best_so_far[i] for i in rose]}
