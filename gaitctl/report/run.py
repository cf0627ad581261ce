"""A run loaded for analysis in Python: its header, its trials, a pandas frame of them.

    >>> run = gaitctl.load_run("results/quickstart/seed-1")
    >>> run.trials_frame().sort_values("score").tail()
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gaitctl.core.trial import TrialStatus
from gaitctl.runs.log import LOG_NAME
from gaitctl.runs.sources import SourceRun
from gaitctl.runs.state import RunState

from .extract import RunReport, read_state, summarise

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

    def trial_rows(self, observations: bool = False) -> list[dict[str, Any]]:
        return trial_rows(self.state, observations)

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


def trial_rows(state: RunState, observations: bool = False) -> list[dict[str, Any]]:
    """One plain dict per final trial: its parameters by name, then the TRIAL_COLUMNS, then
    with `observations` its `observation_cells` (the exports have them; the live view, which
    lists every trial of a run it reloads as it grows, does not)."""
    rows = []
    for trial, record in sorted(state.final.items()):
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
    """The run in `path` (a run directory); InputError if it is not one."""
    path = Path(path)
    contents, state = read_state(path)
    digest = hashlib.sha256((path / LOG_NAME).read_bytes()).hexdigest()
    return Run(str(path), digest, state, summarise(path, contents, state))
