"""Campaign reports and `report --compare` on runs whose best-so-far values are known in advance."""

import csv
import io
import json
import shutil
import textwrap

import numpy as np
import pytest
from scipy.stats import mannwhitneyu
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.recipe import load_recipe
from gaitctl.runs.runner import run

RECIPE = """
name: scripted
robot: {kind: function, target: "helpers:Scripted"}
space:
  dimensions:
    x: {low: 0, high: 1}
    y: {low: 0, high: 1}
optimiser: {kind: random}
budget: {trials: 4}
"""

# trial scores of seeds 0, 1 and 2; best so far of random: [.1 .5 .5 .5] [.2 .2 .9 .9] [.4 .4 .4 .6]
TABLES = {"random": [[0.1, 0.5, 0.3, 0.2], [0.2, 0.2, 0.9, 0.1], [0.4, 0.1, 0.1, 0.6]],
          "nelder_mead": [[1.0, 0.2, 0.3, 0.4], [0.7, 0.8, 0.1, 0.1], [0.3, 0.3, 0.3, 0.95]]}
LABELS = {"random": "rs", "nelder_mead": "nm"}
MEDIAN_CURVE = {"random": [0.2, 0.4, 0.5, 0.6], "nelder_mead": [0.7, 0.8, 0.8, 0.95]}
FINALS = {"random": [0.5, 0.9, 0.6], "nelder_mead": [1.0, 0.8, 0.95]}


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    """A campaign's folder made run by run, with the manifest `campaign run` writes."""
    folder = tmp_path_factory.mktemp("campaign")
    recipe = folder / "scripted.yaml"
    recipe.write_text(textwrap.dedent(RECIPE).lstrip())
    entries = []
    for kind, table in TABLES.items():
        for seed in range(3):
            where = f"scripted/{LABELS[kind]}/seed-{seed}"
            optimiser = {"kind": kind, **({"patience": None} if kind == "nelder_mead" else {})}
            run(load_recipe(recipe, {"optimiser": optimiser, "seed": seed, "robot.arguments": {"table": table}}),
                folder / where)
            entries.append({"run": where, "problem": "scripted", "optimiser": LABELS[kind], "seed": seed,
                            "budget": 4, "variant": None, "optimum": 1.0})
    (folder / "campaign.json").write_text(json.dumps({"campaign": "scripted", "runs": entries}))
    return folder


def rows_of(text):
    return list(csv.DictReader(io.StringIO(text)))


def test_campaign_report_writes_md_csv_latex_and_png_with_the_medians_of_the_runs(root):
    result = CliRunner().invoke(app, ["campaign", "report", str(root), "--format", "csv"])
    assert result.exit_code == 0, result.output
    ranks = {r["optimiser"]: r for r in rows_of(result.stdout)}
    assert list(ranks) == ["nm", "rs"]  # best mean rank first
    for kind, label in LABELS.items():
        row = ranks[label]
        finals = np.array(FINALS[kind])
        assert float(row["median_best"]) == pytest.approx(np.median(finals))
        assert (float(row["q25_best"]), float(row["q75_best"])) == pytest.approx(tuple(np.percentile(finals, [25, 75])))
        assert float(row["median_regret_of_measured_best"]) == pytest.approx(np.median(1.0 - finals))
        assert float(row["median_p_lr"]) == pytest.approx(np.median([np.mean(s) for s in TABLES[kind]]))
    assert float(ranks["nm"]["mean_rank"]) == pytest.approx((1 + 2 + 4) / 3)
    assert float(ranks["rs"]["mean_rank"]) == pytest.approx((3 + 5 + 6) / 3)
    folder = root / "report"
    curves = rows_of((folder / "curves.csv").read_text())
    for kind, label in LABELS.items():
        assert [float(r["median"]) for r in curves if r["optimiser"] == label] == pytest.approx(MEDIAN_CURVE[kind])
    assert (folder / "ranks.csv").read_text() == result.stdout
    markdown = (folder / "comparison.md").read_text()
    assert "| scripted | 4 | rs | 3 | 0.6 | 0.55 .. 0.75 | 0.4 | 0.3 | 4.67 |" in markdown
    assert "| problem | trials | rs | nm |\n|---|---|---|---|\n| scripted | 4 | 0.6 | **0.95** |\n" in markdown
    latex = (folder / "comparison.tex").read_text()
    assert r"scripted & 4 & nm & 3 & 0.95 & 0.875--0.975 & 0.05 & 0.4625 & 2.33 \\" in latex
    assert latex.count(r"\begin{tabular}") == 2
    assert (folder / "scripted.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_mann_whitney_p_values_are_scipys_on_the_same_arrays(root):
    result = CliRunner().invoke(app, ["campaign", "report", str(root), "--out", str(root / "elsewhere")])
    assert result.exit_code == 0, result.output
    (pair,) = rows_of((root / "elsewhere" / "pairs.csv").read_text())
    first = "random" if pair["optimiser_a"] == "rs" else "nelder_mead"
    expected = mannwhitneyu(FINALS[first], FINALS["nelder_mead" if first == "random" else "random"],
                            alternative="two-sided")
    assert (float(pair["u"]), float(pair["p"])) == (float(expected.statistic), float(expected.pvalue))
    assert f"{expected.pvalue:.3g}" in result.stdout


def test_report_compare_groups_any_runs_by_problem_and_optimiser(root, tmp_path):
    inside = [str(p) for p in sorted((root / "scripted").glob("*/seed-*"))]
    labelled = CliRunner().invoke(app, ["report", *inside, "--compare", "--format", "csv", "--out", str(tmp_path)])
    assert {r["optimiser"] for r in rows_of(labelled.stdout)} == {"rs", "nm"}  # as the campaign's manifest names them
    shutil.copytree(root / "scripted", tmp_path / "loose")
    runs = [str(p) for p in sorted((tmp_path / "loose").glob("*/seed-*"))]
    result = CliRunner().invoke(app, ["report", *runs, "--compare", "--format", "csv", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    ranks = {r["optimiser"]: r for r in rows_of(result.stdout)}
    assert set(ranks) == {"random", "nelder_mead"}  # labelled by their logs: the optimisers' kinds
    assert float(ranks["random"]["median_best"]) == pytest.approx(0.6)
    assert float(ranks["nelder_mead"]["median_best"]) == pytest.approx(0.95)
    assert ranks["random"]["median_regret_of_measured_best"] == ""  # no optimum is known outside a campaign
    assert sorted(p.name for p in tmp_path.iterdir()) == ["comparison.md", "comparison.tex", "curves.csv", "loose",
                                                         "pairs.csv", "ranks.csv", "scripted.png"]


def test_at_compares_every_run_after_its_first_n_evaluations(root, tmp_path):
    result = CliRunner().invoke(app, ["campaign", "report", str(root), "--format", "csv", "--at", "2,4",
                                      "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    rows = {(r["trials"], r["optimiser"]): r for r in rows_of(result.stdout)}
    assert sorted(rows) == [("2", "nm"), ("2", "rs"), ("4", "nm"), ("4", "rs")]
    for kind, label in LABELS.items():  # best after two trials of each seed
        after_two = [max(scores[:2]) for scores in TABLES[kind]]
        assert float(rows[("2", label)]["median_best"]) == pytest.approx(np.median(after_two))
        assert float(rows[("2", label)]["median_p_lr"]) == pytest.approx(np.median([np.mean(s[:2]) for s in TABLES[kind]]))
        assert float(rows[("4", label)]["median_best"]) == pytest.approx(np.median(FINALS[kind]))
    runs = [str(p) for p in sorted((root / "scripted").glob("*/seed-*"))]
    compared = CliRunner().invoke(app, ["report", *runs, "--compare", "--at", "2", "--format", "csv", "--out", str(tmp_path)])
    assert {r["trials"] for r in rows_of(compared.stdout)} == {"2"}
    bad = CliRunner().invoke(app, ["campaign", "report", str(root), "--at", "20,x"])
    assert bad.exit_code == 2 and "--at '20,x'" in bad.stderr
    assert CliRunner().invoke(app, ["report", *runs, "--at", "2"]).exit_code == 2  # --at goes with --compare


def test_at_beyond_every_run_is_refused_and_the_last_report_is_kept(root, tmp_path):
    out = tmp_path / "report"
    assert CliRunner().invoke(app, ["campaign", "report", str(root), "--out", str(out)]).exit_code == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    result = CliRunner().invoke(app, ["campaign", "report", str(root), "--at", "100", "--out", str(out)])
    assert result.exit_code == 2 and f"--at 100: no run of {root} has 100 evaluations to compare (their budgets: 4)" \
        in result.stderr and "nothing was written" in result.stderr, result.output
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_report_compare_keeps_two_configurations_of_one_kind_apart(root, tmp_path):
    recipe = root / "scripted.yaml"
    for step in (0.1, 0.5):
        for seed in range(2):
            optimiser = {"kind": "nelder_mead", "patience": None, "initial_step": step}
            run(load_recipe(recipe, {"optimiser": optimiser, "seed": seed,
                                     "robot.arguments": {"table": TABLES["nelder_mead"]}}),
                tmp_path / f"nm-{step}" / f"seed-{seed}")
    runs = [str(p) for p in sorted(tmp_path.glob("nm-*/seed-*"))]
    result = CliRunner().invoke(app, ["report", *runs, "--compare", "--format", "csv", "--out", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    ranks = {r["optimiser"]: r["runs"] for r in rows_of(result.stdout)}
    assert ranks == {"nelder_mead(initial_step=0.1)": "2", "nelder_mead(initial_step=0.5)": "2"}


def test_a_run_short_of_the_count_compared_is_skipped_not_ranked(root, tmp_path):
    folder = tmp_path / "camp"
    shutil.copytree(root, folder, ignore=shutil.ignore_patterns("report", "elsewhere"))
    log = folder / "scripted/rs/seed-0/log.jsonl"  # cut to its header and first two trials: a run still going
    lines = log.read_text().splitlines(keepends=True)
    trial_lines = [i for i, line in enumerate(lines) if '"type": "trial"' in line or '"type":"trial"' in line]
    log.write_text("".join(lines[: trial_lines[1] + 1]))
    result = CliRunner().invoke(app, ["campaign", "report", str(folder), "--at", "2,4", "--out", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    assert f"not compared: {folder}/scripted/rs/seed-0 (at 4: 2 of 4 trials)" in result.stdout
    assert "| scripted | 4 | rs | 2 |" in result.stdout and "| scripted | 2 | rs | 3 |" in result.stdout
    unfinished = CliRunner().invoke(app, ["campaign", "report", str(folder), "--out", str(tmp_path / "r")])
    assert "| scripted | 4 | rs | 2 |" in unfinished.stdout and "2 of 4 trials" in unfinished.stdout
    assert "regret of measured best" in unfinished.stdout


def test_a_curve_read_after_fewer_trials_is_marked_not_drawn_again_and_each_problem_keeps_its_unit(root, tmp_path,
                                                                                                     monkeypatch):
    from matplotlib.figure import Figure

    drawn = []
    real_savefig = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: drawn.append(self) or real_savefig(self, *a, **k))
    result = CliRunner().invoke(app, ["campaign", "report", str(root), "--at", "2,4", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    (axes,) = drawn[0].axes
    assert sorted(line.get_label() for line in axes.lines if not line.get_label().startswith("_")) == ["nm", "rs"]
    assert [line.get_xdata()[0] for line in axes.lines if line.get_label().startswith("_")] == [2]  # the mark at 2
    assert any(text.get_text() == "2 trials" for text in axes.texts)

    from gaitctl.report.comparison import Comparison, Curve
    from gaitctl.report.comparison_render import figures, markdown

    drawn.clear()
    curves = [Curve(problem, 2, "rs", [3, 3], [0.1, 0.2], [0.1, 0.1], [0.2, 0.3]) for problem in ("bump", "branin")]
    mixed = Comparison(curves, [], [], "", [], {"bump": "mm per step", "branin": ""})
    assert "Scores in bump: mm per step." in markdown(mixed)
    figures(mixed, tmp_path / "mixed")
    assert [f.axes[0].get_ylabel() for f in drawn] == ["best so far (mm per step)", "best so far"]


def test_a_latex_cell_sets_a_numbers_minus_in_math_mode_so_a_negative_range_keeps_its_signs():
    from gaitctl.report.comparison_render import _tex

    assert _tex("-0.07865---0.0338") == "$-$0.07865--$-$0.0338"  # not an em dash before 0.0338
    assert _tex("0.875--0.975") == "0.875--0.975" and _tex("-2.5") == "$-$2.5"
    assert _tex("flat-level_2") == r"flat-level\_2"  # a hyphen in a name stays one


def test_the_comparison_png_draws_each_median_best_so_far_as_steps(root, tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    saved = []
    original = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: (saved.append(self), original(self, *a, **k))[1])
    result = CliRunner().invoke(app, ["campaign", "report", str(root), "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    (figure,) = saved
    lines = {line.get_label(): line for line in figure.axes[0].get_lines()}
    for kind, label in LABELS.items():  # a best so far holds until a better trial: a step, no slope
        assert list(lines[label].get_ydata()) == pytest.approx(MEDIAN_CURVE[kind])
        assert lines[label].get_drawstyle() == "steps-post"


def test_at_counts_each_seed_once_though_its_runs_of_two_budgets_share_their_first_trials():
    from dataclasses import dataclass, field

    from gaitctl.report.comparison import Member, at_evaluations

    @dataclass
    class Report:  # the fields at_evaluations reads of a run's report
        run: str
        trials: int
        status: str = "completed"
        online: bool = False
        trial_index: list = field(default_factory=list)
        scores: list = field(default_factory=list)
        best_so_far: list = field(default_factory=list)
        moving_mean: list = field(default_factory=list)
        recent: dict | None = None

    def member(seed, budget):
        trials = list(range(budget))
        return Member("p", "rs", budget, seed, None, Report(f"trials-{budget}/seed-{seed}", budget, trial_index=trials,
                                                             scores=[0.0] * budget, best_so_far=[0.0] * budget))

    compared, skipped = at_evaluations([member(seed, budget) for seed in (1, 2, 3) for budget in (4, 6)], [2, 4, 6])
    assert sorted((m.budget, m.report.run) for m in compared) == sorted(
        [(n, f"trials-{4 if n <= 4 else 6}/seed-{s}") for n in (2, 4, 6) for s in (1, 2, 3)])
    assert skipped == []
