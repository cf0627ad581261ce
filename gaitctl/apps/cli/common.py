"""What every command shares: errors turned into messages and exit codes, common options,
and running an experiment with the progress display."""

from __future__ import annotations

import functools
import math
import traceback
from pathlib import Path
from typing import Annotated, Callable, Optional

import typer

from gaitctl.core.errors import EXIT_FAILURE, GaitctlError, InputError, Problem
from gaitctl.core.validation import folder_problem

state = {"debug": False}
_MAX_PROBLEMS = 20


def _fail(message: str, code: int) -> typer.Exit:
    typer.echo(message, err=True)
    return typer.Exit(code)


def errors_to_exit_codes(command: Callable) -> Callable:
    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except GaitctlError as exc:
            if state["debug"]:
                traceback.print_exc()
            raise _fail(_describe(exc), exc.exit_code) from None
        except (typer.Exit, typer.Abort, KeyboardInterrupt):
            raise
        except Exception as exc:  # noqa: BLE001 - the one place unexpected errors become messages
            if state["debug"]:
                traceback.print_exc()
                raise _fail(f"internal error: {type(exc).__name__}: {exc}", EXIT_FAILURE) from None
            raise _fail(f"internal error: {type(exc).__name__}: {exc}\n(run with --debug for the traceback)",
                        EXIT_FAILURE) from None
    return wrapper


def _describe(exc: GaitctlError) -> str:
    if isinstance(exc, InputError):
        lines = [f"error: {p}" for p in exc.problems[:_MAX_PROBLEMS]]
        if len(exc.problems) > _MAX_PROBLEMS:
            lines.append(f"... and {len(exc.problems) - _MAX_PROBLEMS} more problems")
        return "\n".join(lines)
    notes = "".join(f"\n  {note}" for note in getattr(exc, "__notes__", []))
    return f"error: {exc}{notes}"


def folder_option(path: Path | None, option: str) -> None:
    """Refuse an output folder option (`--output`, `--out`) that names a file, or a folder under
    one, before anything is run or written."""
    problem = folder_problem(path) if path is not None else None
    if problem:
        raise InputError(Problem(option, f"{problem}: name a folder (it is made if missing)"))


def seconds_option(value: float, option: str) -> None:
    """Refuse a time in seconds (`--rig-wait`) that is negative or not a number."""
    if not (math.isfinite(value) and value >= 0):
        raise InputError(Problem(option, f"{value:g} is not a time in seconds: give 0 or more"))


def version_callback(value: bool) -> None:
    if value:
        from gaitctl import __version__
        typer.echo(f"gaitctl {__version__}")
        raise typer.Exit()


Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")]
At = Annotated[Optional[str], typer.Option("--at", metavar="N,N...", help="Compare after the first N evaluations "
                                                                          "of each run whose budget reaches N (e.g. "
                                                                          "20,50), instead of at each run's budget.")]


def evaluations_at(text: str | None) -> list[int]:
    """The --at option as evaluation counts."""
    if text is None:
        return []
    try:
        values = [int(part) for part in text.split(",")]
    except ValueError:
        values = []
    if not values or any(v < 1 for v in values):
        raise InputError(f"--at {text!r}: give evaluation counts of at least 1, separated by commas, e.g. 20,50")
    return sorted(set(values))


Force = Annotated[bool, typer.Option("--force", help="Resume a run begun with other inputs (a changed recipe, "
                                                    "simulator or prior run); logged.")]


def say_warnings(*experiments) -> None:
    """Recipes' warnings (valid, seldom meant), on standard error, before anything runs: each
    once, however many runs (a campaign's seeds, a session's queue) share it."""
    said: set[str] = set()
    for problem in (p for experiment in experiments for p in experiment.warnings):
        if str(problem) not in said:
            said.add(str(problem))
            typer.echo(f"warning: {problem}", err=True)


RESUMABLE = ("paused", "interrupted", "aborted", "stopped")


def run_experiment(experiment, run_dir: Path, *, resume: bool, force: bool, quiet: bool, rig_wait: float = 0.0,
                   lock=None) -> None:  # noqa: ANN001 - the run directory's RunLock, when already held
    from gaitctl.runs.operator import operator_for_terminal
    from gaitctl.runs.progress import observer_for
    from gaitctl.runs.runner import run

    observer = observer_for(quiet)
    try:
        result = run(experiment, run_dir, resume=resume, force=force, observer=observer, rig_wait=rig_wait,
                     operator=operator_for_terminal(), lock=lock)
    finally:
        if lock is not None:  # released by the run, unless the rig was busy before it began
            lock.release()
    said = getattr(observer, "ended", False)  # the observer showed the end line
    if result.status in RESUMABLE:  # said even with --quiet, on stderr: the run is not finished
        typer.echo(f"{result.status}: {result.reason}\nresume with: gaitctl resume {run_dir}", err=True)
    elif not quiet:
        typer.echo(("" if said else f"{result.status}: {result.reason}\n") + f"report with: gaitctl report {run_dir}")
    raise typer.Exit(result.exit_code)
