"""A `bayesian` run's GP posterior along each dimension through its best point: the
optimiser rebuilt from the logged recipe's space and optimiser (never its robot) and told the
logged trials, as a resume does."""

from __future__ import annotations

from typing import Any

import numpy as np

from gaitctl.core.errors import GaitctlError
from gaitctl.report.run import Run
from gaitctl.runs.state import finished_trial


class PosteriorCache:
    """Per run, the optimiser rebuilt once and then told only the trials that are new since
    (building it can take a while: a transferred prior is a GP over every grid point)."""

    def __init__(self) -> None:
        self._built: dict[str, tuple[str, Any, Any, int]] = {}  # run -> (recipe hash, space, optimiser, told)

    def slices(self, run: Run, finals: list[dict[str, Any]]) -> dict[str, Any] | None:
        """{"dimensions": {name: {x, mean, std}}, "through": best params} for a bayesian run
        whose final trial records, in the order the runner told them, are `finals`, with a
        completed trial; {"unavailable": why} when the model cannot be rebuilt here
        (such as a prior run it read that is not reachable from this folder); None otherwise."""
        if run.recipe["optimiser"]["kind"] != "bayesian" or run.best is None:
            return None
        key = str(run.path)
        built = self._built.get(key)
        if built is None or built[0] != run.state.recipe_hash or built[3] > len(finals):  # a log cut back: anew
            try:
                space, optimiser = _optimiser(run)
            except (GaitctlError, OSError, ValueError) as exc:
                return {"unavailable": f"the model cannot be rebuilt here: {exc}"}
            built = (run.state.recipe_hash, space, optimiser, 0)
        recipe_hash, space, optimiser, told = built
        for record in finals[told:]:
            optimiser.tell(finished_trial(record, run.path))
        self._built[key] = (recipe_hash, space, optimiser, len(finals))
        if optimiser.fitted is not None:
            return _fitted_slices(optimiser.fitted, run.best["params"])
        return _slices(space, optimiser.model(), run.best["params"])


def _optimiser(run: Run):
    """The space and the optimiser from the log's header alone: the robot is never resolved, so
    a function robot's module need not be importable here."""
    from gaitctl.core.recipe import optimiser_from
    from gaitctl.core.yamlsource import Document

    recipe = dict(run.recipe)
    logged = (run.state.forced or run.header).get("optimiser") or {}
    noise = (logged.get("hyperparameters") or {}).get("noise_variance")
    if noise is not None:  # the number the run used, without reading the run it came from again
        recipe["optimiser"] = {**recipe["optimiser"], "noise_variance": noise}
    space, optimiser = optimiser_from(Document(str(run.path), recipe))
    return space, optimiser.cls(optimiser.config, space=space, seed=recipe.get("seed", 0))


def _slices(space, gp, best: dict[str, Any]) -> dict[str, Any]:
    points, std = gp.points, np.sqrt(gp.variance)
    levels = space.levels()
    # the best point may be off the grid (a hand-tuned 11 Hz): go through the nearest level
    through = np.array([level[np.argmin(np.abs(level - float(best[n])))] for n, level in zip(space.names, levels)])
    out = {}
    for j, name in enumerate(space.names):
        if len(levels[j]) < 2:
            continue
        others = np.all(np.delete(points, j, axis=1) == np.delete(through, j), axis=1)
        order = np.argsort(points[others, j])
        out[name] = {"x": points[others, j][order].tolist(), "mean": gp.mean[others][order].tolist(),
                     "std": std[others][order].tolist()}
    return {"dimensions": out, "through": dict(zip(space.names, through.tolist()))}


def _fitted_slices(fitted, best: dict[str, Any], points: int = 60) -> dict[str, Any] | None:
    """The same for the fitted mode: its GP, fitted as the next ask fits it, along each numeric
    dimension through the best point (its grid values, or `points` steps of a continuous one)."""
    from gaitctl.optimisers.bayesian_fitted import MIN_POINTS

    if len(fitted._y) < MIN_POINTS:
        return None
    posterior = fitted.posterior(np.random.default_rng(0))
    out = {}
    for n in fitted.encoding.numeric:
        xs = n.values if n.values is not None else np.linspace(n.low, n.high, points)
        params = [{**best, n.name: float(x)} for x in xs]
        mean, variance = posterior.mean_and_variance(np.array([fitted.encoding.encode(p) for p in params]))
        if fitted.prior is not None:
            mean = mean + np.array([fitted._prior_of(p) for p in params])
        out[n.name] = {"x": np.asarray(xs, dtype=float).tolist(), "mean": mean.tolist(), "std": np.sqrt(variance).tolist()}
    return {"dimensions": out, "through": {k: v for k, v in best.items()}}
