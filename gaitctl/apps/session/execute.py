"""Running a session: wait for the window, hold the rig, run the queue, write the summary."""

from __future__ import annotations

import datetime as dt
import os
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, TextIO

from gaitctl.core.errors import (
    EXIT_BUSY,
    EXIT_FAILURE,
    EXIT_INTERRUPTED,
    EXIT_OK,
    Aborted,
    BusyError,
    GaitctlError,
    InputError,
    RunStateError,
)
from gaitctl.runs.progress import PlainObserver
from gaitctl.runs.riglock import rig_lock
from gaitctl.runs.runner import RunResult, run, run_prerequisites
from gaitctl.runs.signals import SignalGuard
from gaitctl.runs.state import RunState

from ..notify import Notifier, NotifyingObserver
from . import summary
from .model import Session
from .plan import Job, jobs, window_bounds

_SIGNAL_ENDINGS = ("interrupted", "aborted")


class _Tee:
    """Plain lines to the session's log file and, unless quiet, to standard output."""

    def __init__(self, log: TextIO, echo: TextIO | None):
        self.streams = [log] + ([echo] if echo else [])

    def write(self, text: str) -> None:
        for stream in self.streams:
            stream.write(text)

    def flush(self) -> None:
        for stream in self.streams:
            stream.flush()


@dataclass(frozen=True)
class SessionResult:
    folder: Path
    outcomes: list[dict[str, Any]]
    exit_code: int


def run_session(session: Session, *, quiet: bool = False, force: bool = False,
                now: Callable[[], dt.datetime] = dt.datetime.now,
                sleep: Callable[[float], None] = time.sleep) -> SessionResult:
    """Wait for the window without the rig, then hold the rig for the whole queue. Whatever ends
    the night (the queue, the window, a busy rig, Ctrl-C or SIGTERM) the summary is written.
    `force` resumes runs begun with other inputs (logged), as `gaitctl run --force` does."""
    spec = session.spec
    started = now()
    folder = Path(spec.results) / started.date().isoformat() / spec.name
    summary.write_start(folder, {"name": spec.name, "rig": spec.rig, "started": started.isoformat(timespec="seconds"),
                                 "pid": os.getpid(), "host": socket.gethostname()})
    busy: BusyError | None = None
    with open(folder / "session.log", "a") as log_file:
        out = _Tee(log_file, None if quiet else sys.stdout)

        def say(line: str) -> None:
            out.write(f"{now():%Y-%m-%d %H:%M:%S} {line}\n")
            out.flush()

        notifier = Notifier(spec.notify, say) if spec.notify is not None else None

        try:
            with SignalGuard() as guard:
                opening, closing = window_bounds(spec.window, now())
                if opening is not None:
                    # the rig stays free for others until the window opens
                    say(f"waiting until {opening:%Y-%m-%d %H:%M} for the window to open")
                    with guard.waiting():  # nothing is in progress, so the first Ctrl-C ends the wait
                        sleep(max(0.0, (opening - now()).total_seconds()))
                # the rig's wait, too, ends on the first Ctrl-C (lockwait.acquire)
                with rig_lock(spec.rig, wait=spec.rig_wait or 0.0, holder=f"session {spec.name}"):
                    say(f"session {spec.name} holds rig {spec.rig}")
                    # counted from now on this process's clock, whatever clock `now` reads
                    deadline = time.time() + (closing - now()).total_seconds() if closing else None
                    outcomes, code = _run_queue(session, out, say, deadline, guard, force, notifier)
        except Aborted as exc:
            say(f"the session was {_ending(exc)} before its queue started")
            outcomes, code = _not_started(session, f"the session was {_ending(exc)}"), exc.exit_code
        except BusyError as exc:
            say(str(exc))
            busy, outcomes, code = exc, _not_started(session, f"the rig was busy: {exc}"), EXIT_BUSY
        record = {"name": spec.name, "rig": spec.rig, "session_file": session.source, "started": started.isoformat(timespec="seconds"),
                  "ended": now().isoformat(timespec="seconds"), "window": _window_text(spec.window),
                  "exit_code": code}
        attention = summary.needs_attention(outcomes, code)
        written = summary.write(folder, record, outcomes)
        verdict = "needs attention" if attention else "nothing needs attention"
        say(f"summary in {folder}; {verdict}")
        if notifier is not None:
            notifier.send("summary", f"gaitctl: session {spec.name}: {verdict}", written[1].read_text())
    if busy is not None:
        raise busy  # exit 75 with the holder's name, after the summary says the night was lost
    return SessionResult(folder, outcomes, code)


def _ending(exc: Aborted) -> str:
    return "interrupted" if exc.exit_code == EXIT_INTERRUPTED else "terminated"


def _not_started(session: Session, reason: str) -> list[dict[str, Any]]:
    return [_outcome(job, "complete", "already complete") if job.status() == "complete"
            else _outcome(job, "not started", reason) for job in jobs(session)]


def _run_queue(session: Session, out: _Tee, say: Callable[[str], None], deadline: float | None,
               guard: SignalGuard, force: bool, notifier: Notifier | None):
    outcomes: list[dict[str, Any]] = []
    stop_reason, code = None, EXIT_OK
    queue = jobs(session)
    try:
        for number, job in enumerate(queue, start=1):
            try:
                status = job.status()
            except Aborted:
                raise
            except GaitctlError as exc:  # a log another process is beginning, or a damaged one: this run's
                outcomes.append(_outcome(job, "failed", f"its log cannot be read: {exc}"))
                continue
            if status == "complete":
                outcomes.append(_outcome(job, "complete", "already complete"))
                continue
            if stop_reason is None and guard.stop_requested:  # Ctrl-C between two runs
                stop_reason, code = "the session was interrupted", EXIT_INTERRUPTED
            if stop_reason is None and deadline is not None and time.time() >= deadline:
                stop_reason = "the time window had closed"
            if stop_reason:
                outcomes.append(_outcome(job, "not started", stop_reason))
                continue
            say(f"run {number}/{len(queue)}: {job.label()} -> {job.run_dir} ({_starting(status, force)})")
            outcome = _attempts(session, job, out, say, deadline, force, notifier)
            outcomes.append(outcome)
            if outcome["outcome"] in _SIGNAL_ENDINGS:
                stop_reason, code = f"the session was {outcome['outcome']}", outcome["exit_code"]
            elif outcome["outcome"] == "stopped":
                stop_reason = "the time window closed"
            elif outcome["outcome"] == "failed" and session.spec.failure.on_failure == "stop":
                stop_reason = "an earlier run failed and the failure policy is stop"
    except Aborted as exc:  # a signal between two runs: what has not run is left for the next night
        stop_reason, code = f"the session was {_ending(exc)}", exc.exit_code
        done = {o["run_dir"] for o in outcomes}
        outcomes += [_outcome(job, "not started", stop_reason) for job in queue if str(job.run_dir) not in done]
    if code == EXIT_OK and summary.needs_attention(outcomes, code):
        code = EXIT_FAILURE
    return outcomes, code


def _starting(status: str, force: bool) -> str:
    if status == "changed":
        return "changed since it began: " + ("resuming under --force" if force else "refused without --force")
    return "resuming" if status == "unfinished" else "new"


def _attempts(session: Session, job: Job, out: _Tee, say: Callable[[str], None], deadline: float | None,
              force: bool, notifier: Notifier | None) -> dict[str, Any]:
    def observer():
        plain = PlainObserver(out)
        return plain if notifier is None else NotifyingObserver(plain, notifier, f"session {session.spec.name}: "
                                                                                f"{job.label()}")

    errors: list[str] = []
    for attempt in range(session.spec.failure.max_retries + 1):
        try:
            run_prerequisites(job.experiment, observer, announce=say)
            result = run(job.experiment, job.run_dir, resume=True, force=force, observer=observer(),
                         deadline=deadline, holder=f"session {session.spec.name}")
            return _outcome(job, result.status, result.reason, result, errors)
        except Aborted:
            raise  # the session is ending: no retry
        except (BusyError, RunStateError, InputError) as exc:
            errors.append(str(exc))
            break  # another process has the run, its log refuses this resume, or its input (a run it
            # reads) is wrong: retrying would not help
        except Exception as exc:  # noqa: BLE001 - one failing run must not stop the queue
            errors.append(f"attempt {attempt + 1}: {type(exc).__name__}: {exc}")
            say(f"{job.label()} failed: {exc}")
            if not isinstance(exc, GaitctlError) and attempt == session.spec.failure.max_retries:
                say("(an unexpected error; run it alone with gaitctl --debug run ... for the traceback)")
    return _outcome(job, "failed", errors[-1], None, errors)


def _outcome(job: Job, outcome: str, reason: str, result: RunResult | None = None,
             errors: list[str] | None = None) -> dict[str, Any]:
    try:
        state = job.state()
    except GaitctlError:  # a log that cannot be read: the outcome says why, with nothing of the run's
        state = RunState()
    best = state.best
    return {"job": job.label(), "recipe": job.recipe, "seed": job.seed, "repeat": job.repeat,
            "run_dir": str(job.run_dir), "outcome": outcome, "reason": reason,
            "trials": len(state.final), "budget": job.experiment.recipe.budget.trials,
            "best": {"trial": best["trial"], "params": best["params"], "score": best["score"]} if best else None,
            "errors": errors or [], "exit_code": result.exit_code if result else EXIT_FAILURE}


def _window_text(window) -> str:
    if not window.start and not window.stop:
        return "none"
    start = f"{window.start:%H:%M}" if window.start else "any time"
    return f"{start} to {f'{window.stop:%H:%M}' if window.stop else 'open end'}"
