"""The millirobot paper's tables and figures from its runs: Table I, Table II, P_LR (Fig. 7),
learning curves (Fig. 3 and 5) and 2-D projections of the GP posterior (Fig. 4).

Runs are recognised by their logged recipes: millirobot robot; a grid sweep with 11 Hz in it
gives the hand-tuned reference; bayesian with stages is the prior generation; bayesian with
a transferred prior is a "prior" learning run (on the rough surface: the adaptation run);
bayesian without one is a "no prior" learning run.

The paper's set is three learning runs per robot and type (seeds 1, 2 and 3, LR1-LR3) and one
run of each other role per robot (the lowest seed). Other runs below the folder, such as a
fourth seed, stay out of the tables and are listed with the reason.
"""

from __future__ import annotations

import csv
import io
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gaitctl.report.extract import p_lr
from gaitctl.report.intervals import format_interval, mean_ci
from gaitctl.report.render import integer_ticks, legend_below
from gaitctl.runs.sources import SourceRun, read_run

from .calibration import HAND_TUNED_PAPER, PAPER_P_LR

HAND_TUNED = {"B_max": 10, "f": 11, "alpha1": 30, "alpha2": 60}
PARAMS = ("B_max", "f", "alpha1", "alpha2")
TYPES = ("no prior", "prior")
_PER_RUN = ("seed", "output", "name")  # what repeated learning runs of one experiment may differ in


def _robot(run: SourceRun) -> int:
    return run.recipe["robot"]["replica"]


def _role(run: SourceRun) -> str:
    optimiser = run.recipe["optimiser"]
    if optimiser["kind"] == "grid":
        return "sweep"
    if optimiser["kind"] != "bayesian":
        return "other"
    if optimiser.get("stages"):
        return "prior generation"
    if isinstance(optimiser.get("prior_mean"), dict):
        return "rough" if run.recipe["robot"]["surface"] == "rough" else "prior"
    return "no prior"


def _differs(run: SourceRun, first: SourceRun) -> list[str]:
    """The recipe's top-level sections in which `run` differs from `first`, beyond _PER_RUN."""
    keys = (set(run.recipe) | set(first.recipe)) - set(_PER_RUN)
    return sorted(k for k in keys if run.recipe.get(k) != first.recipe.get(k))


def _scores(run: SourceRun) -> list[float]:
    return [r["score"] for r in run.completed]


@dataclass
class Row:
    label: str
    params: dict[str, Any]
    mean: float
    std: float
    n: int
    run: str


@dataclass
class MillirobotReport:
    table1: list[Row] = field(default_factory=list)
    table2: list[Row] = field(default_factory=list)
    p_lr: dict[int, dict[str, tuple[float, float, int]]] = field(default_factory=dict)
    run_means: dict[int, dict[str, list[float]]] = field(default_factory=dict)  # P_LR of each learning run
    sweeps: dict[int, list[tuple[float, float, float]]] = field(default_factory=dict)  # Fig. 2b: f, mean, std
    curves: dict[int, dict[str, list[tuple[str, list[float]]]]] = field(default_factory=dict)
    prior_generation: str | None = None
    excluded: list[tuple[str, str]] = field(default_factory=list)  # (run, why it is not in the tables)


def extract(runs: list[SourceRun]) -> MillirobotReport | None:
    """The paper's tables and figures from those of `runs` (read with read_run) that are its."""
    runs = [r for r in runs if r.recipe["robot"]["kind"] == "millirobot"]
    if not runs:
        return None
    report = MillirobotReport()
    by_role: dict[tuple[int, str], list[SourceRun]] = {}
    for run in sorted(runs, key=lambda r: (r.recipe["seed"], r.path)):
        by_role.setdefault((_robot(run), _role(run)), []).append(run)
    for (robot, role), members in by_role.items():
        first = members[0]
        for r in members:
            if role == "other":
                report.excluded.append((r.path, "not one of the paper's kinds of run"))
            elif role in TYPES and _differs(r, first):
                # every seed of one experiment is pooled; a run whose recipe differs in more than
                # its seed and folder is another experiment, listed apart rather than averaged in
                report.excluded.append((r.path, f"a learning run with other {', '.join(_differs(r, first))} "
                                                f"than {first.path}"))
            elif role not in TYPES and r is not first:
                report.excluded.append((r.path, f"a further {role} run of robot {robot}; the tables use {first.path}"))
        excluded = {path for path, _ in report.excluded}
        kept = [r for r in members if r.path not in excluded]
        by_role[(robot, role)] = kept if role != "other" else []
    for robot in sorted({_robot(r) for r in runs}):
        for kind in TYPES:
            learning = by_role.get((robot, kind), [])
            if not learning:
                continue
            row = _confirmed_best(learning, f"robot {robot}, {kind}")
            if row:
                report.table1.append(row)
            scores = [s for run in learning for s in _scores(run)]
            report.p_lr.setdefault(robot, {})[kind] = (p_lr(scores), _std(scores), len(scores))
            report.curves.setdefault(robot, {})[kind] = [(run.path, _scores(run)) for run in learning]
            report.run_means.setdefault(robot, {})[kind] = [p_lr(_scores(r)) for r in learning if _scores(r)]
        for sweep in by_role.get((robot, "sweep"), []):
            report.sweeps[robot] = sorted((float(r["params"]["f"]), *_mean_std([x["score"] for x in r["repeats"]]))
                                          for r in sweep.state.completed if r.get("repeats"))
            hand = next((r for r in sweep.state.completed if _is_hand_tuned(r["params"])), None)
            if hand:
                repeats = [x["score"] for x in hand["repeats"]]
                report.table1.append(Row(f"robot {robot}, hand-tuned", hand["params"], statistics.fmean(repeats),
                                         _std(repeats), len(repeats), sweep.path))
    smooth = [r for r in report.table1 if r.label == "robot 1, prior"]
    for rough in by_role.get((1, "rough"), []):
        if smooth:
            report.table2.append(Row("smooth", smooth[0].params, smooth[0].mean, smooth[0].std, smooth[0].n, smooth[0].run))
        first = rough.state.completed[: rough.recipe["optimiser"].get("initial_repeats", 1)]
        if first and all(r["params"] == first[0]["params"] for r in first):
            scores = [r["score"] for r in first]
            report.table2.append(Row("smooth parameters on rough", first[0]["params"], statistics.fmean(scores),
                                     _std(scores), len(scores), rough.path))
        row = _confirmed_best([rough], "rough")
        if row:
            report.table2.append(row)
    generation = [r for (robot, role), rs in by_role.items() if role == "prior generation" for r in rs]
    report.prior_generation = generation[0].path if generation else None
    return report


def _confirmed_best(runs: list[SourceRun], label: str) -> Row | None:
    """theta* is the best trial across the learning runs; S is its run's confirmation."""
    candidates = [run for run in runs if run.state.best is not None and run.state.confirm and run.state.confirm["n"]]
    if not candidates:
        return None
    run = max(candidates, key=lambda r: r.state.best["score"])
    c = run.state.confirm
    return Row(label, c["params"], c["mean"], c["std"], c["n"], run.path)


def _is_hand_tuned(params: dict[str, Any]) -> bool:
    return all(float(params.get(k, -1)) == float(v) for k, v in HAND_TUNED.items())


def _mean_std(values: list[float]) -> tuple[float, float]:
    return statistics.fmean(values), _std(values)


def _std(values: list[float]) -> float:
    return statistics.stdev(values) if len(values) > 1 else 0.0


# -- renderers ---------------------------------------------------------------------------------
def _cells(row: Row) -> list[str]:
    return [row.label, *(f"{row.params[p]:g}" for p in PARAMS), f"{row.mean:.2f} ± {row.std:.2f}", str(row.n)]


def markdown(report: MillirobotReport) -> str:
    head = "| | B_max (mT) | f (Hz) | alpha1 (deg) | alpha2 (deg) | S (mm), avg ± std | n |\n|---|---|---|---|---|---|---|\n"
    out = ["## Table I: selected gait controller parameters\n", head]
    out += ["| " + " | ".join(_cells(r)) + " |\n" for r in report.table1]
    if report.table2:
        out += ["\n## Table II: gait controller parameters for different surfaces (robot 1)\n", head]
        out += ["| " + " | ".join(_cells(r)) + " |\n" for r in report.table2]
    out += ["\n## P_LR: stride over every experiment of the learning runs (mm, avg ± std)\n",
            "| robot | no prior | prior |\n|---|---|---|\n"]
    for robot, kinds in sorted(report.p_lr.items()):
        cells = [f"{kinds[k][0]:.2f} ± {kinds[k][1]:.2f} (n={kinds[k][2]})" if k in kinds else "" for k in TYPES]
        out.append(f"| robot {robot} | {' | '.join(cells)} |\n")
    if report.excluded:
        out += ["\n## Runs below the folder that are not in these tables\n\n"]
        out += [f"- {run}: {why}\n" for run, why in report.excluded]
    return "".join(out) + gain_markdown(report)


def gain_ci(no_prior: list[float], prior: list[float]) -> tuple[float, float, float]:
    """P_LR gain of the prior (%) and its 95 % bootstrap interval, resampling runs of each kind."""
    from scipy import stats

    def gain(a, b, axis=-1):
        return 100 * (np.mean(b, axis=axis) / np.mean(a, axis=axis) - 1)

    point = float(gain(no_prior, prior))
    if min(len(no_prior), len(prior)) < 2:
        return point, np.nan, np.nan
    result = stats.bootstrap((no_prior, prior), gain, n_resamples=4000, method="percentile",
                             random_state=np.random.default_rng(0))
    return point, float(result.confidence_interval.low), float(result.confidence_interval.high)


def gain_markdown(report: MillirobotReport) -> str:
    """Per robot: P_LR with and without the prior over the learning runs, and the gain, with
    95 % intervals over the runs, beside the paper's numbers (three runs each there)."""
    title = "\n## P_LR gain of the transferred prior, 95 % intervals over the learning runs\n"
    both = {robot: kinds for robot, kinds in sorted(report.run_means.items()) if all(kinds.get(k) for k in TYPES)}
    if not both:
        return title + "\nNone yet: the gain needs learning runs of one robot both with and without the prior.\n"
    out = [title, "| robot | runs | no prior (mm) | prior (mm) | gain (%) | paper: no prior, prior (mm) | paper gain (%) |\n",
           "|---|---|---|---|---|---|---|\n"]
    for robot, kinds in both.items():
        cells = [format_interval(*mean_ci(kinds[k]), "{:.2f}") for k in TYPES]
        gain = format_interval(*gain_ci(kinds["no prior"], kinds["prior"]), "{:+.0f}")
        no_prior, prior, paper_gain = PAPER_P_LR[robot]
        out.append(f"| robot {robot} | {len(kinds['no prior'])}, {len(kinds['prior'])} | {cells[0]} | {cells[1]} | "
                   f"{gain} | {no_prior:.2f}, {prior:.2f} | {paper_gain:+.1f} |\n")
    return "".join(out)


def csv_files(report: MillirobotReport) -> dict[str, str]:
    tables = {}
    for name, rows in (("table1.csv", report.table1), ("table2.csv", report.table2)):
        buffer = io.StringIO()
        writer = csv.writer(buffer, lineterminator="\n")
        writer.writerow(["row", *PARAMS, "S_mean_mm", "S_std_mm", "n", "run"])
        writer.writerows([r.label, *(r.params[p] for p in PARAMS), r.mean, r.std, r.n, r.run] for r in rows)
        tables[name] = buffer.getvalue()
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["robot", "type", "P_LR_mean_mm", "P_LR_std_mm", "n"])
    writer.writerows([robot, kind, *values] for robot, kinds in sorted(report.p_lr.items()) for kind, values in kinds.items())
    tables["p_lr.csv"] = buffer.getvalue()
    return tables


def as_json(report: MillirobotReport) -> dict[str, Any]:
    def rows(items):
        return [{"row": r.label, "params": r.params, "mean": r.mean, "std": r.std, "n": r.n, "run": r.run} for r in items]
    return {"table1": rows(report.table1), "table2": rows(report.table2),
            "p_lr": {str(robot): {k: {"mean": v[0], "std": v[1], "n": v[2]} for k, v in kinds.items()}
                     for robot, kinds in report.p_lr.items()},
            "excluded": [{"run": run, "reason": why} for run, why in report.excluded]}


def figures(report: MillirobotReport, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    out.mkdir(parents=True, exist_ok=True)
    made = []
    if report.sweeps:
        made.append(_fig2b(report, out / "fig2b_stride_vs_f.png", Figure))
    if report.p_lr:
        made.append(_fig7(report, out / "fig7_p_lr.png", Figure))
    if report.curves:
        made.append(_learning_curves(report, out / "fig3_fig5_learning_curves.png", Figure))
    if report.prior_generation:
        made.append(_posterior_projections(report.prior_generation, out / "fig4_gp_projections.png", Figure))
    return made


def _fig7(report: MillirobotReport, path: Path, Figure) -> Path:
    figure = Figure(figsize=(6, 4.4), layout="constrained")
    axes = figure.subplots()
    robots = sorted(report.p_lr)
    for offset, kind in ((-0.2, "no prior"), (0.2, "prior")):
        if not any(kind in report.p_lr[r] for r in robots):
            continue  # no bar, and no legend entry, for a kind of run there is none of
        values = [report.p_lr[r].get(kind, (np.nan, 0, 0)) for r in robots]
        axes.bar(np.array(robots) + offset, [v[0] for v in values], 0.4, yerr=[v[1] for v in values], capsize=4,
                 label=kind)
    for robot in robots:  # the paper's P_LR, for comparison
        for offset, value in zip((-0.2, 0.2), PAPER_P_LR.get(robot, ())[:2]):
            axes.plot(robot + offset, value, "k_", markersize=18, markeredgewidth=2,
                      label="paper's P_LR" if (robot, offset) == (robots[0], -0.2) else None)
    hand = [r for r in report.table1 if r.label.endswith("hand-tuned")]
    if hand:
        best = max(hand, key=lambda r: r.mean)
        axes.axhline(best.mean, linestyle="--", color="grey",
                     label=f"hand-tuned set (10 mT, 11 Hz, 30°, 60°) on the best replica here ({best.label.split(',')[0]})")
    axes.axhline(HAND_TUNED_PAPER[0], linestyle=":", color="black",
                 label=f"paper's S_best: the robot of [14], {HAND_TUNED_PAPER[0]:.2f} mm")
    axes.set_xticks(robots, [f"robot {r}" for r in robots])
    axes.set_ylabel("P_LR: stride per experiment (mm)")
    legend_below(figure, axes)
    figure.savefig(path)
    return path


def _fig2b(report: MillirobotReport, path: Path, Figure) -> Path:
    """Fig. 2b: stride against f at the hand-tuned field, each point the mean +- std of its repeats."""
    figure = Figure(figsize=(6, 4), layout="constrained")
    axes = figure.subplots()
    for robot, points in sorted(report.sweeps.items()):
        f, mean, std = np.array(points).T
        axes.errorbar(f, mean, yerr=std, marker="o", markersize=4, capsize=3, label=f"robot {robot} (simulated)")
    axes.errorbar([HAND_TUNED["f"]], [HAND_TUNED_PAPER[0]], yerr=[HAND_TUNED_PAPER[1]], fmt="k*", markersize=10,
                  capsize=3, label="paper: the robot of [14] at 11 Hz")
    axes.set_xlabel("f (Hz)")
    axes.set_ylabel("S (mm)")
    axes.set_title("B_max = 10 mT, alpha1 = 30°, alpha2 = 60°")
    legend_below(figure, axes)
    figure.savefig(path)
    return path


def _learning_curves(report: MillirobotReport, path: Path, Figure) -> Path:
    """Fig. 3 and 5: one panel per robot and type that has runs; none left empty."""
    robots = sorted(report.curves)
    kinds = [k for k in TYPES if any(report.curves[r].get(k) for r in robots)]
    figure = Figure(figsize=(4 * len(robots), 3.2 * len(kinds) + 0.6), layout="constrained")
    grid = figure.subplots(len(kinds), len(robots), squeeze=False, sharey=True)
    for column, robot in enumerate(robots):
        for row, kind in enumerate(kinds):
            axes = grid[row][column]
            runs = report.curves[robot].get(kind, [])
            for number, (_, scores) in enumerate(runs, start=1):
                axes.plot(range(1, len(scores) + 1), scores, "o-", markersize=3, label=f"LR{number}")
            if not runs:
                axes.remove()  # this robot has no run of this type
                continue
            axes.set_title(f"robot {robot}, {kind}")
            axes.set_xlabel("experiment (counted from 1, as the paper does)")
            axes.set_ylabel("S (mm per step)")
            integer_ticks(axes)
    fullest = max((a for a in figure.axes), key=lambda a: len(a.lines))
    legend_below(figure, fullest)  # LR1-LR3 take the same colours in every panel
    figure.savefig(path)
    return path


def _posterior_projections(run_dir: str, path: Path, Figure) -> Path:
    """Fig. 4: the GP after the hand-tuned sets only, and after the whole prior generation."""
    from gaitctl.bo.priors import transferred_prior
    from gaitctl.core.space import ParameterSpace, SpaceSpec

    run = read_run(run_dir)
    space = ParameterSpace.from_spec(SpaceSpec.model_validate(run.state.recipe["space"]))  # the robot is not needed
    optimiser = run.state.recipe["optimiser"]
    initial = len(optimiser.get("initial", [])) * optimiser.get("initial_repeats", 1)
    planes = [({"alpha1": 30, "alpha2": 60}, ("f", "B_max")), ({"B_max": 10, "f": 2}, ("alpha2", "alpha1"))]
    figure = Figure(figsize=(10, 8), layout="constrained")
    grid = figure.subplots(2, 2)
    points = space.grid()
    sampled = run.state.completed
    for column, (trials, title) in enumerate(((initial, "hand-tuned sets only"), (None, "after prior generation"))):
        mean = transferred_prior([run_dir], space, trials=trials).at_grid
        for row, (fixed, (x_name, y_name)) in enumerate(planes):
            axes = grid[row][column]
            mask = np.ones(len(points), dtype=bool)
            for name, value in fixed.items():
                mask &= points[:, space.names.index(name)] == value
            xs, ys = points[mask, space.names.index(x_name)], points[mask, space.names.index(y_name)]
            shown = axes.tricontourf(xs, ys, mean[mask], levels=20, cmap="viridis")
            figure.colorbar(shown, ax=axes, label="posterior mean S (mm)")
            marks = [(float(r["params"][x_name]), float(r["params"][y_name]), i < initial)
                     for i, r in enumerate(sampled[: trials or len(sampled)])
                     if all(float(r["params"][n]) == float(v) for n, v in fixed.items())]
            for is_initial, colour in ((True, "lime"), (False, "yellow")):
                chosen = [(x, y) for x, y, flag in marks if flag == is_initial]
                if chosen:
                    axes.plot(*zip(*chosen), "x", color=colour, markersize=7)
            where = ", ".join(f"{n}={v}" for n, v in fixed.items())
            axes.set_title(f"{title}; {where}")
            axes.set_xlabel(space.label(x_name))
            axes.set_ylabel(space.label(y_name))
    figure.savefig(path)
    return path
