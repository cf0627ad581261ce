"""A run loaded for analysis in Python: its header, its trials, a pandas frame of them.

    >>> run = gaitctl.load_run("results/quickstart/seed-1")
    >>> run.trials_frame().sort_values("score").tail()
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..optimisers.priors import SourceRun
from ..runlog import LOG_NAME
from ..runstate import RunState
from ..trial import TrialStatus
from .extract import RunReport, read_state, summarise

TRIAL_COLUMNS = ("trial", "status", "score", "attempts", "repeats", "duration_s", "ask_s", "finished_at", "reason")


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

    def trial_rows(self) -> list[dict[str, Any]]:
        return trial_rows(self.state)

    def trials_frame(self):
        """A pandas DataFrame: one row per trial, a column per parameter, then score, status,
        attempts, repeats, durations, the time it finished and the reason it was abandoned."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("trials_frame() needs pandas: pip install 'gaitctl[analysis]'") from None
        rows = self.trial_rows()
        names = list(self.recipe["space"]["dimensions"])
        frame = pd.DataFrame(rows, columns=[*TRIAL_COLUMNS[:1], *names, *TRIAL_COLUMNS[1:]])
        frame["finished_at"] = pd.to_datetime(frame["finished_at"], unit="s", utc=True)
        return frame.set_index("trial", drop=False).rename_axis(None)  # unnamed: "trial" means the column

    def __repr__(self) -> str:
        s = self.summary
        return f"<Run {s.name} at {self.path}: {s.status}, {s.completed}/{s.budget} trials>"


def trial_rows(state: RunState) -> list[dict[str, Any]]:
    """One plain dict per final trial: its parameters by name, then the TRIAL_COLUMNS."""
    rows = []
    for trial, record in sorted(state.final.items()):
        completed = record["status"] == TrialStatus.COMPLETED.value
        rows.append({"trial": trial, **record["params"], "status": record["status"],
                     "score": record.get("score") if completed else None,
                     "attempts": len(state.attempts.get(trial, [])) or 1, "repeats": len(record.get("repeats", [])),
                     "duration_s": record.get("run_seconds"), "ask_s": record.get("ask_seconds"),
                     "finished_at": record["t"], "reason": record.get("reason", "")})
    return rows


def load_run(path: str | Path) -> Run:
    """The run in `path` (a run directory); InputError if it is not one."""
    path = Path(path)
    contents, state = read_state(path)
    digest = hashlib.sha256((path / LOG_NAME).read_bytes()).hexdigest()
    return Run(str(path), digest, state, summarise(path, contents, state))
