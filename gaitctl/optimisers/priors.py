"""What Bayesian optimisation takes from earlier runs: the noise variance of repeated
measurements, and the posterior mean of their GP as a prior mean (transfer between robots
and surfaces)."""

from __future__ import annotations

import hashlib
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, Problem
from ..runlog import LOG_NAME, read_log
from ..runstate import RunState
from ..space import ParameterSpace

MAX_DEPTH = 5


@dataclass(frozen=True)
class SourceRun:
    path: str
    log_sha256: str
    header: dict[str, Any]
    completed: list[dict[str, Any]]


def read_run(path: str | Path) -> SourceRun:
    """A finished or unfinished run read without locking it; InputError if it is not a run."""
    log = Path(path) / LOG_NAME
    if not log.is_file():
        raise InputError(Problem(str(path), f"not a run directory (no {LOG_NAME})"))
    data = log.read_bytes()
    state = RunState.from_records(read_log(log).records)
    if state.header is None:
        raise InputError(Problem(str(log), "the log has no valid header"))
    return SourceRun(str(path), hashlib.sha256(data).hexdigest(), state.header, state.completed)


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


def transferred_prior(paths: list[str], space: ParameterSpace, depth: int = 0) -> tuple[np.ndarray, list[dict]]:
    """Posterior mean, at every feasible point of `space`, of the GP the source runs fitted.

    The GP pools the completed trials of all `paths` and uses the hyperparameters (and the
    prior mean, recursively) that the first of them logged. Returns the mean and a record of
    each source run with the checksum of its log.
    """
    from .bayesian import grid_gp  # here to avoid a cycle: bayesian imports this module

    if depth > MAX_DEPTH:
        raise InputError(Problem(paths[0], f"prior runs nest deeper than {MAX_DEPTH} levels"))
    runs = [read_run(p) for p in paths]
    logged = runs[0].header.get("optimiser") or {}
    if logged.get("kind") != "bayesian":
        raise InputError(Problem(runs[0].path, "a prior mean is taken from runs of the bayesian optimiser; this "
                                               "run logged no GP hyperparameters"))
    hyper = logged["hyperparameters"]
    sources = [{"run": r.path, "log_sha256": r.log_sha256, "trials": len(r.completed)} for r in runs]
    prior_spec = hyper["prior_mean"]
    if isinstance(prior_spec, dict):
        prior, _ = transferred_prior([s["run"] for s in prior_spec["sources"]], space, depth + 1)
    else:
        prior = np.full(space.grid_size(), float(prior_spec))
    gp = grid_gp(space, [hyper["length_scales"][n] for n in space.names], hyper["signal_variance"],
                 hyper["noise_variance"], prior)
    for run in runs:
        for record in run.completed:
            row = space.row(record["params"])
            if row is None:
                raise InputError(Problem(run.path, f"trial {record['trial']} ({record['params']}) is not a point "
                                                   "of this recipe's space, so its GP cannot be transferred"))
            gp.add(gp.points[row], record["score"], prior[row])
    return gp.mean.copy(), sources
