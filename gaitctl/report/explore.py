"""Explore-dimensions runs: the score's mean and spread along each dimension on its own, around
a centre (QuadraTot Fig. 6-10, the millirobot's frequency sweep). A trial belongs to the one
dimension in which it differs from the centre; the centre itself belongs to all of them.

A numeric dimension's points are in ascending order; a dimension of choices that are not all
numbers (a gait's name) has a point per choice, in the recipe's order, compared by equality."""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gaitctl.core.errors import InputError, Problem
from gaitctl.core.space import Value
from gaitctl.runs.log import LOG_NAME
from gaitctl.runs.sources import SourceRun


@dataclass(frozen=True)
class Point:
    value: Value
    mean: float
    std: float
    n: int
    centre: bool


def is_explore(run: SourceRun) -> bool:
    """A sweep around a centre (`gaitctl explore-dimensions`, or an imported explore log), not
    a learning run: its figure is the score along each dimension, never a learning curve."""
    return run.recipe["optimiser"]["kind"] == "explore"


def has_points(run: SourceRun) -> bool:
    """An explore run with something to plot."""
    return is_explore(run) and bool(run.completed) and bool(extract(run))


def is_categorical(points: list[Point]) -> bool:
    """Points of choices by name, drawn one per category rather than along an axis."""
    return not all(_is_number(p.value) for p in points)


def extract(run: SourceRun) -> dict[str, list[Point]]:
    centre = _centre(run)
    names = list(centre)
    differing = [[n for n in names if not _same(params[n], centre[n])] for params in _params(run, names)]
    swept = [n for n in names if any(d == [n] for d in differing)]
    scores: dict[str, dict[Value, list[float]]] = {n: {} for n in swept}
    for record, changed in zip(run.completed, differing):
        repeats = [r["score"] for r in record["repeats"]] or [record["score"]]
        for name in changed if len(changed) == 1 else (swept if not changed else []):
            scores[name].setdefault(_key(record["params"][name]), []).extend(repeats)
    dims = run.recipe["space"]["dimensions"]
    return {name: [Point(value, statistics.fmean(s), statistics.stdev(s) if len(s) > 1 else 0.0, len(s),
                         _same(value, centre[name]))
                   for value, s in sorted(by_value.items(), key=lambda item: _order(item[0], dims[name]))]
            for name, by_value in scores.items() if by_value}


def as_json(run: SourceRun) -> dict[str, Any]:
    return {"run": run.path, "dimensions": {name: [p.__dict__ for p in points]
                                            for name, points in extract(run).items()}}


def figure(run: SourceRun, path: Path, ylabel: str = "score (mean ± std)") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    curves = extract(run)
    dims = run.recipe["space"]["dimensions"]
    figure = Figure(figsize=(4 * len(curves), 3.6), layout="constrained")
    axes_row = figure.subplots(1, len(curves), squeeze=False)[0]
    for axes, (name, points) in zip(axes_row, curves.items()):
        categorical = is_categorical(points)
        xs = list(range(len(points))) if categorical else [p.value for p in points]
        axes.errorbar(xs, [p.mean for p in points], yerr=[p.std for p in points], fmt="o" if categorical else "o-",
                      capsize=3, markersize=4)
        if categorical:
            axes.set_xticks(xs, [str(p.value) for p in points])
            axes.set_xlim(-0.5, len(points) - 0.5)
        centre = [(x, p) for x, p in zip(xs, points) if p.centre]
        if centre:
            axes.plot([centre[0][0]], [centre[0][1].mean], "o", markersize=12, markerfacecolor="none", color="red")
        unit = dims[name].get("unit", "")
        axes.set_xlabel(f"{name} ({unit})" if unit else name)
        axes.set_ylabel(ylabel)
    figure.suptitle(f"{run.recipe['name']}: each dimension around the centre (circled)")
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
    return path


def _centre(run: SourceRun) -> dict[str, Any]:
    """The point the sweeps cross, by dimension, as the log records it."""
    centre = (run.header.get("optimiser") or {}).get("centre") or run.recipe["optimiser"].get("centre")
    names = list(run.recipe["space"]["dimensions"])
    missing = [n for n in names if not isinstance(centre, dict) or n not in centre]
    if missing:
        raise InputError(Problem(str(Path(run.path) / LOG_NAME), f"the explore run's centre has no value for "
                                 f"{', '.join(missing)}", field="optimiser.centre"))
    return {n: centre[n] for n in names}


def _params(run: SourceRun, names: list[str]) -> list[dict[str, Any]]:
    """Every completed trial's parameters, each with a value for every dimension."""
    for record in run.completed:
        missing = [n for n in names if n not in record["params"]]
        if missing:
            raise InputError(Problem(str(Path(run.path) / LOG_NAME), f"trial {record['trial']} has no value for "
                                     f"{', '.join(missing)}", field="params"))
    return [record["params"] for record in run.completed]


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _same(a: Any, b: Any) -> bool:
    if _is_number(a) and _is_number(b):
        return math.isclose(float(a), float(b), rel_tol=1e-6, abs_tol=1e-9)
    return a == b


def _key(value: Any) -> Value:
    """A value as the points are grouped by: numbers as floats (1 and 1.0 are one point)."""
    return float(value) if _is_number(value) else value if isinstance(value, str) else repr(value)


def _order(value: Value, dimension: dict[str, Any]) -> tuple:
    """Numbers ascending; other values in the order the recipe lists its choices, then by name."""
    choices = dimension.get("choices") if isinstance(dimension, dict) else None
    if isinstance(choices, list) and value in choices:
        return (1, choices.index(value), "")
    return (0, value, "") if _is_number(value) else (2, 0, str(value))
