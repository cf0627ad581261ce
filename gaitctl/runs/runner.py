"""The trial loop: ask, run the robot (repeats), measure, aggregate, tell, append.

One loop serves every learning shape: episodic trials from a reset robot, thousands of short
online steps whose resets are robot events, and model-based iterations whose recordings are
stored as artifacts. Every outcome is classified and recorded (Optuna's `_run_trial`):
completed, failed (retried with the same parameters up to `max_retry` robot faults) or
abandoned (told to the optimiser, never proposed again).
"""

from __future__ import annotations

import math
import statistics
import time
from collections import deque
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, ContextManager, Sequence

import numpy as np

from gaitctl.core.errors import (
    EXIT_FAILURE,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TERMINATED,
    Aborted,
    GaitctlError,
    InputError,
    InterventionRequired,
    OptimiserError,
    RobotFault,
    RobotLost,
    RunStateError,
)
from gaitctl.core.optimiser import Optimiser, ask_rng
from gaitctl.core.recipe import Experiment, logged_dropped
from gaitctl.core.trial import FinishedTrial, Measurement, TrialContext, TrialStatus

from . import provenance
from .identity import input_changes, is_complete, unchanged_or_forced
from .log import LOCK_NAME, LOG_NAME, RunLock, RunLog, store_artifact
from .operator import Operator
from .rawdata import store_raw
from .rig import Rig
from .riglock import rig_lock
from .signals import SignalGuard
from .state import Pending, RunState, finished_trial, read_state

# (robot, tracker) noise streams: a confirmation's repeats draw from streams of their own,
# not from the trials' (their keys, a repeat number and faults, would otherwise be trials').
_TRIAL_STREAMS, _CONFIRM_STREAMS = (1, 2), (3, 4)


class RunObserver:
    """Receives what the runner does, to display it; the default shows nothing."""

    def started(self, run_dir: Path, experiment: Experiment, state: RunState) -> None:
        """The run (or its resumed segment) begins, before the logged trials are replayed."""

    def record(self, record: dict[str, Any], progress: Progress) -> None:
        """A record was appended to the log."""

    def stop_requested(self) -> None:
        """The first Ctrl-C arrived: the current trial will finish first."""

    def warn(self, message: str) -> None:
        """Something the operator must hear about even with --quiet (a recovered log)."""

    def interrupted_display(self) -> ContextManager[None]:
        """Held while the operator is asked something: a live display steps aside."""
        return nullcontext()

    def log_failed(self, error: GaitctlError) -> None:
        """The log refused a write, so the run ends without an end record: a live display ends
        here (the error itself is said by whoever catches it)."""

    def working(self, what: str) -> ContextManager[None]:
        """Held while the run waits on a long computation before its trials (`what`, such as
        `Optimiser.preparation`): said, since the optimiser may not say it."""
        return nullcontext()


@dataclass
class Progress:
    finished: int
    budget: int
    best: dict[str, Any] | None
    elapsed: float
    recent: Sequence[float] = ()  # the last completed trials' scores (online.RECENT of them)


@dataclass(frozen=True)
class RunResult:
    run_dir: Path
    status: str
    reason: str
    exit_code: int
    best: dict[str, Any] | None
    recent: tuple[float, ...] = ()  # the last completed scores (online.RECENT): an online learner's result


def repeat_rng(seed: int, stream: int, *key: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, stream, *key]))


def run(experiment: Experiment, run_dir: Path, *, resume: bool = False, force: bool = False,
        observer: RunObserver | None = None, deadline: float | None = None, rig_wait: float = 0.0,
        holder: str = "", operator: Operator | None = None, wait_for_dir: bool = False,
        lock: RunLock | None = None) -> RunResult:
    """Start a run in `run_dir`, or continue the one there when `resume` is set.

    The robot's rig is held for the whole run when it is exclusive (waiting up to `rig_wait`
    seconds for it); `wait_for_dir` waits for another process holding `run_dir`. With
    a `deadline` (a time.time() value) no trial starts that is expected, from the durations
    logged so far, to end after it; the run then ends `stopped`, resumable. When the tracker
    loses the robot, the rig is parked and the `operator` decides; with none (unattended) the
    run ends `paused`, resumable.
    Raises RunStateError when the directory holds a run and `resume` is not set, or when the
    recipe changed since the run began and `force` is not set; BusyError when the rig or the
    run directory is taken. `lock`, the run directory's lock already held by the caller, is
    taken over (and released).
    """
    profile = experiment.rig()
    with rig_lock(profile, wait=rig_wait, holder=holder or f"gaitctl run {run_dir}") if profile else nullcontext():
        return _run(experiment, Path(run_dir), resume=resume, force=force, observer=observer, deadline=deadline,
                    operator=operator or Operator(), wait_for_dir=wait_for_dir, lock=lock)


def run_prerequisites(experiment: Experiment, observer: Callable[[], RunObserver], *,
                      announce: Callable[[str], None] | None = None, rig_wait: float = 0.0,
                      seen: frozenset[str] = frozenset()) -> list[RunResult]:
    """Produce, with the recipes they name, the runs `experiment` reads that are not complete."""
    results = []
    for run_dir, recipe in experiment.prerequisites():
        needed, state = prerequisite(experiment, run_dir, recipe)
        if is_complete(state, needed):
            continue
        if recipe in seen:
            raise InputError(f"{recipe}: recipes that produce each other's runs form a cycle")
        if announce:
            announce(f"{run_dir} is needed first; producing it: gaitctl run {recipe} --output {run_dir} --resume")
        results += run_prerequisites(needed, observer, announce=announce, rig_wait=rig_wait, seen=seen | {recipe})
        # another process may be producing the same run: wait for it, then find it complete
        result = run(needed, Path(run_dir), resume=True, observer=observer(), rig_wait=rig_wait, wait_for_dir=True)
        if result.exit_code in (EXIT_INTERRUPTED, EXIT_TERMINATED):  # the signal ends what needed it too
            raise Aborted("SIGINT" if result.exit_code == EXIT_INTERRUPTED else "SIGTERM", result.exit_code)
        if result.status != "completed":
            raise GaitctlError(f"{run_dir} ended {result.status} ({result.reason}); it is needed by {experiment.source}")
        results.append(result)
    return results


def prerequisite(experiment: Experiment, run_dir: str, recipe: str) -> tuple[Experiment, RunState]:
    """The experiment that makes `run_dir`, a run `experiment` reads, with `recipe`, and what
    the run directory holds so far; InputError when it holds a run made with other inputs."""
    from gaitctl.core.recipe import load_recipe

    if not Path(recipe).is_file():
        raise InputError(experiment.prerequisite_problem(run_dir, recipe, (
            f"{recipe}, the recipe named to make {run_dir}, is not there (a relative path is read from the "
            f"working directory, {Path.cwd()}); run from the folder it is relative to, or give its full path")))
    state = read_state(run_dir).state
    # a needed run may have been produced with its own seed (`--seed 2 --output .../seed-2`)
    needed = load_recipe(recipe, {"seed": state.header["seed"]}) if state.header else load_recipe(recipe)
    changed = input_changes(state, needed)
    if changed:  # neither made by that recipe nor to be made by it without a decision
        raise InputError(experiment.prerequisite_problem(run_dir, recipe, _made_otherwise(
            run_dir, recipe, state.header["seed"], changed)))
    return needed, state


def _made_otherwise(run_dir: str, recipe: str, seed: int, changed: list[str]) -> str:
    return (f"{run_dir}, the run this reads, was made with other inputs than {recipe}, the recipe "
            "named to make it (the run's -> the recipe's):\n" + "".join(f"  {c}\n" for c in changed)
            + "  name in `recipe:` the recipe the run was made with, or leave `recipe:` out to read the run as it is; "
            f"to continue it under {recipe} instead: gaitctl run {recipe} --output {run_dir} --seed {seed} "
            "--resume --force")


def _run(experiment: Experiment, run_dir: Path, *, resume: bool, force: bool, observer: RunObserver | None,
         deadline: float | None, operator: Operator, wait_for_dir: bool = False,
         lock: RunLock | None = None) -> RunResult:
    observer = observer or RunObserver()
    made = [folder for folder in (run_dir, *run_dir.parents) if not folder.exists()]  # by the lock, below
    # locked before the log is read: a busy run is refused at once, however long its log
    lock = lock or RunLock(run_dir, wait=wait_for_dir, on_wait=observer.warn)
    try:
        logged = read_state(run_dir, intact=True)  # read-only: nothing written yet
        before = logged.state
        if is_complete(before, experiment):  # run again, or resumed: nothing to do, and it is said
            if logged.contents.damage is not None:  # a torn tail after the end: left as it is, said
                observer.warn(f"{run_dir}/{LOG_NAME}: {logged.contents.damage}; the run is complete without it, "
                              f"and the log is left as it is (`gaitctl repair {run_dir}` cuts it)")
            lock.release()
            return RunResult(run_dir, "completed", "the run was already complete", EXIT_OK, before.best,
                             tuple(before.recent))
        if before.header is not None and not resume:
            raise RunStateError(f"{run_dir} already holds a run; continue it with --resume, "
                                "or choose another directory with --output")
        optimiser = _build_optimiser(experiment, observer)
        described = _plain({"kind": experiment.optimiser.kind, **optimiser.describe()})  # as the log will hold it
        log = RunLog.open(run_dir, lock=lock)
    except BaseException:
        lock.release()
        _remove_unused(made)  # refused before anything was written: nothing is left behind
        raise
    try:
        state = RunState.from_records(log.records)
        if state.header is None:
            if log.records:
                raise RunStateError(f"{run_dir}/log.jsonl does not start with a header")
            log.append("header", **provenance.header(experiment, run_dir, optimiser=described))
            _report_recovery(log, observer)
        else:
            _report_recovery(log, observer)
            for dropped in logged_dropped(state.recipe):
                observer.warn(dropped.note(str(log.run_dir)))
            forced = unchanged_or_forced(experiment, described, state, log.run_dir, force)
            log.append("event", event="resume")  # first: the resumed segment's clock starts here
            if forced:
                log.append("event", event="force", **forced)
        return _Session(experiment, optimiser, log, observer, deadline, operator).execute()
    finally:
        log.close()


def _build_optimiser(experiment: Experiment, observer: RunObserver) -> Optimiser:
    part = experiment.optimiser
    what = part.cls.preparation(part.config, experiment.space)
    with observer.working(what) if what else nullcontext():
        return experiment.build("optimiser", space=experiment.space, seed=experiment.recipe.seed)


def _report_recovery(log: RunLog, observer: RunObserver) -> None:
    """A torn tail cut off when the log was opened: logged, and said on the console."""
    if log.recovered:
        log.append("event", event="recovered", **log.recovered)
        observer.warn(f"recovered {log.run_dir}/{LOG_NAME}: its last record was {log.recovered['reason']}; "
                      f"{log.recovered['bytes']} bytes were cut off into {log.recovered['quarantine']}")


class _Session:
    """One process's stretch of a run: from opening the log to its end record."""

    def __init__(self, experiment: Experiment, optimiser: Optimiser, log: RunLog, observer: RunObserver,
                 deadline: float | None, operator: Operator):
        self.experiment = experiment
        self.recipe = experiment.recipe
        self.space = experiment.space
        self.log = log
        self.observer = observer
        self.guard = SignalGuard(observer.stop_requested)
        self.state = RunState.from_records(log.records)
        self.started = time.monotonic()
        self.elapsed_before = self.state.elapsed
        self.optimiser = optimiser
        self.deadline = deadline
        self.operator = operator
        self.lost = deque(self.state.lost_trials())  # asked again first, under their own indices
        for trial in self.lost:  # what was learnt from the lost trial is not the new one's
            self.state.learnt.pop(trial, None)

    # -- bookkeeping -----------------------------------------------------------------------
    def append(self, type: str, *, durable: bool = True, **fields: Any) -> dict[str, Any]:
        # The state is updated inside the critical section: a SIGTERM held during the write is
        # raised only once the log and the state (and so the end record) agree on the record.
        with self.guard.critical():
            record = self.log.append(type, durable=durable, **fields)
            self.state.add(record)
        self.observer.record(record, self.progress())
        return record

    def progress(self) -> Progress:
        return Progress(len(self.state.final), self.recipe.budget.trials, self.state.best, self.elapsed(),
                        self.state.recent)

    def elapsed(self) -> float:
        return self.elapsed_before + time.monotonic() - self.started

    # -- the loop --------------------------------------------------------------------------
    def execute(self) -> RunResult:
        robot = self.experiment.build("robot", space=self.space, seed=self.recipe.seed)
        tracker = self.experiment.build("tracker", space=self.space)
        with self.guard:
            try:
                # said first: what closing and replaying append (a crashed attempt, a model
                # learnt again) is part of the resumed segment
                self.observer.started(self.log.run_dir, self.experiment, self.state)
                self._close_crashed_attempts()
                for record in list(self.state.final.values()):
                    robot.replay(self._tell(record))
                with Rig(robot, tracker) as rig:
                    status, reason = self._loop(rig)
                    if status == "completed" and self.recipe.confirm.repeats and self.state.confirm is None:
                        confirm_share = self.recipe.confirm.repeats / self.recipe.measure.repeats
                        late = self._past_deadline(confirm_share)
                        if late:
                            status, reason = "stopped", late
                        else:
                            self._confirm(rig)
            except BaseException as exc:
                if self.log.failure is not None:
                    # The log refused a write and appends nothing more (the rig is in its safe
                    # state, left by the `with` above): no end record, which would take the seq
                    # of the record the OS refused. Said even when a held signal came with it.
                    self.guard.wind_down()
                    self.observer.log_failed(self.log.failure)
                    raise self.log.failure  # itself, or in place of what it caused (a held signal)
                if isinstance(exc, Aborted):
                    self._close_open_attempts("aborted", str(exc))  # wherever the signal landed
                    return self._end("aborted", str(exc), exc.exit_code)
                if isinstance(exc, InterventionRequired):
                    self.append("event", event="pause", reason=str(exc))
                    return self._end("paused", str(exc), EXIT_FAILURE)
                self._end("failed", f"{type(exc).__name__}: {exc}", EXIT_FAILURE)
                raise
            return self._end(status, reason, EXIT_INTERRUPTED if status == "interrupted" else EXIT_OK)

    def _end(self, status: str, reason: str, code: int) -> RunResult:
        self.guard.wind_down()
        best = self.state.best
        summary = {k: best[k] for k in ("trial", "params", "score")} if best else None
        final = self.optimiser.final_params()  # an online learner's result, beside its best step
        self.append("end", status=status, reason=reason, finished=len(self.state.final), best=summary,
                    **({"final": _plain(final)} if final is not None else {}))
        return RunResult(self.log.run_dir, status, reason, code, best, tuple(self.state.recent))

    def _close_crashed_attempts(self) -> None:
        self._close_open_attempts("crash", "the process ended during this trial")

    def _close_open_attempts(self, cause: str, reason: str) -> None:
        """Record as failed every attempt whose start is logged and whose end is not."""
        for start in self.state.open_starts:
            self.append("trial", trial=start["trial"], attempt=start["attempt"], status=TrialStatus.FAILED.value,
                        cause=cause, reason=reason, params=start["params"],
                        ask_seconds=start.get("ask_seconds", 0.0), repeats=[])

    def _loop(self, rig: Rig) -> tuple[str, str]:
        while True:
            pending = self.state.pending()
            if self.guard.stop_requested:
                return "interrupted", "stopped by Ctrl-C after the current trial"
            if not pending:
                reason = self._stop_reason()
                if reason:
                    return "completed", reason
            late = self._past_deadline(1.0)
            if late:
                return "stopped", late
            self._attempt(rig, pending[0] if pending else self._ask())

    def _stop_reason(self) -> str | None:
        budget = self.recipe.budget
        if len(self.state.final) >= budget.trials:
            return f"budget of {budget.trials} trials reached"
        if budget.wall_clock is not None and self.elapsed() >= budget.wall_clock:
            return f"wall-clock budget of {budget.wall_clock:g} s reached"
        return self.optimiser.stop_reason()

    def _past_deadline(self, trials: float) -> str | None:
        """Why `trials` more trials would end after the deadline, judged by the logged durations."""
        if self.deadline is None:
            return None
        expected = trials * self.state.mean_trial_seconds
        if time.time() + expected <= self.deadline:
            return None
        return (f"the time window ends in {max(0.0, self.deadline - time.time()):.0f} s and the next trial takes "
                f"about {expected:.0f} s; resume to continue")

    def _ask(self) -> Pending:
        index = self.lost.popleft() if self.lost else self.state.next_index
        start = time.perf_counter()
        params = self.optimiser.ask(ask_rng(self.recipe.seed, index))
        ask_seconds = time.perf_counter() - start
        problem = self.space.violation(params)
        if problem:
            raise OptimiserError(f"{self.recipe.optimiser.kind} proposed a point outside the space: {problem}")
        return Pending(index, _plain(params), 1, 0, ask_seconds)

    def _attempt(self, rig: Rig, pending: Pending) -> None:
        common = {"trial": pending.trial, "attempt": pending.attempt, "params": pending.params,
                  "ask_seconds": round(pending.ask_seconds, 6)}
        start = time.perf_counter()
        measurements: list[Measurement] = []
        try:
            self.append("trial_start", durable=False, **common)
            # Keyed by faults, not attempts: a trial re-run after a crash measures what the
            # uninterrupted run measured (in simulation), so resumed runs stay identical.
            self._measure(rig, pending.params, measurements, _TRIAL_STREAMS, (pending.trial, pending.faults),
                          trial=pending.trial, attempt=pending.attempt)
        except RobotFault as fault:
            rig.safe_state()
            self.append("event", durable=False, event="fault", trial=pending.trial, reason=str(fault))
            final = pending.faults + 1 > self.recipe.measure.max_retry
            status = TrialStatus.ABANDONED if final else TrialStatus.FAILED
            record = self.append("trial", **common, status=status.value, cause="fault", reason=str(fault),
                                 repeats=self._repeats(measurements), run_seconds=_since(start))
            if final:
                self._tell(record)
            return
        except BaseException as exc:
            rig.safe_state()
            if (pending.trial, pending.attempt) not in self.state.started:
                raise  # the signal came before the start was written: there is no attempt to close
            if self.log.failure is not None:
                raise  # the log takes no more records: the resume closes the attempt and runs it again
            cause = {Aborted: "aborted", InterventionRequired: "paused"}.get(type(exc), "error")
            self.append("trial", **common, status=TrialStatus.FAILED.value, cause=cause,
                        reason=f"{type(exc).__name__}: {exc}" if cause == "error" else str(exc),
                        repeats=self._repeats(measurements), run_seconds=_since(start))
            raise
        scores = [m.score for m in measurements]
        score = self.recipe.measure.combine(scores)
        record = self.append("trial", **common, status=TrialStatus.COMPLETED.value, score=score,
                             repeats=self._repeats(measurements), run_seconds=_since(start))
        self._tell(record)

    def _tell(self, record: dict[str, Any]) -> FinishedTrial:
        """Tell a final trial (live or replayed) and keep what the optimiser learnt from it,
        unless the log holds it already (a process killed while learning learns it again)."""
        logged = self.state.learnt.get(record["trial"])
        trial = finished_trial(record, self.log.run_dir, logged)
        self.optimiser.tell(trial)
        learnt = None if logged is not None else self.optimiser.learnt()
        if learnt is not None:
            self.append("learnt", trial=record["trial"], **_plain(learnt.notes),
                        artifacts=[store_artifact(self.log.run_dir, n, a) for n, a in learnt.arrays.items()])
        return trial

    def _measure(self, rig: Rig, params: dict[str, Any], out: list[Measurement], streams: tuple[int, int],
                 key: tuple[int, ...], *, trial: int, attempt: int, repeats: int | None = None) -> None:
        repeats = repeats or self.recipe.measure.repeats
        for r in range(repeats):
            context = TrialContext(trial, attempt, r, repeats, params)
            robot_rng, tracker_rng = (repeat_rng(self.recipe.seed, stream, *key, r) for stream in streams)
            while True:
                try:
                    measurement, events = rig.repeat(params, context, robot_rng, tracker_rng)
                    break
                except RobotLost as lost:
                    measurement, events = self._intervene(rig, lost, context), []
                    if measurement is not None:
                        break
                    # retried: the same repeat again, with the same random streams
                    robot_rng, tracker_rng = (repeat_rng(self.recipe.seed, stream, *key, r) for stream in streams)
            for event in events:
                self.append("event", durable=False, trial=trial, attempt=attempt, **event)
            if not math.isfinite(measurement.score):
                raise RobotFault(f"the tracker returned a non-finite score ({measurement.score})")
            out.append(measurement)

    def _intervene(self, rig: Rig, lost: RobotLost, context: TrialContext) -> Measurement | None:
        """Park the rig and ask the operator: None to retry, a measurement to override; skip
        re-raises the fault, and pause (or nobody there) ends the run paused."""
        rig.safe_state()
        with self.observer.interrupted_display():
            decision = self.operator.decide(str(lost), context)
        self.append("event", event="intervention", trial=context.trial, repeat=context.repeat, reason=str(lost),
                    action=decision.action, **({"score": decision.score} if decision.action == "override" else {}))
        if decision.action == "retry":
            return None
        if decision.action == "override":
            return Measurement(decision.score, {"override": True, "lost": str(lost)}, {}, 0.0)
        if decision.action == "skip":
            raise lost
        raise InterventionRequired(f"{lost}; reposition the robot, then resume the run")

    def _repeats(self, measurements: list[Measurement]) -> list[dict[str, Any]]:
        repeats = []
        for m in measurements:
            raw = store_raw(self.log.run_dir, m.raw, self.recipe.raw)
            repeats.append({"score": float(m.score), "observations": _plain(m.observations),
                            "seconds": round(m.seconds, 6),
                            "artifacts": [store_artifact(self.log.run_dir, n, a) for n, a in m.artifacts.items()],
                            **({"raw": raw} if raw else {})})
        return repeats

    def _confirm(self, rig: Rig) -> None:
        best = self.state.best
        if best is None:
            return
        wanted, faults = self.recipe.confirm.repeats, 0
        measurements: list[Measurement] = []
        reasons = []
        while len(measurements) < wanted:
            try:
                self._measure(rig, best["params"], measurements, _CONFIRM_STREAMS, (len(measurements), faults),
                              trial=best["trial"], attempt=0, repeats=1)
            except RobotFault as fault:
                rig.safe_state()
                self.append("event", durable=False, event="fault", trial=best["trial"], reason=str(fault))
                reasons.append(str(fault))
                faults += 1
                if faults > self.recipe.measure.max_retry:
                    break
        scores = [m.score for m in measurements]
        self.append("confirm", source_trial=best["trial"], params=best["params"], repeats=self._repeats(measurements),
                    mean=statistics.fmean(scores) if scores else None,
                    std=statistics.stdev(scores) if len(scores) > 1 else (0.0 if scores else None),
                    n=len(scores), failures=reasons)


def _remove_unused(folders: list[Path]) -> None:
    """Remove the folders a run made for its lock, innermost first, where nothing else was put."""
    for folder in folders:
        lock_file = folder / LOCK_NAME
        if lock_file.is_file() and not any(p.name != LOCK_NAME for p in folder.iterdir()):
            lock_file.unlink()
        try:
            folder.rmdir()
        except OSError:
            return  # not empty: another process's, or it holds what this one did not make


def _since(start: float) -> float:
    return round(time.perf_counter() - start, 6)


def _plain(value: Any) -> Any:
    """JSON-native copy of what a component produced (numpy scalars become Python numbers)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return None  # strict JSON has no NaN; a lost reading is logged as null
    return value

