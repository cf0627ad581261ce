"""Campaign files: recipes x optimisers x seeds x robot variants x budgets, validated like recipes."""

from __future__ import annotations

import re
from typing import Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..notify import NotifySpec

_NAME = r"^[A-Za-z0-9][A-Za-z0-9._-]*$"  # a folder of the layout, and a label in tables


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Problem(_Strict):
    recipe: str = Field(description="recipe file, relative to the working directory")
    name: str | None = Field(None, pattern=_NAME, max_length=100, description="folder and label (default: the "
                                                                              "recipe's name)")
    optimum: float | None = Field(None, description="best score there is, for simple regret (default: the function "
                                                    "robot target's `best_score`, as the standard problems have)")
    set: dict[str, Any] = Field(default_factory=dict, description="recipe overrides by dotted path, as --set")
    optimisers: list[str] | None = Field(None, min_length=1, description="the labels of the campaign's optimisers "
                                                                         "this problem runs (default: every one), "
                                                                         "such as those using a prior only it has")


class Optimiser(BaseModel):
    """`kind:` and its options, replacing the recipe's `optimiser:`; `name` labels it."""

    model_config = ConfigDict(extra="allow", frozen=True)
    kind: str
    name: str | None = Field(None, pattern=_NAME, max_length=100, description="folder and label (default: kind)")

    @property
    def label(self) -> str:
        return self.name or self.kind

    @property
    def section(self) -> dict[str, Any]:
        """The recipe's optimiser section this entry stands for."""
        return {"kind": self.kind, **(self.model_extra or {})}


class Variant(_Strict):
    name: str = Field(pattern=_NAME, max_length=100, description="added to the problem's folder and label")
    set: dict[str, Any] = Field(min_length=1, description="overrides of robot options, e.g. robot.surface: rough")


class SeedRange(_Strict):
    start: int = Field(0, ge=0, lt=2**63)
    count: int = Field(ge=1, le=10_000)


_WALLTIME = re.compile(r"^(\d+-)?\d{1,3}:\d{2}:\d{2}$")
_MEMORY = re.compile(r"^\d+(\.\d+)?\s*([kMGT]i?B)$", re.IGNORECASE)


class ClusterSpec(_Strict):
    """A batch queue (SLURM, PBS) whose jobs run the campaign's Dask workers, through dask-jobqueue.
    Each job runs `cores` workers of one thread each: one run at a time per worker."""

    kind: Literal["slurm", "pbs"] = Field(description="the queue system")
    queue: str | None = Field(None, min_length=1, description="SLURM partition or PBS queue (default: the queue's)")
    account: str | None = Field(None, min_length=1, description="account (project) the jobs are charged to")
    walltime: str | None = Field(None, description="each job's time limit, HH:MM:SS or D-HH:MM:SS (default: "
                                                   "dask-jobqueue's configuration, 00:30:00 as shipped)")
    cores: int = Field(1, ge=1, le=1024, description="cores of each job: as many runs at once in it")
    memory: str = Field("2GiB", description="memory of each job, shared by its runs, e.g. 4GiB")
    jobs: int | None = Field(None, ge=1, le=10_000, description="jobs to submit (default: enough for every run "
                                                               "at once)")
    job_extra: list[str] = Field(default_factory=list, description="more directives, each a line of the job "
                                                                   "script after #SBATCH or #PBS, e.g. --qos=short")
    prologue: list[str] = Field(default_factory=list, description="shell lines run before the worker starts, "
                                                                  "e.g. module load python")
    interface: str | None = Field(None, min_length=1, description="network interface the scheduler and the "
                                                                  "workers talk over, e.g. ib0")

    @field_validator("walltime")
    @classmethod
    def _walltime(cls, walltime):
        if walltime is not None and not _WALLTIME.match(walltime):
            raise ValueError(f"walltime is HH:MM:SS or D-HH:MM:SS, e.g. 02:00:00, but got {walltime!r}")
        return walltime

    @field_validator("memory")
    @classmethod
    def _memory(cls, memory):
        if not _MEMORY.match(memory):
            raise ValueError(f"memory is a number and a unit (kB, MB, GB, TB or KiB, MiB, GiB, TiB), e.g. "
                             f"4GiB, but got {memory!r}")
        return memory

    @field_validator("job_extra", "prologue")
    @classmethod
    def _one_line_each(cls, lines):
        if any("\n" in line or not line.strip() for line in lines):
            raise ValueError("each entry is one non-empty line")
        return lines


class CampaignSpec(_Strict):
    name: str = Field(pattern=_NAME, max_length=100)
    description: str = ""
    root: str = Field("results/campaigns/{name}", description="folder of the run directories; field {name}")
    problems: list[Problem] = Field(min_length=1)
    optimisers: list[Optimiser] = Field(min_length=1)
    seeds: Union[list[int], SeedRange] = Field(description="a list of seeds, or {start, count}")
    variants: list[Variant] | None = Field(None, min_length=1, description="robot variants; each problem runs "
                                                                          "under every one")
    evaluations: Union[int, list[int], None] = Field(None, description="budget.trials of every run (default: the "
                                                                       "recipe's); a list runs each budget")
    cluster: ClusterSpec | None = Field(None, description="run on a batch queue (SLURM, PBS) through "
                                                          "dask-jobqueue; the command line's --cluster and its "
                                                          "options override it")
    notify: NotifySpec | None = Field(None, description="tell the operator of rig faults, runs that wait for "
                                                        "them and how the campaign ended (apprise URLs)")

    @field_validator("seeds")
    @classmethod
    def _distinct_seeds(cls, seeds):
        if isinstance(seeds, list):
            if not seeds:
                raise ValueError("list at least one seed")
            if any(not 0 <= s < 2**63 for s in seeds) or len(set(seeds)) != len(seeds):
                raise ValueError(f"seeds must be distinct and non-negative, but got {seeds}")
        return seeds

    @field_validator("evaluations")
    @classmethod
    def _positive_budgets(cls, evaluations):
        values = evaluations if isinstance(evaluations, list) else [evaluations] if evaluations is not None else []
        if isinstance(evaluations, list) and not evaluations:
            raise ValueError("list at least one budget")
        if any(v < 1 for v in values) or len(set(values)) != len(values):
            raise ValueError(f"budgets must be distinct and at least 1, but got {evaluations}")
        return evaluations

    @model_validator(mode="after")
    def _unique_labels(self) -> CampaignSpec:
        for what, labels in (("optimisers", [o.label for o in self.optimisers]),
                             ("variants", [v.name for v in self.variants or []])):
            repeated = sorted({label for label in labels if labels.count(label) > 1})
            if repeated:
                raise ValueError(f"{what} need distinct names (they are folders), but {repeated} repeat; "
                                 "give each a `name:`")
        return self

    @property
    def seed_list(self) -> list[int]:
        if isinstance(self.seeds, SeedRange):
            return list(range(self.seeds.start, self.seeds.start + self.seeds.count))
        return list(self.seeds)

    @property
    def budget_list(self) -> list[int | None]:
        """None: the recipe's own budget."""
        if isinstance(self.evaluations, list):
            return list(self.evaluations)
        return [self.evaluations]
