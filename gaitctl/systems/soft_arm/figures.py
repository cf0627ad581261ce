"""Drawing the soft arm report's Fig. 2, 3, 4 and 6 (data from `results`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gaitctl.report.intervals import mean_half_width, runs_label
from gaitctl.report.render import integer_ticks

from . import cpg
from .results import ArmRun, SoftArmReport, measured_lag, predicted_response


def _figure(size=(6.4, 4)):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return Figure(figsize=size, layout="constrained")


def _slug(name: str) -> str:
    """A file name part for a group "task (strategy)": both, since reuse shares its task with the
    run whose ensemble it reads."""
    task, strategy = name.rstrip(")").split(" (")
    return f"{task}_{strategy}"


def fig3(name: str, runs: list[ArmRun], out: Path) -> Path:
    figure = _figure()
    axes = figure.subplots()
    longest = max(len(r.iterations) for r in runs)
    for label, value in (("measured", lambda i: i.measured), ("predicted", lambda i: i.predicted)):
        x, mean, half = [], [], []
        for n in range(longest):
            values = [value(r.iterations[n]) for r in runs if len(r.iterations) > n and value(r.iterations[n]) is not None]
            if values:
                m, h = mean_half_width(values)
                x.append(n + 1), mean.append(m), half.append(np.nan if h is None else h)
        mean, half = np.array(mean), np.array(half)
        axes.plot(x, mean, marker="o", label=f"{label} ({'' if len(runs) == 1 else 'mean of '}{runs_label(len(runs))})")
        axes.fill_between(x, mean - half, mean + half, alpha=0.2)  # no band where one run leaves no interval
    axes.set(xlabel="bootstrapping iteration", ylabel="performance error (mm²)", yscale="log",
             title=f"Fig. 3: {name}" + (" (1 run, no interval)" if len(runs) == 1 else ", 95 % t-intervals"))
    integer_ticks(axes)
    axes.legend()
    path = out / f"soft_arm_fig3_{_slug(name)}.png"
    figure.savefig(path, dpi=120)
    return path


def fig4(name: str, runs: list[ArmRun], out: Path) -> Path:
    figure = _figure((10, 4))
    left, right = figure.subplots(1, 2)
    error, _ = runs[0].matrix()
    n = len(error)  # model and dataset of iteration c, numbered from 1 as in Fig. 3
    shown = left.imshow(np.log10(error), cmap="viridis", extent=(0.5, n + 0.5, n + 0.5, 0.5))
    figure.colorbar(shown, ax=left, label="log10 estimation error (mm²)")
    left.set(xlabel="dataset c'", ylabel="model c", title=f"{runs[0].path}")
    integer_ticks(left, y=True)
    for run in runs:
        e, d = run.matrix()
        right.scatter(d.ravel(), e.ravel(), s=8, alpha=0.6, label=f"r = {run.correlation():.2f}")
    right.set(xlabel="context difference |β^c − β^c'|² (kPa²)", ylabel="estimation error (mm²)", yscale="log",
              title=f"Fig. 4: {name}")
    right.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4))  # kPa² run to 10^5: no overlapping labels
    right.legend(fontsize=7)
    path = out / f"soft_arm_fig4_{_slug(name)}.png"
    figure.savefig(path, dpi=120)
    return path


def fig2(name: str, run: ArmRun, out: Path) -> Path:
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
        for n, colour in ((0, "tab:blue"), (2, "tab:orange")):
            grid[1, column].plot(tips[last, 1 + n], tips[last, 2 + n], color=colour, lw=0.8)
            grid[1, column].scatter(run.target[:, n], run.target[:, n + 1], color="green", marker="x")
            predicted = it.model.predict_gaits(it.gait[None])[0]
            grid[1, column].scatter(predicted[:, n], predicted[:, n + 1], color=colour, marker="^", s=14)
        grid[1, column].set(xlabel="x (mm)", ylabel="y (mm)", aspect="equal")
    figure.suptitle(f"Fig. 2: {name}, {run.path} (targets x, its model's estimation ▲)")
    path = out / f"soft_arm_fig2_{_slug(name)}.png"
    figure.savefig(path, dpi=120)
    return path


def fig6(name: str, run: ArmRun, out: Path) -> Path:
    first = run.iterations[0]
    response = predicted_response(first.model, first.gait, np.random.default_rng(0))
    lags, correlation = measured_lag(first.recording)
    figure = _figure()
    axes = figure.subplots()
    step = cpg.period() / cpg.K
    axes.bar(np.arange(cpg.K) * step, response / response.max(), width=step * 0.8, alpha=0.5,
             label="F¹ predicted response (normalised)")
    axes.plot(lags, correlation / correlation.max(), color="black", label="measured corr(|u(t)|, |y(t + lag)|)")
    axes.set(xlabel="delay (s)", ylabel="relative magnitude", title=f"Fig. 6: {name}")
    axes.legend()
    path = out / f"soft_arm_fig6_{_slug(name)}.png"
    figure.savefig(path, dpi=120)
    return path


def draw(report: SoftArmReport, out: Path) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    made = []
    for name, runs in report.by_task().items():
        made.append(fig3(name, runs, out))
        if len(runs[0].iterations) > 2:
            made.append(fig4(name, runs, out))
        made += [fig2(name, runs[0], out), fig6(name, runs[0], out)]
    return made
