"""What a run's log says about where the run stands: read by resume, session plans and report."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .online import RECENT
from .runlog import LOG_NAME, load_artifact, read_log
from .trial import FinishedTrial, Measurement, TrialStatus

if TYPE_CHECKING:
    from .recipe import Experiment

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
    learnt: dict[int, dict[str, Any]] = field(default_factory=dict)  # trial -> its learnt record
    recent: deque[float] = field(default_factory=lambda: deque(maxlen=RECENT))  # the last completed scores

    forced: dict[str, Any] | None = None  # the last `force` event: the recipe now in effect
    _last_time: float | None = None  # of the segment's latest record; None between segments

    @classmethod
    def from_records(cls, records: list[dict[str, Any]]) -> RunState:
        state = cls()
        for record in records:
            state.add(record)
        return state

    def add(self, record: dict[str, Any]) -> None:
        kind, event = record["type"], record.get("event")
        if event not in OFF_CLOCK_EVENTS:
            self._clock(record["t"], kind == "header" or event == "resume", kind == "end")
        if kind == "header":
            self.header = record
        elif kind == "trial_start":
            self.started[(record["trial"], record["attempt"])] = record
            self.next_index = max(self.next_index, record["trial"] + 1)
        elif kind == "trial":
            self._add_trial(record)
        elif kind == "learnt":
            self.learnt[record["trial"]] = record
        elif kind == "confirm":
            self.confirm = record
        elif kind == "end":
            self.last_end = record
        elif event == "force":
            self.forced = record
        elif event == "repaired" and record["lost_seqs"]:
            self.last_end = None  # records were lost after it was written: the run is open again

    def _clock(self, now: float, starts: bool, ends: bool) -> None:
        if not starts and self._last_time is not None:
            self.elapsed += now - self._last_time
        self._last_time = None if ends else now

    def _add_trial(self, record: dict[str, Any]) -> None:
        self.started.pop((record["trial"], record["attempt"]), None)
        self.attempts.setdefault(record["trial"], []).append(record)
        self.next_index = max(self.next_index, record["trial"] + 1)
        if not TrialStatus(record["status"]).is_final():
            self.unresolved.add(record["trial"])
            return
        self.unresolved.discard(record["trial"])
        self.final[record["trial"]] = record
        if record["status"] == TrialStatus.COMPLETED.value:
            self.trial_seconds += record.get("ask_seconds", 0.0) + record.get("run_seconds", 0.0)
            self.completed_count += 1
            self.recent.append(record["score"])
        if record["status"] == TrialStatus.COMPLETED.value and (self.best is None or record["score"] > self.best["score"]):
            self.best = record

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


def is_complete(state: RunState, experiment: Experiment) -> bool:
    """The one answer to "is this run done?" (runner, needed runs, session plans): it ended
    completed under the recipe it would be run with now. A run completed under another recipe
    is not complete for this one: resuming it is refused unless forced."""
    return (state.header is not None and state.last_end is not None and state.last_end["status"] == "completed"
            and state.recipe_hash == experiment.hash())


#: What a component's identity key stands for, in a refused resume's words.
_IDENTITY_WORDS = {"simulator_sha256": "the simulator's code", "profile_sha256": "the simulated rig's hardware profile",
                   "target_source_sha256": "the target's source"}


def input_changes(state: RunState, experiment: Experiment) -> list[str]:
    """How the recipe a run began (or was last forced) with differs from `experiment`'s, one
    readable line each: the recipe's fields ("recipe budget.trials: 250 -> 300"), then the
    components' identities ("the simulator's code changed since the run began (quadratot ...)").
    Empty when the hashes agree. The optimiser's inputs are compared on resume only (runner)."""
    current = experiment.hash()
    if state.header is None or state.recipe_hash == current:
        return []
    from .provenance import recipe_changes
    from .recipe import hashed_fields

    began = state.forced or state.header
    then, now = hashed_fields(state.recipe), hashed_fields(experiment.resolved())
    changes = [f"recipe {c}" for c in recipe_changes(then, now)]
    changes += _changed_components(began.get("components"), experiment.components(),
                                   "the run began" if state.forced is None else "it was last forced")
    return changes or [f"recipe hash {state.recipe_hash[:12]} -> {current[:12]}"]


def _changed_components(then: dict[str, Any] | None, now: dict[str, Any], since: str) -> list[str]:
    if then is None:  # a header written before components were recorded
        return []

    def shown(value: Any) -> str:
        return "not recorded" if value is None else str(value)[:12]

    changes = []
    for name, part in now.items():
        logged = then.get(name, {})
        for key in [*part, *(k for k in logged if k not in part)]:
            if key != "kind" and logged.get(key) != part.get(key):  # a changed kind is a recipe line
                what = _IDENTITY_WORDS.get(key, f"{name}.{key}")
                changes.append(f"{what} changed since {since} ({part['kind']} {shown(logged.get(key))} then, "
                               f"{shown(part.get(key))} now)")
    return changes


def changes_in_brief(state: RunState, experiment: Experiment, most: int = 2) -> str:
    """input_changes for a plan's line: the first `most` of them, and how many more."""
    changes = input_changes(state, experiment)
    more = f"; and {len(changes) - most} more" if len(changes) > most else ""
    return "; ".join(changes[:most]) + more


def read_state(run_dir: Path) -> RunState:
    """The state of the run in `run_dir`, read without locking it (empty if there is none)."""
    return RunState.from_records(read_log(Path(run_dir) / LOG_NAME).records)


def run_status(run_dir: Path, experiment: Experiment) -> str:
    """What a plan lists: "new" (no run yet), "complete" (is_complete), "changed" (begun with
    other inputs: its resume is refused without --force, see input_changes) or "unfinished"."""
    state = read_state(run_dir)
    if state.header is None:
        return "new"
    if is_complete(state, experiment):
        return "complete"
    return "changed" if state.recipe_hash != experiment.hash() else "unfinished"
