"""Session files: rig, queue, time window and failure policy, validated like recipes."""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, model_validator

from gaitctl.core.errors import InputError, Problem
from gaitctl.core.profiles import load_profile
from gaitctl.core.recipe import Experiment, Seconds, load_recipe, run_dir_for
from gaitctl.core.validation import folder_problem, load_model

from ..notify import NotifySpec, notify_problems


def _clock_time(value: Any) -> Any:
    if isinstance(value, int) and not isinstance(value, bool):
        # YAML 1.1 reads an unquoted 22:00 as the base-60 number 1320
        raise ValueError(f"write times of day in quotes, e.g. '22:00' (YAML read {value} as a number)")
    if isinstance(value, str):
        try:
            parsed = dt.time.fromisoformat(value.strip())
        except ValueError:
            raise ValueError(f"expected a local time such as '22:00' or '06:30', but got {value!r}") from None
        if parsed.tzinfo is not None:  # the window is the rig's local clock, which has no offset to compare
            raise ValueError(f"expected a local time without a UTC offset, such as '22:00', but got {value!r}")
        return parsed
    return value


ClockTime = Annotated[dt.time, BeforeValidator(_clock_time)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class QueueItem(_Strict):
    recipe: str = Field(description="recipe file, relative to the working directory")
    seeds: list[Annotated[int, Field(ge=0, lt=2**63)]] | None = Field(
        None, min_length=1, description="one run per seed (default: the recipe's seed)")
    repeats: int = Field(1, ge=1, le=100, description="whole runs per seed, in run_dir/repeat-N")
    set: dict[str, Any] = Field(default_factory=dict, description="recipe overrides by dotted path, as --set")


class Window(_Strict):
    start: ClockTime | None = Field(None, description="do not start before this local time")
    stop: ClockTime | None = Field(None, description="start no trial that would end after this local time")

    @model_validator(mode="after")
    def _not_empty(self) -> Window:
        if self.start is not None and self.start == self.stop:
            raise ValueError(f"start and stop are both {self.start.isoformat('minutes')}: a window from a time to "
                             "itself is empty or a whole day; give different times, or leave stop out")
        return self


class Failure(_Strict):
    on_failure: Literal["continue", "stop"] = Field("continue", description="after a run fails its retries")
    max_retries: int = Field(1, ge=0, le=10, description="resumes of a failed run within one session")


class SessionSpec(_Strict):
    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$", max_length=100)
    rig: str = Field(description="hardware profile of the rig the session holds for its whole life")
    rig_wait: Seconds | None = Field(None, description="how long to wait for the rig (default: do not wait)")
    queue: list[QueueItem] = Field(min_length=1)
    window: Window = Window()
    failure: Failure = Failure()
    results: str = Field("results/sessions", description="where the morning summaries go")
    notify: NotifySpec | None = Field(None, description="tell the operator of rig faults, runs that wait for "
                                                        "them and the morning summary (apprise URLs)")


@dataclass(frozen=True)
class Session:
    spec: SessionSpec
    source: str
    experiments: list[Experiment]  # one per queue item, in order


def load_session(path: str | Path) -> Session:
    """Validate the session file and every recipe in its queue; InputError lists all problems."""
    doc, spec = load_model(path, SessionSpec, "session file", "name, rig and queue")
    problems: list[Problem] = []
    try:
        rig = load_profile(spec.rig)
    except InputError as exc:
        problems.append(doc.problem(("rig",), f"{exc.problems[0]}"))
        rig = None
    unwritable = folder_problem(Path(spec.results))
    if unwritable:
        problems.append(doc.problem(("results",), f"{unwritable}; name a folder the summaries can be written to"))
    if spec.notify is not None:
        problems += [doc.problem(("notify", *path), message) for path, message in notify_problems(spec.notify)]
    experiments = []
    for index, item in enumerate(spec.queue):
        try:
            experiment = load_recipe(item.recipe, item.set, _origins(doc, index, item.set))
        except InputError as exc:
            problems.append(doc.problem(("queue", index, "recipe"), f"{item.recipe} is not a valid recipe:"))
            problems.extend(exc.problems)
            continue
        output = experiment.recipe.output
        if any(field in output for field in ("{date}", "{time}")):  # a new directory each night: never resumed
            problems.append(doc.problem(("queue", index, "recipe"), f"{item.recipe}'s output {output!r} names a new "
                                        "directory each time, so a run the window or a signal stopped would never "
                                        "be resumed: set an output without {date} or {time} (in set: output)"))
        needs = experiment.rig()
        if needs and rig is not None and needs.rig != rig.rig:
            problems.append(doc.problem(("queue", index, "recipe"), f"{item.recipe} runs on rig "
                                        f"{needs.rig!r}, but this session holds rig {rig.rig!r}"))
        experiments.append(experiment)
    if not problems:
        problems += _one_run_a_directory(doc, spec, experiments)
    if problems:
        raise InputError(problems)
    return Session(spec, doc.path, experiments)


def _one_run_a_directory(doc, spec: SessionSpec, experiments: list[Experiment]) -> list[Problem]:
    """Two queue entries (or one seed given twice) that make the same run directory would run
    and force-resume one log in turn: refused at the second, naming the first."""
    first: dict[Path, int] = {}
    problems = []
    for index, (item, experiment) in enumerate(zip(spec.queue, experiments)):
        for seed in item.seeds or [experiment.recipe.seed]:
            base = run_dir_for(experiment.recipe.model_copy(update={"seed": seed}))
            for repeat in range(1, item.repeats + 1):
                run_dir = base / f"repeat-{repeat}" if item.repeats > 1 else base
                if run_dir in first:
                    where = "this entry" if first[run_dir] == index else f"queue entry {first[run_dir] + 1}"
                    problems.append(doc.problem(("queue", index), f"seed {seed} makes {run_dir}, as {where} does: "
                                                "give each run its own seed, or its own output in set:"))
                    break
                first[run_dir] = index
    return problems


def _origins(doc, index: int, overrides: dict[str, Any]) -> dict[str, str]:
    """Where each of a queue item's `set:` overrides is written, for problems they cause."""
    origins = {}
    for key in overrides:
        _, line, column = doc.locate(("queue", index, "set", key), key=True)
        origins[key] = f"{doc.path}:{line}:{column}"
    return origins
