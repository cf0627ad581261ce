"""A campaign file expanded into ordinary runs: one recipe with overrides and one run directory each.

Layout: ROOT/<problem>[-<variant>]/<optimiser>[/trials-<N>]/seed-<S>. The variant part is there
when the file lists `variants:`, the budget part when `evaluations:` is a list, so a file's
layout does not change when a value is added to a list it already has.
"""

from __future__ import annotations

import copy
import string
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitctl.core import extras
from gaitctl.core.errors import InputError, Problem
from gaitctl.core.recipe import Experiment, load_recipe
from gaitctl.core.validation import folder_problem, load_model
from gaitctl.core.yamlsource import Document
from gaitctl.systems.functions.robot import load_target

from ..notify import notify_problems
from .model import CampaignSpec

MANIFEST = "campaign.json"
DASK_JOBQUEUE = extras.Extra("dask", ("dask_jobqueue", "distributed"), "dask-jobqueue")


@dataclass(frozen=True)
class PlannedRun:
    """One run of the matrix: what it is (labels) and how `gaitctl run` would run it."""

    problem: str  # with the variant, as its folder is named
    optimiser: str
    seed: int
    budget: int
    variant: str | None
    optimum: float | None
    run_dir: Path
    recipe: str
    overrides: dict[str, Any] = field(repr=False)
    origins: dict[str, str] = field(repr=False)
    experiment: Experiment = field(repr=False, compare=False)

    def labels(self) -> dict[str, Any]:
        """What the campaign's manifest records of the run, for its report."""
        return {"problem": self.problem, "optimiser": self.optimiser, "seed": self.seed, "budget": self.budget,
                "variant": self.variant, "optimum": self.optimum}


@dataclass(frozen=True)
class Campaign:
    spec: CampaignSpec
    source: str
    root: Path
    runs: list[PlannedRun]


def load_campaign(path: str | Path, root: str | Path | None = None,
                  cluster: dict[str, tuple[Any, str]] | None = None, local: bool = False) -> Campaign:
    """Validate the campaign file and every run it expands to; InputError lists all problems.
    `cluster` overrides fields of its `cluster:` section (`{"walltime": (value, "--walltime ...")}`),
    `local` sets it aside (the runs go to a local pool)."""
    overrides = {f"cluster.{key}": given for key, given in (cluster or {}).items()}
    doc, spec = load_model(path, CampaignSpec, "campaign file", "name, problems, optimisers and seeds", overrides)
    problems: list[Problem] = []
    if local:
        spec = spec.model_copy(update={"cluster": None})
    elif spec.cluster is not None and extras.missing(DASK_JOBQUEUE):
        problems.append(doc.problem(("cluster", "kind"), f"{spec.cluster.kind} {extras.missing(DASK_JOBQUEUE)}"))
    folder = Path(root) if root is not None else _root(doc, spec, problems)
    if folder is not None:
        _check_root(folder, problems, doc if root is None else None)
    if spec.notify is not None:
        problems += [doc.problem(("notify", *path), message) for path, message in notify_problems(spec.notify)]
    names = _problem_names(doc, spec, problems)
    runs = _expand(doc, spec, folder, names, problems) if folder is not None and None not in names else []
    if problems:  # each once, in the order found: a recipe's own problems follow the entry naming it
        raise InputError(list({str(p): p for p in problems}.values()))
    return Campaign(spec, doc.path, folder, runs)


def _root(doc: Document, spec: CampaignSpec, problems: list[Problem]) -> Path | None:
    try:
        fields = {f for _, f, _, _ in string.Formatter().parse(spec.root) if f is not None}
        if fields - {"name"}:
            raise ValueError(f"root may use the field {{name}}, but got {sorted(fields - {'name'})}")
        return Path(spec.root.format(name=spec.name))
    except ValueError as exc:
        problems.append(doc.problem(("root",), str(exc)))
        return None


def _check_root(folder: Path, problems: list[Problem], doc: Document | None) -> None:
    """The root is a folder that can be made and written to: found before anything is written.
    `doc` is None when --root names it."""
    why = folder_problem(folder)
    if why:
        message = f"{why}; name a folder the runs can be written to"
        problems.append(Problem(None, message, "--root") if doc is None else doc.problem(("root",), message))


def _problem_names(doc: Document, spec: CampaignSpec, problems: list[Problem]) -> list[str | None]:
    """Each problem's folder: its `name:`, else its recipe's name; None where the recipe is bad."""
    names: list[str | None] = []
    labels = [o.label for o in spec.optimisers]
    for index, problem in enumerate(spec.problems):
        unknown = [name for name in problem.optimisers or [] if name not in labels]
        if unknown:
            problems.append(doc.problem(("problems", index, "optimisers"), f"{', '.join(map(repr, unknown))}: not "
                                                                           f"among the campaign's optimisers {labels}"))
        overrides = {key: copy.deepcopy(value) for key, value in problem.set.items()}
        try:
            recipe = load_recipe(problem.recipe, overrides, _set_origins(doc, ("problems", index, "set"), problem.set))
        except InputError as exc:
            _add_recipe_problems(doc, problems, index, problem.recipe, exc.problems)
            names.append(None)
            continue
        names.append(problem.name or recipe.recipe.name)
    seen = [n for n in names if n is not None]
    for index, name in enumerate(names):
        if name is not None and seen.count(name) > 1:
            problems.append(doc.problem(("problems", index), f"problems share the folder {name!r}; give each "
                                                             "a distinct `name:`"))
    return names


def _expand(doc: Document, spec: CampaignSpec, root: Path, names: list[str], problems: list[Problem]) -> list[PlannedRun]:
    runs = []
    folders: dict[str, str] = {}  # a problem's folder -> the problem (and variant) that makes it
    for p, problem in enumerate(spec.problems):
        for v, variant in enumerate(spec.variants or [None]):
            label = f"{names[p]}-{variant.name}" if variant else names[p]
            made_by = f"problem {names[p]}" + (f" with variant {variant.name}" if variant else "")
            if label in folders:  # its runs would share another's logs: run and resume one log in turn
                problems.append(doc.problem(("problems", p), f"{made_by} makes the folder {label}, as {folders[label]} "
                                            "does: give one of them another name"))
                continue
            folders[label] = made_by
            for o, optimiser in enumerate(spec.optimisers):
                if problem.optimisers is not None and optimiser.label not in problem.optimisers:
                    continue
                for b, budget in enumerate(spec.budget_list):
                    for s, seed in enumerate(spec.seed_list):
                        run_dir = root / label / optimiser.label
                        if isinstance(spec.evaluations, list):
                            run_dir /= f"trials-{budget}"
                        run_dir /= f"seed-{seed}"
                        where = {"problem": p, "variant": v if variant else None, "optimiser": o, "seed": s,
                                 "budget": b if budget is not None else None}
                        overrides, origins = _overrides(doc, where, problem, variant, optimiser, seed, budget)
                        # the log names the problem and where the run lives: `gaitctl run` of its header runs it there
                        for key, value in (("name", label), ("output", str(run_dir))):
                            overrides[key], origins[key] = value, _at(doc, ("problems", p))
                        try:
                            experiment = load_recipe(problem.recipe, overrides, origins)
                            exclusive(experiment)  # a bad hardware profile is found now, not mid-campaign
                        except InputError as exc:
                            _add_recipe_problems(doc, problems, p, problem.recipe, exc.problems)
                            continue
                        optimum = problem.optimum if problem.optimum is not None else declared_optimum(experiment)
                        runs.append(PlannedRun(label, optimiser.label, seed, experiment.recipe.budget.trials,
                                               variant.name if variant else None, optimum, run_dir,
                                               str(Path(problem.recipe).resolve()), overrides, origins, experiment))
    return runs


def _set_origins(doc: Document, loc: tuple, values: dict[str, Any]) -> dict[str, str]:
    return {key: _at(doc, (*loc, key), key=True) for key in values}


def _overrides(doc, where, problem, variant, optimiser, seed, budget) -> tuple[dict[str, Any], dict[str, str]]:
    """The recipe overrides of one run, each with the place in the campaign file that sets it."""
    overrides, origins = {}, {}
    sets = [(("problems", where["problem"], "set"), problem.set)]
    if variant is not None:
        sets.append((("variants", where["variant"], "set"), variant.set))
    for loc, values in sets:
        overrides.update({key: copy.deepcopy(value) for key, value in values.items()})
        origins.update(_set_origins(doc, loc, values))
    entry = ("optimisers", where["optimiser"])
    overrides["optimiser"], origins["optimiser"] = {}, _at(doc, entry)
    for key, value in optimiser.section.items():  # one origin per option: a problem names its own line
        overrides[f"optimiser.{key}"], origins[f"optimiser.{key}"] = copy.deepcopy(value), _at(doc, (*entry, key))
    seeds = ("seeds", where["seed"]) if isinstance(doc.data.get("seeds"), list) else ("seeds",)
    overrides["seed"], origins["seed"] = seed, _at(doc, seeds)
    if budget is not None:
        budgets = ("evaluations", where["budget"]) if isinstance(doc.data.get("evaluations"), list) else ("evaluations",)
        overrides["budget.trials"], origins["budget.trials"] = budget, _at(doc, budgets)
    return overrides, origins


def _at(doc: Document, loc: tuple, *, key: bool = False) -> str:
    _, line, column = doc.locate(loc, key=key)
    return f"{doc.path}:{line}:{column}" if line is not None else doc.path


def _add_recipe_problems(doc: Document, found: list[Problem], index: int, recipe: str, problems: list[Problem]) -> None:
    """A recipe's own problems follow a line saying which problem entry names it."""
    if any(not (p.file or "").startswith(doc.path) for p in problems):
        found.append(doc.problem(("problems", index, "recipe"), f"{recipe} is not a valid recipe:"))
    found.extend(problems)


def exclusive(experiment: Experiment) -> bool:
    """Whether the run occupies real hardware: such runs go one at a time under the rig lock,
    never to a pool or a cluster."""
    return (rig := experiment.rig()) is not None and rig.exclusive


def declared_optimum(experiment: Experiment) -> float | None:
    """The best score of a function robot's target, when the target says (a `best_score`
    attribute, as the standard problems of gaitctl.systems.functions.objectives have)."""
    target = getattr(experiment.robot.config, "target", None)
    if experiment.robot.kind != "function" or not target:
        return None
    found = getattr(load_target(target), "best_score", None)
    return float(found) if isinstance(found, (int, float)) and not isinstance(found, bool) else None
