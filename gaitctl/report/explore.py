"""Explore-dimensions runs: the score's mean and spread along each dimension on its own, around
a centre (QuadraTot Fig. 6-10, the millirobot's frequency sweep). A trial belongs to the one
dimension in which it differs from the centre; the centre itself belongs to all of them."""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..optimisers.priors import SourceRun


@dataclass(frozen=True)
class Point:
    value: float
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


def extract(run: SourceRun) -> dict[str, list[Point]]:
    centre = (run.header.get("optimiser") or {}).get("centre") or run.recipe["optimiser"]["centre"]
    names = list(run.recipe["space"]["dimensions"])
    differing = [[n for n in names if not _same(r["params"][n], centre[n])] for r in run.completed]
    swept = [n for n in names if any(d == [n] for d in differing)]
    scores: dict[str, dict[float, list[float]]] = {n: {} for n in swept}
    for record, changed in zip(run.completed, differing):
        repeats = [r["score"] for r in record["repeats"]] or [record["score"]]
        for name in changed if len(changed) == 1 else (swept if not changed else []):
            scores[name].setdefault(float(record["params"][name]), []).extend(repeats)
    return {name: [Point(value, statistics.fmean(s), statistics.stdev(s) if len(s) > 1 else 0.0, len(s),
                         _same(value, centre[name]))
                   for value, s in sorted(by_value.items())]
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
        xs = [p.value for p in points]
        axes.errorbar(xs, [p.mean for p in points], yerr=[p.std for p in points], fmt="o-", capsize=3, markersize=4)
        centre = [p for p in points if p.centre]
        if centre:
            axes.plot([centre[0].value], [centre[0].mean], "o", markersize=12, markerfacecolor="none", color="red")
        unit = dims[name].get("unit", "")
        axes.set_xlabel(f"{name} ({unit})" if unit else name)
        axes.set_ylabel(ylabel)
    figure.suptitle(f"{run.recipe['name']}: each dimension around the centre (circled)")
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path)
    return path


def _same(a: Any, b: Any) -> bool:
    return math.isclose(float(a), float(b), rel_tol=1e-6, abs_tol=1e-9)
