"""One exception root, grouped by area. Only the CLI turns these into exit codes."""

from __future__ import annotations

from dataclasses import dataclass

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2
EXIT_BUSY = 75  # EX_TEMPFAIL: somebody else holds the run or the rig; try again later
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143


class GaitctlError(Exception):
    """Root of every error gaitctl raises on purpose."""

    exit_code = EXIT_FAILURE


@dataclass(frozen=True)
class Problem:
    """One thing wrong with one input, located as precisely as the input allows."""

    file: str | None
    message: str
    field: str = ""
    line: int | None = None
    column: int | None = None

    def __str__(self) -> str:
        if self.file is None and self.line is None:  # the message names what it is about
            return f"{self.field}: {self.message}" if self.field else self.message
        where = self.file or "<input>"
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        field = f" {self.field}:" if self.field else ""
        return f"{where}:{field} {self.message}"


class InputError(GaitctlError, ValueError):
    """The user's input (recipe, table, command-line value) is wrong; nothing was run."""

    exit_code = EXIT_BAD_INPUT

    def __init__(self, problems: list[Problem] | Problem | str):
        if isinstance(problems, str):
            problems = [Problem(None, problems)]
        elif isinstance(problems, Problem):
            problems = [problems]
        self.problems = list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))


class BusyError(GaitctlError):
    """A lock (run directory or rig) is held by another process."""

    exit_code = EXIT_BUSY


class RunStateError(GaitctlError):
    """The run directory cannot be continued as asked (complete, foreign, damaged)."""

    exit_code = EXIT_BAD_INPUT


class DamagedLog(RunStateError):
    """A run's log is damaged where valid records follow: cutting it would lose them, so
    nothing is cut or written until `gaitctl repair` is asked to keep every valid record."""

    def __init__(self, run_dir, damage):  # noqa: ANN001 - a Path and a runlog.Damage
        self.run_dir, self.damage = run_dir, damage
        super().__init__(
            f"{run_dir}/log.jsonl is {damage}.\n"
            "  This is not a torn tail, so nothing was cut, written or run.\n"
            f"  See what a repair would keep:  gaitctl repair {run_dir} --dry-run\n"
            f"  Keep every valid record (the damaged lines go to quarantine/), then resume:  gaitctl repair {run_dir}")


class OptimiserError(GaitctlError):
    """An optimiser misbehaved, for example proposed parameters outside the space."""


class RobotFault(GaitctlError):
    """A trial could not be measured (link fault, robot fell, tracker lost it); retryable."""


class RobotLost(RobotFault):
    """The tracker lost the robot (out of view) or the robot failed a health check: a person
    must put it back before another measurement means anything."""


class InterventionRequired(GaitctlError):
    """The rig needs a person; the run is parked safely and marked paused."""


class Aborted(GaitctlError):
    """A trial was aborted by a signal (second Ctrl-C or SIGTERM)."""

    def __init__(self, signal_name: str, exit_code: int):
        super().__init__(f"aborted by {signal_name}")
        self.signal_name = signal_name
        self.exit_code = exit_code
