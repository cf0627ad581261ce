"""How a run shows itself: a live rich display on a terminal, one plain line per trial
otherwise (cron, log files), nothing with --quiet."""

from __future__ import annotations

import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator, TextIO

from .recipe import Experiment
from .runner import Progress, RunObserver
from .runstate import RunState
from .space import ParameterSpace


def format_params(params: dict[str, Any], space: ParameterSpace | None = None) -> str:
    def one(name: str, value: Any) -> str:
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        unit = space.unit(name) if space is not None and name in space.dimensions else ""
        return f"{name}={shown}{' ' + unit if unit else ''}"
    return ", ".join(one(n, v) for n, v in params.items())


def describe(record: dict[str, Any], progress: Progress, space: ParameterSpace | None) -> str | None:
    """One line for a record, or None for records not worth a line."""
    kind = record["type"]
    if kind == "trial":
        score = f"score {record['score']:.4g}" if record.get("score") is not None else record.get("reason", "")
        best = progress.best
        best_text = f" | best {best['score']:.4g} (trial {best['trial']})" if best else ""
        return (f"trial {record['trial']} [{progress.finished}/{progress.budget}] {record['status']}: {score}"
                f"{best_text} | {format_params(record['params'], space)}")
    if kind == "event":
        details = ", ".join(f"{k}={v}" for k, v in record.items() if k not in ("seq", "t", "type", "event", "recipe"))
        return f"event {record['event']}" + (f": {details}" if details else "")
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
        best = record.get("best")
        best_text = f"; best {best['score']:.4g} at trial {best['trial']} ({format_params(best['params'], space)})" if best else ""
        return f"end {record['status']}: {record['reason']}{best_text}"
    return None


class QuietObserver(RunObserver):
    """Nothing but warnings, on standard error (or on the stream given, such as a session's log)."""

    def __init__(self, stream: TextIO | None = None):
        self.warnings = stream or sys.stderr

    def warn(self, message: str) -> None:
        self.warnings.write(f"warning: {message}\n")
        self.warnings.flush()


class PlainObserver(QuietObserver):
    """One line per trial, no ANSI codes: for cron, pipes and log files."""

    def __init__(self, stream: TextIO | None = None):
        super().__init__(stream)
        self.stream = stream or sys.stdout
        self.space: ParameterSpace | None = None

    def started(self, run_dir: Path, experiment: Experiment, state: RunState) -> None:
        self.space = experiment.space
        verb = "resuming" if state.final or state.attempts else "starting"
        self._write(f"{verb} {experiment.recipe.name} in {run_dir} "
                    f"({len(state.final)}/{experiment.recipe.budget.trials} trials done)")

    def record(self, record: dict[str, Any], progress: Progress) -> None:
        line = describe(record, progress, self.space)
        if line:
            self._write(line)

    def stop_requested(self) -> None:
        self._write("stopping after the current trial; Ctrl-C again aborts it")

    def _write(self, line: str) -> None:
        self.stream.write(line + "\n")
        self.stream.flush()


class RichObserver(PlainObserver):
    """A progress bar with trials done, ETA and the best score, above the plain lines."""

    def __init__(self) -> None:
        super().__init__()
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress as Bar, TextColumn, TimeRemainingColumn

        self.console = Console()
        self.bar = Bar(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                       TimeRemainingColumn(), TextColumn("{task.fields[best]}"), console=self.console,
                       transient=True)
        self.task = None

    def started(self, run_dir: Path, experiment: Experiment, state: RunState) -> None:
        super().started(run_dir, experiment, state)
        self.bar.start()
        self.task = self.bar.add_task(experiment.recipe.name, total=experiment.recipe.budget.trials,
                                      completed=len(state.final), best="")

    def record(self, record: dict[str, Any], progress: Progress) -> None:
        if self.task is not None:
            best = (f"best {progress.best['score']:.4g} at {format_params(progress.best['params'], self.space)}"
                    if progress.best else "")
            self.bar.update(self.task, completed=progress.finished, best=best)
        super().record(record, progress)
        if record["type"] == "end":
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
