"""Drawing the soft arm report's Fig. 2-7 and the variants side by side (data from `results`)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from gaitctl.report.intervals import runs_label
from gaitctl.report.render import fit_titles, integer_ticks

from . import cpg
from .results import BASELINE, ArmRun, Group, SoftArmReport, measured_lag, predicted_response, quartiles


def _figure(size=(6.4, 4)):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return Figure(figsize=size, layout="constrained")


def _slug(group: Group) -> str:
    """A file name part: task and strategy (reuse shares its task with the run it reads), and
    the variant when it is not the paper's, so no figure overwrites another's."""
    parts = [group.task, group.strategy] + ([] if group.variant == BASELINE else [group.variant])
    return "_".join(map(_part, parts))


def _part(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "-", text).strip("-")


def file_name(figure: str, group: Group) -> str:
    """The file `draw` writes a group's figure to: "fig2", "fig3", "fig4", "fig6" per group,
    "variants" per task and strategy, "fig5_reach" and "fig7_reuse" per variant."""
    if figure in ("fig5_reach", "fig7_reuse"):
        return f"soft_arm_{figure}{'' if group.variant == BASELINE else '_' + _part(group.variant)}.png"
    if figure == "variants":
        group = Group(group.task, group.strategy, BASELINE)
    return f"soft_arm_{figure}_{_slug(group)}.png"


def _noted(title: str, run: ArmRun) -> str:
    """A title with what of the run could not be read on a line of its own."""
    return f"{title}\n({run.caveat()})" if run.caveat() else title


def _save(figure, path: Path) -> None:
    fit_titles(figure)  # titles carry a group's name and strategy, which can be long
    figure.savefig(path, dpi=120)


def _quartile_bands(runs: list[ArmRun], value) -> tuple[list[int], np.ndarray]:
    """Iterations (from 1) and their median, 25th and 75th percentile over the runs that have one."""
    x, rows = [], []
    for n in range(max(len(r.iterations) for r in runs)):
        values = [value(r.iterations[n]) for r in runs if len(r.iterations) > n and value(r.iterations[n]) is not None]
        if values:
            x.append(n + 1), rows.append(quartiles(values))
    return x, np.array(rows).reshape(-1, 3)


def fig3(group: Group, runs: list[ArmRun], out: Path) -> Path:
    figure = _figure()
    axes = figure.subplots()
    for label, value in (("measured", lambda i: i.measured), ("predicted", lambda i: i.predicted)):
        x, q = _quartile_bands(runs, value)
        if not x:
            continue
        axes.plot(x, q[:, 0], marker="o", label=f"{label} ({'' if len(runs) == 1 else 'median of '}{runs_label(len(runs))})")
        if len(runs) > 1:
            axes.fill_between(x, q[:, 1], q[:, 2], alpha=0.2)
    references = [r.reference_error for r in runs if r.reference_error is not None]
    if references:
        axes.axhline(np.median(references), color="black", ls="--", lw=0.8,
                     label=f"static reach point ({np.median(references):.0f} mm²)")
    axes.set(xlabel="bootstrapping iteration", ylabel="performance error (mm²)", yscale="log",
             title=f"Fig. 3: {group.name}" + ("" if len(runs) == 1 else ", median and IQR"))
    integer_ticks(axes)
    axes.legend(fontsize=8)
    path = out / file_name("fig3", group)
    _save(figure, path)
    return path


def variants_figure(task: str, strategy: str, variants: dict[str, list[ArmRun]], out: Path) -> Path:
    """Each variant's measured error per iteration, median and IQR over its runs, on one axis."""
    figure = _figure()
    axes = figure.subplots()
    for name, runs in variants.items():
        x, q = _quartile_bands(runs, lambda i: i.measured)
        line, = axes.plot(x, q[:, 0], marker="o", ms=3, label=f"{name} ({runs_label(len(runs))})")
        axes.fill_between(x, q[:, 1], q[:, 2], alpha=0.15, color=line.get_color())
    axes.set(xlabel="bootstrapping iteration", ylabel="measured performance error (mm²)", yscale="log",
             title=f"{task} ({strategy}): forward-model variants, median and IQR")
    integer_ticks(axes)
    axes.legend(fontsize=7)
    path = out / file_name("variants", Group(task, strategy, BASELINE))
    _save(figure, path)
    return path


def fig4(group: Group, runs: list[ArmRun], out: Path) -> Path:
    figure = _figure((10, 4))
    left, right = figure.subplots(1, 2)
    error, _ = runs[0].matrix()
    n = len(error)  # model and dataset of iteration c, numbered from 1 as in Fig. 3 (a reuse's reused ones first)
    shown = left.imshow(np.log10(error), cmap="viridis", extent=(0.5, n + 0.5, n + 0.5, 0.5))
    figure.colorbar(shown, ax=left, label="log10 estimation error (mm²)")
    left.set(xlabel="dataset c'", ylabel="model c", title=_noted(f"{runs[0].path}", runs[0]))
    integer_ticks(left, y=True)
    for run in runs:
        e, d = run.matrix()
        right.scatter(d.ravel(), e.ravel(), s=8, alpha=0.6,
                      label=f"r = {run.correlation():.2f}" + (" (own models only)" if run.reused_problem else ""))
    right.set(xlabel="context difference |β^c − β^c'|² (kPa²)", ylabel="estimation error (mm²)", yscale="log",
              title=f"Fig. 4: {group.name}")
    right.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))  # kPa² run to 10^5: no overlapping labels
    right.legend(fontsize=7)
    path = out / file_name("fig4", group)
    _save(figure, path)
    return path


def _numbered(axes, points: np.ndarray, colour: str, offset: float = 3.0) -> None:
    """Phase numerals 1..K beside the K points (rows with a NaN are free outputs: none)."""
    for k, (x, y) in enumerate(points, start=1):
        if np.isfinite(x) and np.isfinite(y):
            axes.annotate(str(k), (x, y), xytext=(offset, offset), textcoords="offset points", fontsize=6, color=colour)


def fig2(group: Group, run: ArmRun, out: Path) -> Path:
    synthesised = run.iterations[1:] or run.iterations
    chosen = {"early": synthesised[0], "best": min(run.iterations, key=lambda i: i.measured), "last": run.iterations[-1]}
    figure = _figure((12, 7))
    grid = figure.subplots(2, 3)
    for column, (label, it) in enumerate(chosen.items()):
        commands, tips = it.recording["commands"], it.recording["tips"]
        shown = tips[:, 0] <= 5 * cpg.period()
        grid[0, column].plot(commands[shown, 0], commands[shown, 2:])
        for start in np.arange(0, 5 * cpg.period(), cpg.period()):
            grid[0, column].axvline(start, color="red", lw=0.6)
        grid[0, column].set(title=f"{label}: iteration {it.trial + 1}, error {it.measured:.0f} mm²", xlabel="t (s)",
                            ylabel="command (kPa)")
        last = (tips[:, 0] > 3 * cpg.period()) & shown
        estimates = [m.predict_gaits(it.gait[None])[0] for m in run.synthesising_models(it)]
        for n, colour in ((0, "tab:blue"), (2, "tab:orange")):
            axes = grid[1, column]
            axes.plot(tips[last, 1 + n], tips[last, 2 + n], color=colour, lw=0.8)
            axes.scatter(run.target[:, n], run.target[:, n + 1], color="green", marker="x")
            _numbered(axes, run.target[:, n:n + 2], "green")
            at = np.stack([run.phase_points(it, k)[0, n:n + 2] for k in range(1, cpg.K + 1)])  # first measured cycle
            axes.scatter(at[:, 0], at[:, 1], color=colour, s=10)
            _numbered(axes, at, colour, -8.0)
            for estimate in estimates:
                axes.scatter(estimate[:, n], estimate[:, n + 1], color=colour, marker="^", s=14, alpha=0.7)
        grid[1, column].set(xlabel="x (mm)", ylabel="y (mm)", aspect="equal",
                            title=f"▲ the {len(estimates)} model(s) that chose it" if estimates else "beta = 0: no model")
    figure.suptitle(_noted(f"Fig. 2: {group.name}, seed {run.seed} (targets ×, tips at the phases ●, numbered)", run),
                    fontsize=10)
    path = out / file_name("fig2", group)
    _save(figure, path)
    return path


def fig5_right(groups: dict[Group, list[ArmRun]], out: Path) -> Path:
    """Per reach point (one run each, the groups of one variant): the distal tip at the reach
    phase per iteration, moving beyond the static reach point; the final trajectory in blue."""
    figure = _figure((4.2 * len(groups), 4.2))
    for axes, (group, runs) in zip(np.atleast_1d(figure.subplots(1, len(groups))), groups.items()):
        run = runs[0]
        points = np.array([run.phase_points(it).mean(axis=0)[2:] for it in run.iterations])
        shown = axes.scatter(points[:, 0], points[:, 1], c=np.arange(1, len(points) + 1), cmap="viridis", s=16, zorder=3,
                             label=f"Φ_{run.reach_phase} per iteration")
        axes.plot(points[:, 0], points[:, 1], color="grey", lw=0.5)
        tips = run.iterations[-1].recording["tips"]
        final = (tips[:, 0] > run.settle_cycles * cpg.period()) & (tips[:, 0] <= (run.settle_cycles + 1) * cpg.period())
        axes.plot(tips[final, 3], tips[final, 4], color="tab:blue", lw=1.0, label="final trajectory")
        target = run.target[run.reach_phase - 1, 2:]
        axes.scatter(*target, marker="x", color="green", s=60, label="target", zorder=4)
        if run.reference_point is not None:
            axes.scatter(*run.reference_point, marker="s", facecolor="none", color="black", s=50,
                         label="static reference", zorder=4)
        integer_ticks(figure.colorbar(shown, ax=axes, label="iteration").ax, y=True)
        axes.set(xlabel="x (mm)", ylabel="y (mm)", aspect="equal", title=f"{group.task}, seed {run.seed}")
        axes.legend(fontsize=7)
    figure.suptitle(f"Fig. 5 (right): the distal tip at Φ_{run.reach_phase} per iteration ({group.variant})",
                    fontsize=10)
    path = out / file_name("fig5_reach", group)
    _save(figure, path)
    return path


def fig7(groups: dict[Group, list[ArmRun]], out: Path) -> Path:
    """Per reuse set-up (one run each, the groups of one variant): the target and the
    trajectories its synthesised gaits played."""
    figure = _figure((4.2 * len(groups), 4.2))
    for axes, (group, runs) in zip(np.atleast_1d(figure.subplots(1, len(groups))), groups.items()):
        run = runs[0]
        synthesised = run.iterations[1:] or run.iterations
        for n, it in enumerate(synthesised, start=2 if len(run.iterations) > 1 else 1):
            tips = it.recording["tips"]
            cycle = (tips[:, 0] > run.settle_cycles * cpg.period()) & (tips[:, 0] <= (run.settle_cycles + 1) * cpg.period())
            axes.plot(tips[cycle, 3], tips[cycle, 4], lw=1.0, label=f"iteration {n}: {it.measured:.0f} mm²")
            axes.scatter(*run.phase_points(it).mean(axis=0)[2:], s=14)
        axes.scatter(*run.target[run.reach_phase - 1, 2:], marker="x", color="green", s=60, label="target")
        title = f"{group.task}, seed {run.seed}" + (f"\nreusing {run.reused_path}" if run.reused_path else "")
        axes.set(xlabel="x (mm)", ylabel="y (mm)", aspect="equal", title=_noted(title, run))
        axes.legend(fontsize=7)
    figure.suptitle(f"Fig. 7: a reach run's ensemble reused for new targets ({group.variant})", fontsize=10)
    path = out / file_name("fig7_reuse", group)
    _save(figure, path)
    return path


def fig6(group: Group, run: ArmRun, out: Path) -> Path:
    first = run.iterations[0]
    response = predicted_response(first.model, first.gait, np.random.default_rng(0))
    lags, correlation = measured_lag(first.recording)
    figure = _figure()
    axes = figure.subplots()
    step = cpg.period() / cpg.K
    axes.bar(np.arange(cpg.K) * step, response / response.max(), width=step * 0.8, alpha=0.5,
             label="F¹ predicted response (normalised)")
    axes.plot(lags, correlation / correlation.max(), color="black", label="measured corr(|u(t)|, |y(t + lag)|)")
    axes.set(xlabel="delay (s)", ylabel="relative magnitude", title=f"Fig. 6: {group.name}")
    axes.legend()
    path = out / file_name("fig6", group)
    _save(figure, path)
    return path


def draw(report: SoftArmReport, out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    made = []
    groups = report.groups()
    for group, runs in groups.items():
        made.append(fig3(group, runs, out))
        if len(runs[0].ensemble()) > 2:
            made.append(fig4(group, runs, out))
        made += [fig2(group, runs[0], out), fig6(group, runs[0], out)]
    for (task, strategy), variants in report.by_task().items():
        if len(variants) > 1:
            made.append(variants_figure(task, strategy, variants, out))
    for variant in dict.fromkeys(g.variant for g in groups):  # Fig. 5 and 7 per variant, the reach points side by side
        reach = {g: r for g, r in sorted(groups.items(), key=lambda item: item[0].task)
                 if g.variant == variant and g.strategy == "select-last-three" and g.task.startswith("reach-")}
        if reach:
            made.append(fig5_right(reach, out))
        reuse = {g: r for g, r in groups.items()
                 if g.variant == variant and g.strategy == "select-competent-three" and g.task.startswith("reach")}
        if reuse:
            made.append(fig7(reuse, out))
    return made
