"""How a run shows itself: a live rich display on a terminal, one plain line per trial
otherwise (cron, log files), nothing with --quiet."""

from __future__ import annotations

import sys
import threading
from collections.abc import Iterable, Sized
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator, TextIO, TypeVar

from gaitctl.core.errors import GaitctlError
from gaitctl.core.paramtext import format_param, format_params
from gaitctl.core.recipe import Experiment
from gaitctl.core.robot import Robot
from gaitctl.core.space import ParameterSpace

from .online import is_online, recent_text
from .runner import Progress, RunObserver
from .state import RunState

T = TypeVar("T")
#: A wait is said in a plain line only once it has lasted this long (s): a cron log gets no line
#: for a step that happened to be quick. On a terminal a spinner shows at once and then goes.
PLAIN_AFTER_S = 2.0


_spinning: list = []  # the rich status on show: a wait within another says itself on its line


@contextmanager
def status(what: str, stream: TextIO | None = None) -> Iterator[None]:
    """A wait, said while it lasts on `stream` (standard error): a rich spinner on a terminal,
    else the plain line "WHAT ..." once it has lasted PLAIN_AFTER_S."""
    stream = stream or sys.stderr
    if not _terminal(stream):
        with _plain_line(f"{what} ...", stream):
            yield
    elif _spinning:  # rich shows one live display at a time
        outer = _spinning[-1]
        before = outer.status
        outer.update(what)
        try:
            yield
        finally:
            outer.update(before)
    else:
        from rich.console import Console

        with Console(file=stream).status(what) as spinner:
            _spinning.append(spinner)
            try:
                yield
            finally:
                _spinning.pop()


def counted(items: Iterable[T], what: str, stream: TextIO | None = None) -> Iterator[T]:
    """`items`, with a bar of how many are done on a terminal (else `status`'s plain line)."""
    stream = stream or sys.stderr
    total = len(items) if isinstance(items, Sized) else None
    if total == 0:
        return
    if _terminal(stream) and _spinning:
        with status(f"{what} ({total})" if total is not None else what, stream):
            yield from items
    elif _terminal(stream):
        from rich.console import Console
        from rich.progress import track

        yield from track(items, description=what, total=total, console=Console(file=stream), transient=True)
    else:
        with _plain_line(f"{what} ({total}) ..." if total is not None else f"{what} ...", stream):
            yield from items


@contextmanager
def _plain_line(line: str, stream: TextIO) -> Iterator[None]:
    def say() -> None:
        try:
            stream.write(line + "\n")
            stream.flush()
        except (OSError, ValueError):  # the stream is gone (an abandoned iteration outlived it): nothing to say
            pass

    if PLAIN_AFTER_S <= 0:
        say()
        yield
        return
    timer = threading.Timer(PLAIN_AFTER_S, say)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


def _terminal(stream: TextIO) -> bool:
    return bool(getattr(stream, "isatty", None)) and stream.isatty()


def _units(space: ParameterSpace | None) -> dict[str, str]:
    return space.units() if space is not None else {}


def standing(progress: Progress, online: bool) -> str:
    """Where the run stands, for the trial lines and the live line: the best trial so far, or
    for an online learner the mean score of its last trials (online.py says why)."""
    if online:
        return recent_text(progress.recent)
    best = progress.best
    return f"best {best['score']:.4g} (trial {best['trial']})" if best else ""


def describe(record: dict[str, Any], progress: Progress, space: ParameterSpace | None,
             online: bool = False, robot: type[Robot] = Robot) -> str | None:
    """One line for a record, or None for records not worth a line."""
    kind = record["type"]
    if kind == "trial":
        score = f"score {record['score']:.4g}" if record.get("score") is not None else record.get("reason", "")
        now = standing(progress, online)
        did = "; ".join(filter(None, (robot.summary(r.get("observations", {})) for r in record.get("repeats", []))))
        return (f"trial {record['trial']} [{progress.finished}/{progress.budget}] {record['status']}: {score}"
                f"{' | ' + now if now else ''}{' | ' + did if did else ''} | "
                f"{format_params(record['params'], _units(space))}")
    if kind == "event":
        return _event(record, robot.units)
    if kind == "learnt":
        notes = ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in record.items()
                          if k not in ("seq", "t", "type", "trial", "artifacts"))
        return f"trial {record['trial']} learnt" + (f": {notes}" if notes else "")
    if kind == "confirm":
        if not record["n"]:
            return "confirmation failed: " + "; ".join(record["failures"])
        return (f"confirmation of trial {record['source_trial']}: {record['mean']:.4g} +/- {record['std']:.2g} "
                f"over {record['n']} repeats")
    if kind == "end":
        return f"end {record['status']}: {record['reason']}{_result(record, progress, space, online)}"
    return None


def _event(record: dict[str, Any], units: dict[str, str]) -> str:
    """`event NAME [before|after|in] trial N: field=value unit, ...`: a robot's numbers with the
    units it declares; mappings and lists (a `force` event's recipe) as they are."""
    trial, attempt = record.get("trial"), record.get("attempt", 1)
    where = f" {record.get('when', 'in')} trial {trial}" if trial is not None else ""
    where += f" (attempt {attempt})" if attempt > 1 else ""
    details = ", ".join(f"{k}={v}" if isinstance(v, (dict, list)) else format_param(k, v, units.get(k, ""))
                        for k, v in record.items()
                        if k not in ("seq", "t", "type", "event", "recipe", "trial", "attempt", "when"))
    return f"event {record['event']}{where}" + (f": {details}" if details else "")


def _result(end: dict[str, Any], progress: Progress, space: ParameterSpace | None, online: bool) -> str:
    if online:
        now, final = recent_text(progress.recent), end.get("final")
        return (f"; {now}" if now else "") + (f"; final {format_params(final, _units(space))}" if final else "")
    best = end.get("best")
    return f"; best {best['score']:.4g} at trial {best['trial']} ({format_params(best['params'], _units(space))})" \
        if best else ""


def eta_seconds(elapsed: float, finished: int, budget: int, wall_clock: float | None = None) -> float | None:
    """Seconds until the budget is spent, at the pace of the trials so far (None before the
    first one); a wall-clock budget that ends sooner bounds it."""
    if finished <= 0:
        return None
    left = max(0, budget - finished) * elapsed / finished
    return min(left, max(0.0, wall_clock - elapsed)) if wall_clock else left


def format_duration(seconds: float) -> str:
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    return f"{hours}:{rest // 60:02d}:{rest % 60:02d}"


class QuietObserver(RunObserver):
    """Nothing but warnings, on standard error (or on the stream given, such as a session's log)."""

    def __init__(self, stream: TextIO | None = None):
        self.warnings = stream or sys.stderr

    def warn(self, message: str) -> None:
        self.warnings.write(f"warning: {message}\n")
        self.warnings.flush()


class PlainObserver(QuietObserver):
    """One line per trial, no ANSI codes: for cron, pipes and log files. An event that comes
    `after` its trial's motion (a walker's reset) is logged before the trial's record, which
    closes the attempt, but shown after its line, where it happened."""

    def __init__(self, stream: TextIO | None = None):
        super().__init__(stream)
        self.stream = stream or sys.stdout
        self.space: ParameterSpace | None = None
        self.robot: type[Robot] = Robot
        self.online = False
        self.ended = False  # an end line was shown: the command need not say it again
        self.held: list[str] = []  # lines of events shown after the trial line to come

    def started(self, run_dir: Path, experiment: Experiment, state: RunState) -> None:
        self.space = experiment.space
        self.robot = experiment.robot.cls
        self.online = is_online(experiment.optimiser.kind)
        verb = "resuming" if state.final or state.attempts else "starting"
        self._write(f"{verb} {experiment.recipe.name} in {run_dir} "
                    f"({len(state.final)}/{experiment.recipe.budget.trials} trials done)")

    def record(self, record: dict[str, Any], progress: Progress) -> None:
        line = describe(record, progress, self.space, self.online, self.robot)
        kind, shown = record["type"], bool(line) and self.shows(record)
        if kind == "event" and record.get("when") == "after":
            self.held += [line] if shown else []
            return
        if kind == "end":
            self._release()
        if shown:
            self._write(line)
        if kind == "trial":
            self._release()
        self.ended = self.ended or kind == "end"

    def _release(self) -> None:
        for line in self.held:
            self._write(line)
        self.held = []

    def shows(self, record: dict[str, Any]) -> bool:
        return True

    def stop_requested(self) -> None:
        self._write("stopping after the current trial; Ctrl-C again aborts it")

    def working(self, what: str):
        return status(what, self.warnings)

    def _write(self, line: str) -> None:
        self.stream.write(line + "\n")
        self.stream.flush()


class RichObserver(PlainObserver):
    """On a terminal: one live line per run (trials done, ETA, where it stands) in place of the
    trial lines; what needs reading (faults, interventions, confirmation, the end) stays."""

    NOTABLE_EVENTS = frozenset({"fault", "recovered", "force", "intervention", "pause"})

    def __init__(self, console=None) -> None:
        super().__init__()
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn
        from rich.progress import Progress as Bar

        self.console = console or Console()
        self.bar = Bar(TextColumn("{task.description}"), BarColumn(bar_width=20), MofNCompleteColumn(),
                       TextColumn("{task.fields[eta]}"), TextColumn("{task.fields[best]}"), console=self.console,
                       transient=True)
        self.task = None
        self.wall_clock: float | None = None

    def started(self, run_dir: Path, experiment: Experiment, state: RunState) -> None:
        super().started(run_dir, experiment, state)
        self.wall_clock = experiment.recipe.budget.wall_clock
        self.bar.start()
        self.task = self.bar.add_task(experiment.recipe.name, total=experiment.recipe.budget.trials,
                                      completed=len(state.final), best="", eta="ETA -:--:--")

    def shows(self, record: dict[str, Any]) -> bool:
        kind = record["type"]
        return kind in ("confirm", "end") or (kind == "event" and record["event"] in self.NOTABLE_EVENTS)

    def record(self, record: dict[str, Any], progress: Progress) -> None:
        if self.task is not None:
            eta = eta_seconds(progress.elapsed, progress.finished, progress.budget, self.wall_clock)
            self.bar.update(self.task, completed=progress.finished,
                            eta=f"ETA {format_duration(eta)}" if eta is not None else "ETA -:--:--",
                            best=standing(progress, self.online))
            self.bar.refresh()
        if record["type"] == "end":
            self.bar.stop()
        super().record(record, progress)

    def log_failed(self, error: GaitctlError) -> None:
        self.bar.stop()

    @contextmanager
    def interrupted_display(self) -> Iterator[None]:
        self.bar.stop()
        try:
            yield
        finally:
            self.bar.start()

    def _write(self, line: str) -> None:
        self.console.print(line, markup=False, highlight=False)


def observer_for(quiet: bool) -> RunObserver:
    if quiet:
        return QuietObserver()
    return RichObserver() if sys.stdout.isatty() else PlainObserver()
