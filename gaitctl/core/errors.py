"""One exception root, grouped by area. Only the CLI turns these into exit codes."""

from __future__ import annotations

import errno
from dataclasses import dataclass
from pathlib import Path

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

    def __init__(self, run_dir, damage):  # noqa: ANN001 - a Path and a runs.log.Damage
        self.run_dir, self.damage = run_dir, damage
        super().__init__(f"{run_dir}/log.jsonl is {damage}.\n"
                         + (header_advice(run_dir) if damage.record == 0 else
                            _REPAIR_ADVICE.format(run_dir=run_dir)))


_REPAIR_ADVICE = ("  This is not a torn tail, so nothing was cut, written or run.\n"
                  "  See what a repair would keep:  gaitctl repair {run_dir} --dry-run\n"
                  "  Keep every valid record (the damaged lines go to quarantine/), then resume:  "
                  "gaitctl repair {run_dir}")
def header_advice(run_dir) -> str:
    """What to do about a damaged header, which `gaitctl repair` cannot mend: it holds the recipe
    and its hash, which no other record repeats. A copy in quarantine/ is named only when an
    earlier repair left one there."""
    from pathlib import Path

    kept = Path(run_dir) / "quarantine"
    copy = f" (or from a copy in {kept}/ whose header is intact)" if kept.is_dir() and any(kept.iterdir()) else ""
    return ("  The header holds the run's recipe and its hash, which no other record repeats, so nothing was "
            "changed and `gaitctl repair` cannot mend it.\n"
            f"  Restore the log's first line from a backup of the run{copy},\n"
            "  or start a new run in another directory:  gaitctl run RECIPE --output NEW_DIR")


class NewerFormat(RunStateError):
    """A log written in a format newer than this code reads: nothing in it is read or written."""

    def __init__(self, path, found, known: int):  # noqa: ANN001 - the log's path and its header's `format`
        super().__init__(f"{path}: log format {found!r}, made by a newer gaitctl (this one reads format {known}): "
                         "upgrade to read it; nothing was read or written")


def os_error_words(error: OSError) -> str:
    """What the OS said, in words: a full disk is named as such."""
    said = error.strerror or str(error)
    if error.errno in (errno.ENOSPC, errno.EDQUOT):
        return f"the disk is full ({said})"
    return f"the OS refused it ({said})"


def first_step(error: OSError) -> str:
    """What to do before going on, after the OS refused a write."""
    return "Free some space" if error.errno in (errno.ENOSPC, errno.EDQUOT) else "Fix the cause"


class StorageError(GaitctlError):
    """The OS refused a write a run needs (a full disk, an I/O error); what the run had
    acknowledged is kept, and the message says how to go on once the cause is fixed."""

    def __init__(self, message: str, error: OSError | None = None):
        super().__init__(message)
        self.os_error = error


class LogWriteFailed(StorageError):
    """Appending a record to a run's log failed. The log was cut back to where it was before
    the record (so no torn or half-written line stays behind, nor anything buffered to be
    written later) and the process that saw the failure appends nothing more to it."""

    def __init__(self, path: Path, error: OSError, *, record: dict, cut_back: bool = True,
                 recipe_path: str | None = None):
        self.path, self.record, self.cut_back = path, record, cut_back
        run_dir = path.parent
        lines = [f"could not write to {path}: {os_error_words(error)}."]
        if record.get("seq") == 0:  # the header: the run had not begun
            lines.append("  The run had not begun: nothing was run, so nothing was lost.")
            again = f"gaitctl run {recipe_path or 'RECIPE'} --output {run_dir}"
            lines.append(f"  {first_step(error)}, then start it again with:  {again}")
        else:
            if cut_back:
                lines.append("  The unfinished record was taken back out of the log: every acknowledged trial is kept "
                             "and nothing was lost;")
            else:
                lines.append("  The unfinished record could not be taken back out; it is a torn tail, which the resume "
                             "cuts off into quarantine/. Every acknowledged trial is kept and nothing was lost;")
            lines.append("  the trial that was under way is run again when the run is resumed.")
            lines.append(f"  {first_step(error)}, then resume with:  gaitctl resume {run_dir}")
        super().__init__("\n".join(lines), error)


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
