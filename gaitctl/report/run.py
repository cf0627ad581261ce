"""A run loaded for analysis in Python: its header, its trials, a pandas frame of them.

    >>> run = gaitctl.load_run("results/quickstart/seed-1")
    >>> run.trials_frame().sort_values("score").tail()
"""

from __future__ import annotations

import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from gaitctl.core.trial import TrialStatus
from gaitctl.runs.log import LOG_NAME, LogFollower, decode_record
from gaitctl.runs.sources import SourceRun
from gaitctl.runs.state import RunState, read_state, require_header

from .extract import RunReport, summarise

HELD = ("trial", "status", "score")  # what the state and the summary read of every trial at each change
_ABSENT = object()
TRIAL_COLUMNS = ("trial", "status", "score", "attempts", "repeats", "duration_s", "ask_s", "finished_at", "reason")
OBSERVED = "obs_"  # before each observation's name, which may be a column's ("duration_s") or a parameter's


@dataclass(frozen=True)
class Run(SourceRun):
    """One run as its log records it (read without locking: a run in progress is fine);
    also what the papers' reports and the optimisers' priors read."""

    summary: RunReport | None = None

    @property
    def trials(self) -> list[dict[str, Any]]:
        """The final record of every trial (completed or abandoned), in trial order."""
        return [record for _, record in sorted(self.state.final.items())]

    @property
    def attempts(self) -> list[dict[str, Any]]:
        """Every trial record, failed attempts included, in log order."""
        return sorted((r for records in self.state.attempts.values() for r in records), key=lambda r: r["seq"])

    @property
    def confirm(self) -> dict[str, Any] | None:
        return self.state.confirm

    @property
    def status(self) -> str:
        return self.summary.status

    @property
    def best(self) -> dict[str, Any] | None:
        return self.state.best

    def trial_rows(self, observations: bool = False, first: int = 0) -> list[dict[str, Any]]:
        return trial_rows(self.state, observations, first)

    def trials_frame(self):
        """A pandas DataFrame: one row per trial, a column per parameter, then score, status,
        attempts, repeats, durations, the time it finished, the reason it was abandoned, and
        what the robot and tracker observed (`obs_NAME`, `observation_cells`)."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("trials_frame() needs pandas: pip install 'gaitctl[analysis]'") from None
        rows = self.trial_rows(observations=True)
        names = list(self.recipe["space"]["dimensions"])
        frame = pd.DataFrame(rows, columns=[*TRIAL_COLUMNS[:1], *names, *TRIAL_COLUMNS[1:], *observed_columns(rows)])
        frame["finished_at"] = pd.to_datetime(frame["finished_at"], unit="s", utc=True)
        return frame.set_index("trial", drop=False).rename_axis(None)  # unnamed: "trial" means the column

    def __repr__(self) -> str:
        s = self.summary
        repaired = f"; {s.repaired}" if s.repaired else ""
        return f"<Run {s.name} at {self.path}: {s.status}, {s.completed}/{s.budget} trials{repaired}>"


def trial_rows(state: RunState, observations: bool = False, first: int = 0) -> list[dict[str, Any]]:
    """One plain dict per final trial, in trial order from the `first`-th on: its parameters
    by name, then the TRIAL_COLUMNS, then with `observations` its `observation_cells` (the
    exports have them; the live view, which lists trials of a run it reloads as it grows,
    does not)."""
    rows = []
    for trial in sorted(state.final)[first:]:
        record = state.final[trial]
        completed = record["status"] == TrialStatus.COMPLETED.value
        rows.append({"trial": trial, **record["params"], "status": record["status"],
                     "score": record.get("score") if completed else None,
                     "attempts": len(state.attempts.get(trial, [])) or 1, "repeats": len(record.get("repeats", [])),
                     "duration_s": record.get("run_seconds"), "ask_s": record.get("ask_seconds"),
                     "finished_at": record["t"], "reason": record.get("reason", ""),
                     **(observation_cells(record) if observations else {})})
    return rows


def observation_cells(record: dict[str, Any]) -> dict[str, Any]:
    """What the robot and tracker observed in a trial's last repeat (a biped's roll_velocity,
    outcome, clearance_mm), as OBSERVED + name: the single values only; a list or a mapping
    (a biped's state vector) stays in the log."""
    repeats = record.get("repeats") or [{}]
    return {OBSERVED + name: value for name, value in (repeats[-1].get("observations") or {}).items()
            if value is None or isinstance(value, (str, int, float, bool))}


def observed_columns(rows: list[dict[str, Any]]) -> list[str]:
    """The observation columns of `rows` (trial_rows'), in the order first seen."""
    return list(dict.fromkeys(key for row in rows for key in row if key.startswith(OBSERVED)))


def load_run(path: str | Path) -> Run:
    """The run in `path` (a run directory); InputError if it is not one, DamagedLog if its
    header is damaged."""
    path = Path(path)
    read = read_state(path, required=True)
    return Run(str(path), read.contents.sha256, read.state, summarise(path, read.state, read.contents.damage))


@lru_cache(maxsize=64)
def _parsed(line: bytes) -> dict[str, Any]:
    """A kept line's record; a trial's row reads several of its fields in turn, so the last few
    are parsed once (callers only read them)."""
    return decode_record(line)


class LineRecord(Mapping):
    """A trial record kept as its log line, with the fields read of every trial at each change
    held apart and the rest parsed when asked for: a long run followed live takes less memory
    than its parsed records would (benchmarks/README.md, "`gaitctl serve` on a long run")."""

    __slots__ = ("_line", *HELD)

    def __init__(self, record: dict[str, Any], line: bytes):
        self._line = line
        for key in HELD:
            setattr(self, key, record.get(key, _ABSENT))
        self.status = sys.intern(self.status)

    def __getitem__(self, key: str) -> Any:
        if key in HELD:
            value = getattr(self, key)
            if value is _ABSENT:
                raise KeyError(key)
            return value
        return _parsed(self._line)[key]

    def __iter__(self) -> Iterator[str]:
        return iter(_parsed(self._line))

    def __len__(self) -> int:
        return len(_parsed(self._line))


class FollowedRun:
    """A run whose log is read as it grows (the live view's): each `update` parses only the
    records appended since the last and adds them to the state built so far; a log cut back
    or rewritten is read whole again (runs.log.LogFollower). Not thread-safe: the caller
    holds one lock per run, and the state handed out keeps growing with later updates."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._log = LogFollower(self.path / LOG_NAME)
        self._start()

    def update(self) -> Run:
        """The run as its log now stands; InputError while the log has no header, DamagedLog
        when its header is damaged, OSError when it cannot be read."""
        damage = self._log.read(self._start, self._add)
        require_header(self._state, damage, self.path)
        # the digest is of the records read: the file's own unless a torn record ends it
        return Run(str(self.path), self._log.sha256.hexdigest(), self._state,
                   summarise(self.path, self._state, damage))

    def _start(self) -> None:
        self._state = RunState()
        self.updated: float | None = None  # the time of the latest trial record, of the header before one

    def _add(self, record: dict[str, Any], line: bytes) -> None:
        if record["type"] in ("header", "trial"):
            self.updated = max(self.updated or 0.0, record["t"])
        self._state.add(record, LineRecord(record, line) if record["type"] == "trial" else None)
