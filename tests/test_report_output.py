"""What `gaitctl report` shows a reader: a table that fits 80 columns, figures that say what
they plot, and no run folded silently into a paper's numbers."""

import json
import shutil
import warnings

import numpy as np
import pytest
from conftest import BASIC, ROOT
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.report.render import fit_titles, legend_below, markdown_table

LONG = "a-rather-long-project-folder/experiments-on-the-bench"


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args], env={"COLUMNS": "80"})


@pytest.fixture
def three_runs(tmp_path, write):
    recipe = write(BASIC + "confirm: {repeats: 3}\n")
    runs = [tmp_path / LONG / "robot-2" / "seed-1", tmp_path / LONG / "robot-2" / "seed-2",
            tmp_path / LONG / "robot-3" / "seed-1"]
    for seed, run in enumerate(runs, start=1):
        assert invoke("run", recipe, "--output", run, "--seed", seed, "-q").exit_code == 0
    return runs


def test_the_default_table_fits_80_columns_in_a_pipe_without_cutting_a_cell(tmp_path, three_runs):
    result = invoke("report", tmp_path / LONG)
    assert result.exit_code == 0, result.stderr
    lines = result.stdout.splitlines()
    assert all(len(line.rstrip()) <= 80 for line in lines), max(lines, key=len)
    assert "…" not in result.stdout and "..." not in result.stdout
    title = "".join(line.strip() for line in lines[:lines.index(next(l for l in lines if l.startswith("run ")))])
    assert title.replace(" ", "").startswith(f"gaitctlreport:{tmp_path / LONG}".replace(" ", ""))  # named once
    for name in ("robot-2/seed-1", "robot-2/seed-2", "robot-3/seed-1"):
        assert any(line.startswith(name) for line in lines), name  # what tells the runs apart, whole
    data = json.loads(invoke("report", tmp_path / LONG, "--format", "json").stdout)
    for run in data["runs"]:  # each best parameter on a line of its own, with its unit
        x = run["best"]["params"]["x"]
        assert any(line.rstrip().endswith(f"x={x:.4g} mm") for line in lines), x
        assert f"{run['confirm']['mean']:.4g} ± {run['confirm']['std']:.2g}" in result.stdout


def test_a_table_of_many_parameters_and_deep_folders_breaks_no_word_or_number_at_80_columns(tmp_path):
    runs = [tmp_path / "results" / folder for folder in ("quickstart/seed-1", "other/seed-1",
                                                        "millirobot/prior-generation/robot1")]
    for run in runs:
        assert invoke("run", ROOT / "recipes/quickstart.yaml", "--output", run, "-q", "--set", "budget.trials=4",
                      "--set", "confirm.repeats=3").exit_code == 0
    result = invoke("report", tmp_path / "results")
    assert result.exit_code == 0, result.stderr
    lines = result.stdout.splitlines()
    assert all(len(line.rstrip()) <= 80 for line in lines), max(lines, key=len)
    words = {word for line in lines for word in line.split()}
    assert {"optimiser", "completed", "4/4", "random"} <= words
    for run in json.loads(invoke("report", tmp_path / "results", "--format", "json").stdout)["runs"]:
        assert f"{run['best']['score']:.4g}" in words  # a number whole on one line
        assert {f"{run['confirm']['mean']:.4g}", f"{run['confirm']['std']:.2g}", "n=3"} <= words
        for name, value in run["best"]["params"].items():
            assert any(line.rstrip().endswith(f"{name}={value:.4g}" + (" s" if name == "period" else
                                                                       " cycle" if name == "phase" else " rad"))
                       for line in lines), name
    pieces = [line.split()[0] for line in lines[lines.index(next(l for l in lines if l.startswith("run "))) + 2:]
              if not line.startswith(" ")]
    folders = {"quickstart", "other", "millirobot", "seed-1", "robot1", "prior-generation"}
    assert pieces and all(set(piece.rstrip("/").split("/")) <= folders for piece in pieces), pieces  # whole folders


def _campaign_like(tmp_path, optimisers=("nelder_mead", "random")):
    """Runs in folders named as a campaign names them: problem/optimiser/trials-N/seed-S."""
    runs = [tmp_path / "bump" / kind / "trials-4" / f"seed-{seed}" for kind in optimisers for seed in (1, 2)]
    for run in runs:
        result = invoke("run", ROOT / "recipes/quickstart.yaml", "--output", run, "-q", "--seed", run.name[-1],
                        "--set", f"optimiser={{kind: {run.parts[-3]}}}", "--set", "budget.trials=4",
                        "--set", "measure.repeats=1", "--set", "confirm.repeats=2")
        assert result.exit_code == 0, result.stderr
    return runs


def _run_column(lines):
    """The first column's text of each line under the header."""
    start = lines.index(next(line for line in lines if line.startswith("run "))) + 2
    return [line.split()[0] for line in lines[start:] if not line.startswith(" ")]


def test_names_of_optimisers_and_of_a_campaigns_folders_stay_whole_at_80_columns(tmp_path):
    _campaign_like(tmp_path)
    result = invoke("report", tmp_path / "bump")
    assert result.exit_code == 0, result.stderr
    lines = result.stdout.splitlines()
    assert all(len(line.rstrip()) <= 80 for line in lines), max(lines, key=len)
    assert "nelder_mead" in {word for line in lines for word in line.split()}  # the optimiser's name whole
    assert "nelder_" not in result.stdout.replace("nelder_mead", "")
    pieces = _run_column(lines)
    assert pieces and all(set(piece.rstrip("/").split("/")) <= {"nelder_mead", "random", "trials-4", "seed-1", "seed-2"}
                          for piece in pieces), pieces  # broken between folders, never inside one


def test_a_table_too_wide_for_the_terminal_is_wider_rather_than_cut(tmp_path):
    _campaign_like(tmp_path, optimisers=("nelder_mead",))
    result = CliRunner().invoke(app, ["report", str(tmp_path / "bump" / "nelder_mead")], env={"COLUMNS": "40"})
    assert result.exit_code == 0, result.stderr
    words = {word for line in result.stdout.splitlines() for word in line.split()}
    data = json.loads(invoke("report", tmp_path / "bump" / "nelder_mead", "--format", "json").stdout)
    for run in data["runs"]:
        x = run["best"]["params"]
        assert {"completed", "4/4", f"{run['best']['score']:.4g}", f"{run['confirm']['mean']:.4g}",
                f"{run['confirm']['std']:.2g}", "n=2", f"amplitude={x['amplitude']:.4g}"} <= words, words


def test_a_single_run_report_names_the_run_and_a_folder_report_the_folder(tmp_path, three_runs):
    def title(*paths):
        result = invoke("report", *paths)
        assert result.exit_code == 0, result.stderr
        lines = result.stdout.splitlines()
        heading = next(i for i, line in enumerate(lines) if line.startswith((" ", "run ")))
        return "".join(line.strip() for line in lines[:heading])  # the title, wrapped or not

    def named(path):
        return f"gaitctlreport:{path}".replace(" ", "")

    assert title(three_runs[0]).replace(" ", "") == named(three_runs[0])
    assert title(tmp_path / LONG / "robot-3").replace(" ", "") == named(three_runs[2])  # a folder of one run
    assert title(three_runs[0], three_runs[1]).replace(" ", "") == named(tmp_path / LONG / "robot-2")
    assert title(tmp_path / LONG).replace(" ", "") == named(tmp_path / LONG)


def test_report_out_names_figures_of_runs_that_share_a_recipe_and_leaf_folder_apart(tmp_path, three_runs):
    result = invoke("report", tmp_path / LONG, "--out", tmp_path / "out")
    assert result.exit_code == 0, result.stderr
    curves = sorted(p.name for p in (tmp_path / "out").glob("*learning-curve.png"))
    assert curves == ["basic-robot-2-seed-1-learning-curve.png", "basic-robot-2-seed-2-learning-curve.png",
                      "basic-robot-3-seed-1-learning-curve.png"]


def _figures(monkeypatch) -> list[Figure]:
    saved = []
    original = Figure.savefig

    def keep(self, *args, **kwargs):
        saved.append(self)
        return original(self, *args, **kwargs)
    monkeypatch.setattr(Figure, "savefig", keep)
    return saved


def _legend_covers_data(figure: Figure) -> list[str]:
    """Legends drawn over a data point of any axes of the figure."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(figure).get_renderer()
    figure.draw(renderer)
    legends = [*figure.legends, *(a.get_legend() for a in figure.axes if a.get_legend())]
    covered = []
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for axes in figure.axes:
            for line in axes.lines:
                for x, y in axes.transData.transform(line.get_xydata()):
                    if box.contains(x, y):
                        covered.append(f"{axes.get_title()}: {line.get_label()}")
    return covered


def _legends_cut(figure: Figure) -> list[str]:
    """Legends that reach past the figure's edges, as saved (their labels cut off)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(figure).get_renderer()
    figure.draw(renderer)
    legends = [*figure.legends, *(a.get_legend() for a in figure.axes if a.get_legend())]
    width, height = figure.bbox.width, figure.bbox.height
    return [" / ".join(t.get_text() for t in legend.get_texts()) for legend in legends
            if not (box := legend.get_window_extent(renderer)).x0 >= -0.5 or box.x1 > width + 0.5
            or box.y0 < -0.5 or box.y1 > height + 0.5]


@pytest.mark.filterwarnings("error")
def test_learning_curve_has_units_integer_trials_the_confirmation_and_a_legend_off_the_data(
        tmp_path, three_runs, monkeypatch):
    figures = _figures(monkeypatch)
    assert invoke("report", three_runs[0]).exit_code == 0
    (figure,) = figures
    (axes,) = figure.axes
    assert axes.get_xlabel() == "trial (numbered from 0, as in the log)"
    assert isinstance(axes.xaxis.get_major_locator(), MaxNLocator)
    assert all(float(t).is_integer() for t in axes.get_xticks())
    (best,) = [line for line in axes.get_lines() if line.get_label() == "best so far"]
    assert best.get_drawstyle() == "steps-post"  # it holds until a better trial: no slope between two
    confirm = json.loads(invoke("report", three_runs[0], "--format", "json").stdout)["runs"][0]["confirm"]
    bars = [c for c in axes.containers if hasattr(c, "has_yerr") and c.has_yerr]
    assert len(bars) == 1
    (x, y), = bars[0].lines[0].get_xydata()
    assert y == pytest.approx(confirm["mean"])
    low, high = bars[0].lines[2][0].get_segments()[0][:, 1]
    assert (high - low) / 2 == pytest.approx(confirm["std"])
    assert not _legend_covers_data(figure)


def test_a_legend_of_long_labels_takes_fewer_columns_and_stays_inside_the_figure():
    figure = Figure(figsize=(6, 4.4), layout="constrained")
    axes = figure.subplots()
    for k, label in enumerate(("no prior", "prior", "hand-tuned set (10 mT, 11 Hz, 30°, 60°) on the best replica here",
                               "paper's S_best: the robot of [14], 1.57 mm")):
        axes.plot([0, 1], [k, k + 1], label=label)
    legend_below(figure, axes)
    assert not _legends_cut(figure)
    (legend,) = figure.legends
    assert 1 <= legend._ncols < 3 and len(legend.get_texts()) == 4  # every label, in fewer columns than asked
    short = Figure(figsize=(6, 4.4), layout="constrained")
    short_axes = short.subplots()
    for k in range(4):
        short_axes.plot([0, 1], [k, k], label=f"robot {k}")
    legend_below(short, short_axes)
    assert short.legends[0]._ncols == 3  # short labels keep the columns asked for


def _titles_cut(figure: Figure) -> list[str]:
    """Titles that reach past the figure's left or right edge, as saved."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(figure).get_renderer()
    figure.draw(renderer)
    titles = [a.title for a in figure.axes] + ([figure._suptitle] if figure._suptitle else [])
    return [t.get_text() for t in titles
            if t.get_text() and ((box := t.get_window_extent(renderer)).x0 < -0.5 or box.x1 > figure.bbox.width + 0.5)]


def test_a_title_wider_than_its_figure_is_broken_at_spaces_and_kept_whole():
    figure = Figure(figsize=(6.4, 4), layout="constrained")
    axes = figure.subplots()
    axes.plot([0, 1], [0, 1])
    long = "Fig. 3: reach-1 (select-last-three, ensemble (mlp) + trust_region support), median and IQR"
    axes.set_title(long)
    figure.suptitle("Fig. 7: a reach run's ensemble reused for new targets (select-last-three, ensemble (mlp) "
                    "+ trust_region support)")
    fit_titles(figure)
    assert not _titles_cut(figure)
    assert "\n" in axes.get_title() and axes.get_title().replace("\n", " ") == long  # every word, in order
    short = Figure(figsize=(6.4, 4), layout="constrained")
    short.subplots().set_title("learned policy")
    fit_titles(short)
    assert short.axes[0].get_title() == "learned policy"


def test_a_markdown_cell_holding_a_bar_keeps_the_rows_cells():
    import re

    lines = markdown_table(["claim", "measured", "met"], [["no slip", "learned: max |F_t|/N 0.80", "no"]])
    cells = [re.split(r"(?<!\\)\|", line)[1:-1] for line in lines]
    assert [len(c) for c in cells] == [3, 3, 3]  # an unescaped "|" would split the measurement in three
    assert cells[2][1].strip() == "learned: max \\|F_t\\|/N 0.80"


def _millirobot_runs(tmp_path, seeds):
    for folder in ("recipes", "hardware_profiles"):
        shutil.copytree(ROOT / folder, tmp_path / folder, symlinks=True)
    for seed in seeds:
        result = invoke("run", tmp_path / "recipes/millirobot/no_prior_robot1.yaml", "--seed", seed,
                        "--output", tmp_path / f"results/millirobot/no-prior/robot1/seed-{seed}", "-q",
                        "--set", "budget.trials=3", "--set", "confirm.repeats=2",
                        "--set", "optimiser.noise_variance=0.05")
        assert result.exit_code == 0, result.stderr


@pytest.mark.filterwarnings("error")
def test_millirobot_figures_have_no_empty_panels_warnings_or_legends_over_data(tmp_path, monkeypatch):
    _millirobot_runs(tmp_path, seeds=(1, 2))
    figures = _figures(monkeypatch)
    result = invoke("report", tmp_path / "results/millirobot", "--out", tmp_path / "out")
    assert result.exit_code == 0, result.stderr
    curves = next(f for f in figures if any("no prior" in a.get_title() for a in f.axes))
    assert [a.get_title() for a in curves.axes] == ["robot 1, no prior"]  # no panel for the absent type
    assert all(a.lines for f in figures for a in f.axes if not a.images and not a.collections)
    bars = [c for f in figures for a in f.axes for c in a.containers if hasattr(c, "patches")]
    assert bars and all(any(np.isfinite(p.get_height()) for p in c.patches) for c in bars)  # no bar of nothing
    for figure in figures:
        assert not _legend_covers_data(figure), [a.get_title() for a in figure.axes]
        assert not _legends_cut(figure), _legends_cut(figure)
        for axes in figure.axes:
            assert axes.get_ylabel(), axes.get_title()


def test_figures_are_named_as_the_runs_were_relative_or_absolute(tmp_path, monkeypatch):
    _millirobot_runs(tmp_path, seeds=(1,))
    monkeypatch.chdir(tmp_path)
    for given in ("results/millirobot", tmp_path / "results/millirobot"):
        result = invoke("report", given)
        assert result.exit_code == 0, result.stderr
        figures = result.stderr.removeprefix("figures: ").strip().split(", ")
        assert any(f.endswith("fig7_p_lr.png") for f in figures) and any("learning-curve" in f for f in figures)
        assert all(f.startswith(str(given)) for f in figures), figures


def test_a_paper_report_needs_no_hardware_profile_so_it_runs_from_any_folder(tmp_path, monkeypatch):
    run_dir = tmp_path / "results/millirobot/prior-generation/robot1"
    result = invoke("run", ROOT / "recipes/millirobot/prior_generation.yaml", "--output", run_dir, "-q",
                    "--set", "optimiser.initial_repeats=1", "--set", "optimiser.noise_variance=0.05",
                    "--set", "budget.trials=10")  # from the checkout, where its profile is
    assert result.exit_code == 0, result.stderr
    monkeypatch.chdir(tmp_path)  # elsewhere: the logged profile path leads nowhere, and a report needs none
    result = invoke("report", tmp_path / "results/millirobot", "--out", tmp_path / "out")
    assert result.exit_code == 0, result.stderr
    assert (tmp_path / "out" / "fig4_gp_projections.png").exists()


@pytest.mark.filterwarnings("error")
def test_quadratot_figures_have_units_and_legends_off_the_data(tmp_path, monkeypatch):
    logs = [str(ROOT / "tests/data/quadratot_logs" / f"log_{s}_a.txt") for s in ("random", "uniform", "linear_regression")]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the import warns about the logs' own quirks
        assert invoke("import", "quadratot", *logs, "--output", tmp_path / "real").exit_code == 0
    figures = _figures(monkeypatch)
    assert invoke("report", tmp_path / "real", "--out", tmp_path / "out").exit_code == 0
    labelled = [a for f in figures for a in f.axes]
    assert any("body lengths/min" in a.get_ylabel() for a in labelled)
    for figure in figures:
        assert not _legend_covers_data(figure), [a.get_title() for a in figure.axes]


def test_every_seed_of_a_learning_experiment_is_pooled_and_another_experiment_listed_apart(tmp_path):
    _millirobot_runs(tmp_path, seeds=(1, 9))
    result = invoke("run", tmp_path / "recipes/millirobot/no_prior_robot1.yaml", "--seed", 2, "-q",
                    "--output", tmp_path / "results/millirobot/no-prior/robot1/longer", "--set", "budget.trials=4",
                    "--set", "confirm.repeats=2", "--set", "optimiser.noise_variance=0.05")
    assert result.exit_code == 0, result.stderr
    result = invoke("report", tmp_path / "results/millirobot", "--format", "json")
    assert result.exit_code == 0, result.stderr
    data = json.loads(result.stdout)
    assert len(data["runs"]) == 3  # all in the run table
    paper = data["millirobot"]
    assert paper["p_lr"]["1"]["no prior"]["n"] == 6  # seeds 1 and 9, three trials each; not the 4-trial run
    (excluded,) = paper["excluded"]
    assert excluded["run"].endswith("longer") and "other budget than" in excluded["reason"]
    assert excluded["reason"].endswith("seed-1")
    table = invoke("report", tmp_path / "results/millirobot").stdout
    assert "not in these tables" in table and "longer" in table
    gain = invoke("report", tmp_path / "results/millirobot", "--format", "md").stdout.split("## P_LR gain")[1]
    assert "| robot | runs |" not in gain and "None yet" in gain  # no runs with the prior: no empty table


def _arm_run(path, errors):
    from gaitctl.systems.soft_arm import results as soft_arm

    iterations = [soft_arm.Iteration(t, None, measured, predicted, None, {}, [])
                  for t, (measured, predicted) in enumerate(errors)]
    return soft_arm.ArmRun(path, "reach", "select-last-three", np.empty(0), iterations)


def test_a_soft_arm_report_of_one_run_has_no_band_and_counts_iterations_whole(tmp_path, monkeypatch):
    from gaitctl.systems.soft_arm import figures as soft_arm_figures
    from gaitctl.systems.soft_arm import report as soft_arm
    from gaitctl.systems.soft_arm import results

    one = results.SoftArmReport([_arm_run("seed-1", [(56137.0, None), (2650.0, 13000.0)])])
    text = soft_arm.markdown(one)
    row = next(line for line in text.splitlines() if line.startswith("| ensemble (mlp) |"))
    assert "| 2 | 2650 [2650-2650] |" in row and "| 1 |" in row  # the row's own last iteration, then its error
    assert results.summary(one)["reach (select-last-three)"]["ensemble (mlp)"]["last"] == (2650.0, 2650.0, 2650.0)
    figures = _figures(monkeypatch)
    group = results.Group("reach", "select-last-three", "ensemble (mlp)")
    soft_arm_figures.fig3(group, one.runs, tmp_path)
    (axes,) = figures[0].axes
    assert axes.get_legend_handles_labels()[1] == ["measured (1 run)", "predicted (1 run)"]
    assert all(float(t).is_integer() for t in axes.get_xticks())
    two = results.SoftArmReport([*one.runs, _arm_run("seed-2", [(50000.0, None), (2750.0, 12000.0)])])
    assert "| 2700 [2675-2725] |" in soft_arm.markdown(two)
    soft_arm_figures.fig3(group, two.runs, tmp_path)
    assert figures[1].axes[0].get_legend_handles_labels()[1][0] == "measured (median of 2 runs)"
    long = results.Group("reach", "select-last-three", "ensemble (mlp) + trust_region support")
    soft_arm_figures.fig3(long, two.runs, tmp_path)
    assert not _titles_cut(figures[2])  # a long group name stays inside the figure


def test_an_interval_of_one_run_says_there_is_none():
    from gaitctl.report.intervals import format_interval, format_plus_minus, mean_ci, mean_half_width

    assert format_interval(*mean_ci([0.52])) == "0.52 (no interval)"
    assert format_plus_minus(*mean_half_width([2650.0]), "{:.0f}") == "2650 (1 run, no interval)"
    assert format_interval(*mean_ci([1.0, 2.0, 3.0])) == "2.00 [-0.48, 4.48]"


def test_a_papers_tables_in_the_terminal_name_runs_as_the_summary_table_does(tmp_path):
    # deep folders would be cut to their shared first letters in a terminal table; each run's
    # cell shows its short name instead (the title names the folder they share)
    from test_biped_runs import RECIPE

    terrain = RECIPE.replace("start_roll_velocity: 0.5}", "start_roll_velocity: 0.5, terrain_changes: "
                             "[{from_step: 3, lateral_slope: 0.02}]}")
    (tmp_path / "terrain.yaml").write_text(terrain % ("", 6))
    runs = [tmp_path / LONG / name / "seed-5" for name in ("first", "second")]
    for run in runs:
        assert invoke("run", tmp_path / "terrain.yaml", "--output", run, "-q").exit_code == 0
    result = CliRunner().invoke(app, ["report", *map(str, runs)], env={"COLUMNS": "120"})
    assert result.exit_code == 0, result.output
    assert "Terrain change" in result.output and "…" not in result.output
    assert " first/seed-5 " in result.output and " second/seed-5 " in result.output
    # and the tables beside the runs, which no figure made the folder for, are written
    assert "| " + str(runs[0]) + " |" in (tmp_path / LONG / "report" / "biped.md").read_text()
