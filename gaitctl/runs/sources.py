"""Earlier runs a recipe reads (a prior, a starting policy, an ensemble to reuse): how a recipe
names one (`RunRef`: a run directory, or {run, recipe} to produce it first when it is missing)
and how it is read."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Union

from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.errors import DamagedLog, InputError

from .state import RunState, read_state


class RunSource(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    run: str = Field(description="run directory")
    recipe: str | None = Field(None, description="recipe that produces the run when it is missing")


RunRef = Union[str, RunSource]


@dataclass(frozen=True)
class SourceRun:
    path: str
    log_sha256: str
    state: RunState

    @property
    def header(self) -> dict[str, Any]:
        return self.state.header

    @property
    def recipe(self) -> dict[str, Any]:
        return self.state.recipe

    @property
    def completed(self) -> list[dict[str, Any]]:
        return self.state.completed


def read_run(path: str | Path) -> SourceRun:
    """A finished or unfinished run read without locking it; InputError if it is not a run,
    DamagedLog if its header is damaged."""
    read = read_state(path, required=True)
    return SourceRun(str(path), read.contents.sha256, read.state)


def run_path(ref: RunRef) -> str:
    return ref if isinstance(ref, str) else ref.run


def unreadable_source(ref: RunRef) -> str | None:
    """Why the run `ref` names cannot be read now, or None; a run whose recipe is named is
    made before this one starts (a prerequisite), and checked when it is read."""
    if isinstance(ref, RunSource) and ref.recipe is not None:
        return None
    try:
        read_run(run_path(ref))
    except InputError as exc:
        return (f"{exc.problems[0].message} at {run_path(ref)!r}; produce that run first, "
                "or name the recipe that does as {run: ..., recipe: ...}")
    except DamagedLog as exc:
        return str(exc)  # the run is there: its own advice, not "produce it"
    return None
