"""What a run's log says about where the run stands: read by resume, session plans and report."""

from __future__ import annotations

import bisect
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from gaitctl.core.errors import DamagedLog, InputError, Problem
from gaitctl.core.trial import FinishedTrial, Measurement, TrialStatus

from .log import LOG_NAME, Damage, LogContents, load_artifact, read_intact, read_log
from .online import RECENT

OFF_CLOCK_EVENTS = ("recovered", "repaired", "damaged")  # written between segments, or for records lost


@dataclass
class Pending:
    """A trial to run (again) before anything new is asked."""

    trial: int
    params: dict[str, Any]
    attempt: int
    faults: int
    ask_seconds: float


@dataclass
class RunState:
    """Built record by record (`add`), so a runner can keep it current at O(1) per record."""

    header: dict[str, Any] | None = None
    final: dict[int, dict[str, Any]] = field(default_factory=dict)  # trial -> completed/abandoned record
    attempts: dict[int, list[dict[str, Any]]] = field(default_factory=dict)  # trial -> its trial records
    started: dict[tuple[int, int], dict[str, Any]] = field(default_factory=dict)  # unfinished attempts
    confirm: dict[str, Any] | None = None
    last_end: dict[str, Any] | None = None
    best: dict[str, Any] | None = None
    next_index: int = 0
    unresolved: set[int] = field(default_factory=set)  # trials whose last attempt failed
    elapsed: float = 0.0  # seconds spent in the segments (header or resume event to the last record before
    # the next end or resume): time while no process ran the run is not counted
    trial_seconds: float = 0.0  # ask + run time of the completed trials
    completed_count: int = 0
    scored_trials: list[int] = field(default_factory=list)  # the completed final trials, in trial order
    scores: list[float] = field(default_factory=list)  # and their scores
    failed_attempts: int = 0
    learnt: dict[int, dict[str, Any]] = field(default_factory=dict)  # trial -> its learnt record
    recent: deque[float] = field(default_factory=lambda: deque(maxlen=RECENT))  # the last completed scores

    forced: dict[str, Any] | None = None  # the last `force` event: the recipe now in effect
    _last_time: float | None = None  # of the segment's latest record; None between segments
    _open: bool = False  # the latest segment (the header's, or a resume's) has no end record yet
    repairs: list[dict[str, Any]] = field(default_factory=list)  # the log's `repaired` events
    rerun: set[int] = field(default_factory=set)  # trials begun before the first repair and finished after it
    _begun_at_repair: int | None = None  # the last trial begun before the first repair

    @property
    def ended(self) -> dict[str, Any] | None:
        """The end record of the latest segment, or None while it has none (running, or killed,
        or reopened by a repair that lost records): what "complete" and a report's status read."""
        return None if self._open else self.last_end

    @classmethod
    def from_records(cls, records: list[dict[str, Any]]) -> RunState:
        state = cls()
        for record in records:
            state.add(record)
        return state

    def add(self, record: dict[str, Any], kept: Mapping[str, Any] | None = None) -> None:
        """Read `record`; a trial record is kept as `kept` when given (a compact form of it)."""
        kind, event = record["type"], record.get("event")
        if event not in OFF_CLOCK_EVENTS:
            self._clock(record["t"], kind == "header" or event == "resume", kind == "end")
        if kind == "header" or event == "resume":
            self._open = True
        if kind == "header":
            self.header = record
        elif kind == "trial_start":
            self.started[(record["trial"], record["attempt"])] = record
            self.next_index = max(self.next_index, record["trial"] + 1)
        elif kind == "trial":
            self._add_trial(record, record if kept is None else kept)
        elif kind == "learnt":
            self.learnt[record["trial"]] = record
        elif kind == "confirm":
            self.confirm = record
        elif kind == "end":
            self.last_end, self._open = record, False
        elif event == "force":
            self.forced = record
        elif event == "repaired":
            self.repairs.append(record)
            if self._begun_at_repair is None:
                self._begun_at_repair = self.next_index - 1
            if record["lost_seqs"]:
                self.last_end = None  # records were lost after it was written: the run is open again

    def _clock(self, now: float, starts: bool, ends: bool) -> None:
        if not starts and self._last_time is not None:
            self.elapsed += now - self._last_time
        self._last_time = None if ends else now

    def _add_trial(self, record: dict[str, Any], kept: Mapping[str, Any]) -> None:
        self.started.pop((record["trial"], record["attempt"]), None)
        self.attempts.setdefault(record["trial"], []).append(kept)
        self.next_index = max(self.next_index, record["trial"] + 1)
        if not TrialStatus(record["status"]).is_final():
            self.unresolved.add(record["trial"])
            self.failed_attempts += record["status"] == TrialStatus.FAILED.value
            return
        self.unresolved.discard(record["trial"])
        if self._begun_at_repair is not None and record["trial"] <= self._begun_at_repair:
            self.rerun.add(record["trial"])
        self._score(record)
        self.final[record["trial"]] = kept
        if record["status"] == TrialStatus.COMPLETED.value:
            self.trial_seconds += record.get("ask_seconds", 0.0) + record.get("run_seconds", 0.0)
            self.completed_count += 1
            self.recent.append(record["score"])
        if record["status"] == TrialStatus.COMPLETED.value and (self.best is None or record["score"] > self.best["score"]):
            self.best = kept

    def _score(self, record: dict[str, Any]) -> None:
        """Keep the completed trials' scores in trial order as trials finish in any order
        (mostly after the last)."""
        trial, previous = record["trial"], self.final.get(record["trial"])
        if previous is not None and previous["status"] == TrialStatus.COMPLETED.value:
            at = bisect.bisect_left(self.scored_trials, trial)
            del self.scored_trials[at], self.scores[at]
        if record["status"] == TrialStatus.COMPLETED.value:
            at = bisect.bisect_left(self.scored_trials, trial)
            self.scored_trials.insert(at, trial)
            self.scores.insert(at, record["score"])

    @property
    def mean_trial_seconds(self) -> float:
        """Expected duration of the next trial: the mean of those completed (0 before any)."""
        return self.trial_seconds / self.completed_count if self.completed_count else 0.0

    @property
    def recipe(self) -> dict[str, Any]:
        return (self.forced or self.header)["recipe"]

    @property
    def recipe_hash(self) -> str:
        return (self.forced or self.header)["recipe_hash"]

    @property
    def open_starts(self) -> list[dict[str, Any]]:
        """Attempts that started but never finished: the process died during them."""
        return sorted(self.started.values(), key=lambda r: r["seq"])

    @property
    def completed(self) -> list[dict[str, Any]]:
        return [r for _, r in sorted(self.final.items()) if r["status"] == TrialStatus.COMPLETED.value]

    def lost_trials(self) -> list[int]:
        """Trials below the next index with no record left (a repair put `damaged` events in
        place of their records): a resume asks them again before any new trial. O(trials)."""
        seen = set(self.attempts).union(trial for trial, _ in self.started)
        return [trial for trial in range(self.next_index) if trial not in seen]

    def pending(self) -> list[Pending]:
        """Trials whose last attempt failed, in trial order: they are retried first."""
        out = []
        for trial in self.unresolved:
            records = self.attempts[trial]
            last = records[-1]
            faults = sum(1 for r in records if r.get("cause") == "fault")
            out.append(Pending(trial, last["params"], last["attempt"] + 1, faults, last.get("ask_seconds", 0.0)))
        return sorted(out, key=lambda p: p.trial)


def finished_trial(record: dict[str, Any], run_dir: Path, learnt: dict[str, Any] | None = None) -> FinishedTrial:
    """A final trial record as the optimiser was told it, artifacts loaded and checked; with
    the trial's `learnt` record, what the optimiser learnt from it too."""
    repeats = tuple(
        Measurement(r["score"], r.get("observations", {}),
                    {a["name"]: load_artifact(run_dir, a) for a in r.get("artifacts", [])},
                    r.get("seconds", 0.0))
        for r in record.get("repeats", []) if r.get("score") is not None
    )
    arrays = {a["name"]: load_artifact(run_dir, a) for a in (learnt or {}).get("artifacts", [])}
    return FinishedTrial(record["trial"], record["params"], TrialStatus(record["status"]),
                         record.get("score"), repeats, record.get("reason", ""), arrays)


@dataclass(frozen=True)
class LoggedState:
    """A run's log as read (its records, the damage that stopped the reading, its digest) and
    where the run stands by it."""

    state: RunState
    contents: LogContents


def read_state(run_dir: Path, *, required: bool = False, intact: bool = False) -> LoggedState:
    """The log of the run in `run_dir` and where the run stands by it, read without locking
    or changing the log (a run may be appending to it). A torn last record is left out.

    intact: a run about to be continued (resume, run): any other damage is DamagedLog;
        else the records before the damage are read (a plan, a report, a run a recipe reads).
    required: a run must be there (a report, a run a recipe reads): no log, or a log without
        a valid header, is InputError, a damaged header DamagedLog; else each of these is the
        empty state, no run yet (a plan, a run about to start; a damaged header is still
        DamagedLog with `intact`)."""
    run_dir = Path(run_dir)
    path = run_dir / LOG_NAME
    if required and not path.is_file():
        raise InputError(Problem(str(run_dir), f"not a run directory (no {LOG_NAME})"))
    contents = read_intact(run_dir) if intact else read_log(path)
    state = RunState.from_records(contents.records)
    if required:
        require_header(state, contents.damage, run_dir)
    return LoggedState(state, contents)


def require_header(state: RunState, damage: Damage | None, run_dir: Path) -> None:
    """Refuse a log read into `state` up to `damage` that holds no run: DamagedLog when its
    header is damaged (with what can be done about it), else InputError when it has none."""
    if state.header is None and damage is not None and not damage.torn:
        raise DamagedLog(run_dir, damage)
    if state.header is None:
        raise InputError(Problem(str(Path(run_dir) / LOG_NAME), "the log has no valid header record"))
