"""The QuadraTot report's Table 1 (best gait per strategy and starting vector, in body lengths
per minute, with the average), Fig. 2-4 (best so far per strategy, one figure per vector) and
Fig. 5 (the average best with its standard error), from imported or simulated runs.

A run is a QuadraTot run when its robot is `quadratot` or it optimised the SineModel5
parameters; its starting vector comes from the import (`starting_vector`) or the recipe's
`start_vector` label. A cell with several runs (seeds) shows the mean of their best gaits."""

from __future__ import annotations

import csv
import io
import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitctl.report import explore
from gaitctl.report.intervals import format_interval, mean_ci, mean_of_means_ci
from gaitctl.report.render import integer_ticks, legend_below, markdown_table
from gaitctl.runs.sources import SourceRun

from .space import HAND_CODED_BODY_LENGTHS_PER_MIN, ROBOT_TABLE1, SCORE_UNIT, SINE5, STRATEGY_TITLES


@dataclass
class QuadratotReport:
    vectors: list[str] = field(default_factory=list)
    physical: bool = True  # scores are body lengths per minute of the (real or simulated) robot
    real: bool = False  # every run is an imported log of the real robot
    # strategy -> vector -> best score of each run in that cell
    best: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    # vector -> strategy -> best-so-far curve of each run
    curves: dict[str, dict[str, list[list[float]]]] = field(default_factory=dict)

    def cell(self, strategy: str, vector: str) -> float | None:
        values = self.best.get(strategy, {}).get(vector)
        return statistics.fmean(values) if values else None

    def average(self, strategy: str) -> tuple[float, float]:
        """Mean over the vectors of the cell values, and the standard error of the runs' best
        values (one run per cell, as in the report: the error over the three vectors)."""
        cells = [v for v in (self.cell(strategy, x) for x in self.vectors) if v is not None]
        runs = [b for values in self.best[strategy].values() for b in values]
        spread = statistics.stdev(runs) / math.sqrt(len(runs)) if len(runs) > 1 else 0.0
        return statistics.fmean(cells), spread

    def cell_interval(self, strategy: str, vector: str) -> tuple[float, float, float] | None:
        """The cell's mean best and its 95 % t interval over the cell's runs (seeds)."""
        values = self.best.get(strategy, {}).get(vector)
        return mean_ci(values) if values else None

    def average_interval(self, strategy: str) -> tuple[float, float, float]:
        """The average over the vectors and its 95 % bootstrap interval (runs resampled within
        each vector)."""
        return mean_of_means_ci([self.best[strategy].get(v, []) for v in self.vectors])


def _vector(run: SourceRun) -> str | None:
    imported = run.header.get("imported") or {}
    return imported.get("starting_vector") or run.recipe.get("optimiser", {}).get("start_vector")


def _is_quadratot(run: SourceRun) -> bool:
    """A SineModel5 run from a starting vector: the report's tables are of those only."""
    robot = run.recipe["robot"]
    return (robot["kind"] == "quadratot" or list(run.recipe["space"]["dimensions"]) == SINE5) and \
        robot.get("model", "sine5") == "sine5" and not explore.is_explore(run) and \
        _vector(run) is not None


def extract(runs: list[SourceRun]) -> QuadratotReport | None:
    """Table 1 and Fig. 2-5 from those of `runs` (read with read_run) that are QuadraTot's."""
    runs = [r for r in runs if _is_quadratot(r)]
    if not runs:
        return None
    report = QuadratotReport(vectors=sorted({_vector(r) for r in runs}),
                             physical=all(r.recipe["robot"]["kind"] in ("quadratot", "quadratot_surrogate") for r in runs),
                             real=all(r.header.get("imported") for r in runs))
    order = list(STRATEGY_TITLES)
    for run in sorted(runs, key=lambda r: order.index(r.recipe["optimiser"]["kind"])
                      if r.recipe["optimiser"]["kind"] in order else len(order)):
        strategy, vector = run.recipe["optimiser"]["kind"], _vector(run)
        scores = [t["score"] for t in run.completed]
        if not scores:
            continue
        report.best.setdefault(strategy, {}).setdefault(vector, []).append(max(scores))
        curve = [max(scores[: i + 1]) for i in range(len(scores))]
        report.curves.setdefault(vector, {}).setdefault(strategy, []).append(curve)
    return report


HAND_CODED_LABEL = "Previous hand-coded gait (the report's number)"


def _title(strategy: str) -> str:
    return STRATEGY_TITLES.get(strategy, strategy)


def _unit(report: QuadratotReport) -> str:
    return SCORE_UNIT if report.physical else "score"


def table(report: QuadratotReport) -> list[list[str]]:
    # the report's own number for its hand-coded gait: no log of it exists, so it is quoted, not computed
    rows = [[HAND_CODED_LABEL, *("—" for _ in report.vectors), f"{HAND_CODED_BODY_LENGTHS_PER_MIN:.2f}"]] \
        if report.real else []
    for strategy in report.best:
        cells = [report.cell(strategy, v) for v in report.vectors]
        rows.append([_title(strategy), *(f"{c:.2f}" if c is not None else "" for c in cells),
                     f"{report.average(strategy)[0]:.2f}"])
    return rows


def markdown(report: QuadratotReport) -> str:
    head = ["", *(v.upper() for v in report.vectors), "Average"]
    lines = [f"## Table 1: the best gaits found for each starting vector and strategy ({_unit(report)})", "",
             *markdown_table(head, table(report))]
    lines += ["", "## Fig. 5: average best gait over the starting vectors (± standard error of the runs)", "",
              "| strategy | average | standard error | runs |", "|---|---|---|---|"]
    for strategy in report.best:
        mean, error = report.average(strategy)
        runs = sum(len(v) for v in report.best[strategy].values())
        lines.append(f"| {_title(strategy)} | {mean:.2f} | {f'{error:.2f}' if runs > 1 else '—'} | {runs} |")
    if not report.real and report.physical:
        lines += ["", *beside_the_robot(report)]
    return "\n".join(lines) + "\n"


def beside_the_robot(report: QuadratotReport) -> list[str]:
    """Simulated runs beside the report's Table 1 (one run per cell on the robot): each cell
    the mean best over its seeds with its 95 % interval, and both rankings of the averages."""
    ours = {s: report.average_interval(s) for s in report.best}
    robot_order = sorted(ROBOT_TABLE1, key=lambda s: -ROBOT_TABLE1[s][3])
    our_order = sorted((s for s in ours if s in ROBOT_TABLE1), key=lambda s: -ours[s][0])
    head = ["strategy", *(f"{v.upper()} [95 %]" for v in report.vectors), "average [95 %]", "rank",
            "robot: A, B, C (Table 1)", "robot average", "robot rank"]
    lines = [f"## Table 1 here beside the robot's (mean best over the seeds, {_unit(report)})", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for strategy, interval in sorted(ours.items(), key=lambda item: -item[1][0]):
        cells = [format_interval(*c) if (c := report.cell_interval(strategy, v)) else "" for v in report.vectors]
        robot = ROBOT_TABLE1.get(strategy)
        rank = str(our_order.index(strategy) + 1) if strategy in our_order else "—"
        robot_cells = [", ".join(f"{x:.2f}" for x in robot[:3]), f"{robot[3]:.2f}",
                       str(robot_order.index(strategy) + 1)] if robot else ["—", "—", "—"]
        lines.append("| " + " | ".join([_title(strategy), *cells, format_interval(*interval), rank, *robot_cells]) + " |")
    lines += ["", "Ranks are among the strategies the robot ran; the robot's cells are one run each."]
    return lines


def ranking_beside_table1(report: QuadratotReport, model: str, runs: str) -> str:
    """`beside_the_robot`'s table and how the two rankings agree: Spearman of the averages over
    the strategies the robot ran and of each starting vector's cells, how many averages fall
    below the robot's, and which strategies moved by two places or more. `model` names the
    model in "robot -> model"; `runs` says how the runs were budgeted and stopped."""
    from scipy.stats import spearmanr

    ran = [s for s in ROBOT_TABLE1 if s in report.best]
    ours = {s: report.average(s)[0] for s in ran}
    robot = {s: ROBOT_TABLE1[s][3] for s in ran}
    place = {name: {s: i + 1 for i, s in enumerate(sorted(ran, key=lambda s: -values[s]))}
             for name, values in (("ours", ours), ("robot", robot))}
    moves = [f"{_title(s)} {place['robot'][s]} -> {place['ours'][s]}" for s in ran
             if abs(place["ours"][s] - place["robot"][s]) >= 2]
    per_vector = []
    for i, vector in enumerate(report.vectors):
        cells = [(report.cell(s, vector), ROBOT_TABLE1[s][i]) for s in ran]
        per_vector.append(f"({vector}) {spearmanr(*zip(*cells))[0]:.2f}")
    count = sum(len(v) for cells in report.best.values() for v in cells.values())
    return "\n".join(beside_the_robot(report)[2:]) + (
        f"\n\n{count} runs, {runs}. The two rankings of the averages correlate at "
        f"{spearmanr([ours[s] for s in ran], [robot[s] for s in ran])[0]:.2f} (Spearman over the {len(ran)} "
        f"strategies); per starting vector (a column's {len(ran)} cells): {', '.join(per_vector)}. "
        f"{sum(ours[s] < robot[s] for s in ran)} of the {len(ran)} averages are below the robot's. "
        + (f"Moved by two places or more (robot -> {model}): {'; '.join(moves)}." if moves
           else "No strategy moved by more than one place.") + "\n")


def csv_files(report: QuadratotReport) -> dict[str, str]:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["strategy", *report.vectors, "average", "standard_error", "average_ci_low", "average_ci_high"])
    for strategy in report.best:
        mean, error = report.average(strategy)
        _, low, high = report.average_interval(strategy)
        writer.writerow([strategy, *(report.cell(strategy, v) for v in report.vectors), mean, error, low, high])
    return {"quadratot_table1.csv": buffer.getvalue()}


def as_json(report: QuadratotReport) -> dict[str, Any]:
    return {"vectors": report.vectors,
            "table1": {s: {**{v: report.cell(s, v) for v in report.vectors},
                           "average": report.average(s)[0], "standard_error": report.average(s)[1],
                           "average_interval": [None if math.isnan(x) else x for x in report.average_interval(s)[1:]]}
                       for s in report.best},
            "unit": _unit(report), "hand_coded": HAND_CODED_BODY_LENGTHS_PER_MIN if report.real else None}


def figures(report: QuadratotReport, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    out.mkdir(parents=True, exist_ok=True)
    made = []
    for number, vector in enumerate(report.vectors, start=2):
        path = out / f"quadratot_fig{number}_vector_{vector}.png"
        vector_figure(report, vector).savefig(path)
        made.append(path)
    path = out / "quadratot_fig5_average.png"
    average_figure(report).savefig(path)
    made.append(path)
    return made


def vector_figure(report: QuadratotReport, vector: str):
    """Fig. 2-4: the mean best so far of each strategy from one starting vector."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 4), layout="constrained")
    axes = figure.subplots()
    for strategy, curves in report.curves.get(vector, {}).items():
        length = max(len(c) for c in curves)
        mean = [statistics.fmean(c[min(i, len(c) - 1)] for c in curves) for i in range(length)]
        axes.plot(range(1, length + 1), mean, label=_title(strategy), drawstyle="steps-post")
    if report.real:
        axes.axhline(HAND_CODED_BODY_LENGTHS_PER_MIN, linestyle="--", color="grey", label=HAND_CODED_LABEL)
    axes.set_xlabel("trial")
    axes.set_ylabel(f"best so far ({_unit(report)})")
    axes.set_title(f"starting vector {vector.upper()}")
    integer_ticks(axes)
    legend_below(figure, axes, ncols=2)  # the strategies' long names: three columns overflow 6.4 in
    return figure


def average_figure(report: QuadratotReport):
    """Fig. 5: each strategy's average best gait with its standard error."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(7, 4), layout="constrained")
    axes = figure.subplots()
    strategies = list(report.best)
    means = [report.average(s) for s in strategies]
    axes.bar(range(len(strategies)), [m for m, _ in means], yerr=[e for _, e in means], capsize=4)
    axes.set_xticks(range(len(strategies)), [_title(s) for s in strategies], rotation=30, ha="right", fontsize=8)
    if report.real:
        axes.axhline(HAND_CODED_BODY_LENGTHS_PER_MIN, linestyle="--", color="grey", label=HAND_CODED_LABEL)
        legend_below(figure, axes)
    axes.set_ylabel(f"average best gait ({_unit(report)})")
    return figure
