"""What Bayesian optimisation takes from earlier runs: the noise variance of repeated
measurements, and the posterior mean of their GP as a prior mean (transfer between robots
and surfaces)."""

from __future__ import annotations

import statistics
from pathlib import Path
from typing import Any

import numpy as np

from gaitctl.core.errors import InputError, Problem
from gaitctl.core.space import ParameterSpace
from gaitctl.runs.sources import read_run

from .gp import grid_gp

MAX_DEPTH = 5


def best_parameters(paths: list[str]) -> dict[str, Any]:
    """Parameters of the best result across runs: a run's confirmation mean where it has one,
    else its best completed trial."""
    candidates = []
    for path in paths:
        state = read_run(path).state
        if state.confirm is not None and state.confirm["n"]:
            candidates.append((state.confirm["mean"], state.confirm["params"]))
        elif state.best is not None:
            candidates.append((state.best["score"], state.best["params"]))
    if not candidates:
        raise InputError(Problem(paths[0], "no completed trial to take the best parameters from"))
    return dict(max(candidates, key=lambda c: c[0])[1])


def max_repeat_variance(path: str | Path) -> float:
    """The largest sample variance among repeated measurements of one parameter set.

    Repeats are the repeats of a trial and, across trials, trials with identical parameters.
    """
    run = read_run(path)
    groups: dict[tuple, list[float]] = {}
    for record in run.completed:
        key = tuple(sorted(record["params"].items()))
        groups.setdefault(key, []).extend(r["score"] for r in record["repeats"] if r.get("score") is not None)
    variances = [statistics.variance(scores) for scores in groups.values() if len(scores) > 1]
    if not variances:
        raise InputError(Problem(run.path, "no parameter set was measured more than once, so there is no "
                                           "repeat variance to take the noise from"))
    return max(variances)


class Prior:
    """A prior mean: its values at the grid's candidates, and at any other point."""

    def __init__(self, at_grid: np.ndarray):
        self.at_grid = at_grid

    def at(self, x: np.ndarray) -> float:
        return float(self.at_grid[0])


class TransferredPrior(Prior):
    """The posterior mean of a GP fitted to earlier runs (millirobot paper, section III-C)."""

    def __init__(self, gp, source_prior: Prior, sources: list[dict[str, Any]]):
        super().__init__(gp.mean.copy())
        self.gp = gp
        self.source_prior = source_prior
        self.sources = sources

    def at(self, x: np.ndarray) -> float:
        return self.gp.mean_at(x, self.source_prior.at(x))


def constant_prior(value: float, space: ParameterSpace) -> Prior:
    return Prior(np.full(space.grid_size(), float(value)))


def transferred_prior(paths: list[str], space: ParameterSpace, depth: int = 0,
                      trials: int | None = None) -> TransferredPrior:
    """The GP the source runs fitted, over every feasible point of `space`.

    It pools the completed trials of all `paths` (the first `trials` of each, if given) and
    uses the hyperparameters (and the prior mean, recursively) that the first of them logged;
    `sources` records each run with the checksum of its log.
    """
    if depth > MAX_DEPTH:
        raise InputError(Problem(paths[0], f"prior runs nest deeper than {MAX_DEPTH} levels"))
    runs = [read_run(p) for p in paths]
    logged = runs[0].header.get("optimiser") or {}
    if logged.get("kind") != "bayesian" or "hyperparameters" not in logged:
        raise InputError(Problem(runs[0].path, "a prior mean is taken from runs of the bayesian optimiser in mode: "
                                               "paper, whose fixed hyperparameters the log records; this run logged "
                                               "none"))
    hyper = logged["hyperparameters"]
    sources = [{"run": r.path, "log_sha256": r.log_sha256, "trials": len(r.completed)} for r in runs]
    prior_spec = hyper["prior_mean"]
    if isinstance(prior_spec, dict):
        prior = transferred_prior([s["run"] for s in prior_spec["sources"]], space, depth + 1)
    else:
        prior = constant_prior(prior_spec, space)
    gp = grid_gp(space, [hyper["length_scales"][n] for n in space.names], hyper["signal_variance"],
                 hyper["noise_variance"], prior.at_grid)
    for run in runs:
        for record in run.completed[:trials]:
            if space.violation(record["params"]) is not None:
                raise InputError(Problem(run.path, f"trial {record['trial']} ({record['params']}) is not a point "
                                                   "of this recipe's space, so its GP cannot be transferred"))
            x = np.array([float(record["params"][n]) for n in space.names])
            gp.add(x, record["score"], prior.at(x))
    return TransferredPrior(gp, prior, sources)
