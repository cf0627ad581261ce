"""Value objects that travel between robot, tracker, runner and optimiser."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np


class TrialStatus(str, enum.Enum):
    """Ax's trial states: failed attempts are retried, abandoned trials are never proposed again."""

    RUNNING = "running"
    COMPLETED = "completed"
    FAILED = "failed"
    ABANDONED = "abandoned"

    def is_final(self) -> bool:
        """Final trials are told to the optimiser; failed attempts are retried instead."""
        return self in (TrialStatus.COMPLETED, TrialStatus.ABANDONED)


@dataclass(frozen=True)
class Series:
    """A raw recording kept for re-analysis: one row per sample, `columns` naming each column
    with its unit (time first, in seconds from the start of the repeat)."""

    columns: tuple[str, ...]
    values: np.ndarray

    def __post_init__(self) -> None:
        if np.ndim(self.values) != 2 or np.shape(self.values)[1] != len(self.columns):
            raise ValueError(f"a series with columns {self.columns} needs rows of {len(self.columns)} values, "
                             f"but got shape {np.shape(self.values)}")


@dataclass(frozen=True)
class Execution:
    """What a robot reports after executing one parameter set once.

    `truth` is a simulator's noise-free score (None on real hardware); `events` are things
    that happened during the execution, such as {"event": "reset", "reason": "halted"}, each
    with, if it can say, `when` it came: "before" the trial's motion (preparing it) or "after"
    it (what the motion led to; the console shows it after the trial's line);
    `artifacts` are recordings (time series) kept next to the log and referenced by checksum,
    which the optimiser is told; `raw` is what the rig commanded and sensed (`gaitctl.runs.rawdata`),
    kept for re-analysis only.
    """

    truth: float | None = None
    observations: dict[str, Any] = field(default_factory=dict)
    artifacts: dict[str, np.ndarray] = field(default_factory=dict)
    events: list[dict[str, Any]] = field(default_factory=list)
    raw: dict[str, Series] = field(default_factory=dict)


@dataclass(frozen=True)
class Measurement:
    """One repeat of one trial, as measured by the tracker (its `raw`: the tracker's samples;
    the rig adds the robot's)."""

    score: float
    observations: dict[str, Any] = field(default_factory=dict)
    artifacts: dict[str, np.ndarray] = field(default_factory=dict)
    seconds: float = 0.0
    raw: dict[str, Series] = field(default_factory=dict)


@dataclass(frozen=True)
class FinishedTrial:
    """A trial as told to the optimiser: completed with a score, or abandoned without one."""

    index: int
    params: dict[str, Any]
    status: TrialStatus
    score: float | None = None
    repeats: tuple[Measurement, ...] = ()
    reason: str = ""
    learnt: dict[str, np.ndarray] = field(default_factory=dict)  # on replay: what `Optimiser.learnt` gave


    @property
    def observations(self) -> dict[str, Any]:
        """Observations of the last repeat: the state the robot was left in."""
        return self.repeats[-1].observations if self.repeats else {}


@dataclass(frozen=True)
class Learnt:
    """What an optimiser learnt from one trial and the log keeps: `notes` (JSON fields, such as
    a prediction beside the measurement) and `arrays` (a trained model), stored as artifacts."""

    notes: dict[str, Any] = field(default_factory=dict)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass(frozen=True)
class TrialContext:
    """Where a repeat stands in the run, for trackers that talk to an operator."""

    trial: int
    attempt: int
    repeat: int
    repeats: int
    params: dict[str, Any]
