"""What the live view shows, as JSON-ready data: every run below a folder and each run's
trials, read through the report's extraction (`load_run`) and never written.

Runs are re-read only when their log changed (size or modification time), so polling a
folder of finished runs costs a stat per run; a log being appended is read up to its last
whole record, as every reader of logs does. A run's page data is kept for its last few
versions, so a page that holds one of them is sent only what changed since."""

from __future__ import annotations

import os
import sys
import threading
from pathlib import Path
from typing import Any

from gaitctl.core.errors import InputError, RunStateError
from gaitctl.core.paramtext import format_params, format_value
from gaitctl.report.render import short_names
from gaitctl.report.run import Run, load_run
from gaitctl.runs.log import LOCK_NAME, LOG_NAME
from gaitctl.runs.online import RECENT
from gaitctl.runs.progress import eta_seconds

from .delta import changes
from .posterior import PosteriorCache

KEPT_VERSIONS = 4  # pages ask once a second, so these are what the few pages watching a run hold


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


class RunIndex:
    """The runs below `root`, each loaded once per change of its log."""

    def __init__(self, root: Path):
        self.root = Path(root)
        self._cache: dict[Path, tuple[str, Run]] = {}
        self._details: dict[Path, dict[str, dict[str, Any]]] = {}  # run -> version -> its page's data, oldest first
        self._lock = threading.Lock()
        self._posteriors = PosteriorCache()
        self._posterior_lock = threading.Lock()  # one rebuild at a time; optimisers are not thread-safe
        self._refused: dict[Path, str] = {}  # logs of a newer format, by the version said

    def run_dirs(self) -> list[Path]:
        if (self.root / LOG_NAME).is_file():
            return [self.root]
        return sorted(p.parent for p in self.root.rglob(LOG_NAME))

    def ident(self, run_dir: Path) -> str:
        return run_dir.relative_to(self.root).as_posix() if run_dir != self.root else "."

    def load(self, run_dir: Path) -> tuple[str, Run] | None:
        stamp = _stamp(run_dir)
        if stamp is None:
            return None
        with self._lock:
            cached = self._cache.get(run_dir)
        if cached and cached[0] == stamp:
            return cached
        try:
            loaded = (stamp, load_run(run_dir))
        except InputError:
            return None  # a log whose header is not written yet
        except RunStateError as exc:  # a newer format, a damaged header: said once on the console
            if self._refused.get(run_dir) != stamp:
                self._refused[run_dir] = stamp
                print(f"warning: not shown: {exc}", file=sys.stderr)
            return None
        with self._lock:
            self._cache[run_dir] = loaded
        return loaded

    def overview(self) -> list[dict[str, Any]]:
        loaded = [(d, self.load(d)) for d in self.run_dirs()]
        loaded = [(d, pair) for d, pair in loaded if pair]
        names = short_names([str(d) for d, _ in loaded]) if loaded else {}
        return [{**self._row(d, run), "id": self.ident(d), "label": names[str(d)], "version": stamp}
                for d, (stamp, run) in loaded]

    def _row(self, run_dir: Path, run: Run) -> dict[str, Any]:
        s = run.summary
        status = s.status
        if status == "unfinished":
            status = "running" if _holder_alive(run_dir) else "unfinished"
        state = run.state
        budget = run.recipe["budget"]
        eta = eta_seconds(state.elapsed, len(state.final), budget["trials"], budget.get("wall_clock")) \
            if status == "running" else None
        last = max((r["t"] for rs in state.attempts.values() for r in rs), default=state.header["t"])
        return {"name": s.name, "optimiser": s.optimiser, "robot": s.robot, "status": status,
                "trials": s.trials, "completed": s.completed, "budget": s.budget, "abandoned": s.abandoned,
                "best": s.best, "confirm": s.confirm, "score_unit": s.score_unit, "eta_s": eta,
                "updated": last, "damaged": s.damaged, "path": str(run_dir),
                # an online learner shows its recent mean and final parameters, not its best step
                "online": s.online, "recent": s.recent, "recent_window": RECENT,
                "params_text": format_params(s.result_params, s.units) if s.result_params else ""}

    def detail(self, ident: str) -> dict[str, Any] | None:
        """Everything the run's page draws; None for an unknown id (nothing else is served)."""
        found = self._current(ident)
        return found[1] if found else None

    def since(self, ident: str, version: str) -> dict[str, Any] | None:
        """The answer to a page that holds `version` of the run: {"unchanged"} while that is
        the run's version; what changed since it ({"id", "base", "version", "changes"}, see
        delta.changes) when it is one of the last KEPT_VERSIONS built; else the whole run (a
        first load, a version long gone or another run's). None for an unknown id."""
        found = self._current(ident)
        if found is None:
            return None
        run_dir, data = found
        if version == data["version"]:
            return {"unchanged": True, "version": version}
        with self._lock:
            held = self._details.get(run_dir, {}).get(version)
        if held is None:
            return data
        return {"id": ident, "base": version, "version": data["version"], "changes": changes(held, data)}

    def _current(self, ident: str) -> tuple[Path, dict[str, Any]] | None:
        run_dir = self._find(ident)
        pair = self.load(run_dir) if run_dir is not None else None
        if pair is None:
            return None
        stamp, run = pair
        with self._lock:
            kept = self._details.setdefault(run_dir, {})
            if stamp in kept:
                return run_dir, kept[stamp]
        data = self._draw(run_dir, ident, stamp, run)
        with self._lock:
            kept[stamp] = data  # never changed after: pages hold it, and changes are taken from it
            while len(kept) > KEPT_VERSIONS:
                del kept[next(iter(kept))]
        return run_dir, data

    def _draw(self, run_dir: Path, ident: str, stamp: str, run: Run) -> dict[str, Any]:
        s = run.summary
        dims = run.recipe["space"]["dimensions"]
        return {**self._row(run_dir, run), "id": ident, "label": ident, "version": stamp,
                "dimensions": [_dimension(name, spec) for name, spec in dims.items()],
                "curve": {"trial": s.trial_index, "score": s.scores, "best_so_far": s.best_so_far,
                          "moving_mean": s.moving_mean},
                "trials_table": [_shown(row, dims) for row in run.trial_rows()], "bayesian": s.optimiser == "bayesian"}

    def posterior(self, ident: str) -> dict[str, Any] | None:
        run_dir = self._find(ident)
        pair = self.load(run_dir) if run_dir is not None else None
        if pair is None:
            return None
        with self._posterior_lock:
            return {"version": pair[0], "posterior": self._posteriors.slices(pair[1])}

    def _find(self, ident: str) -> Path | None:
        return next((d for d in self.run_dirs() if self.ident(d) == ident), None)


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
