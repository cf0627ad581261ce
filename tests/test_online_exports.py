"""Online learners judged by the mean of their last trials in comparisons (campaign report,
report --compare) and exported by their final parameters; every trial's observations in the
trials export."""

import csv
import io
import json

import numpy as np
import pytest
from conftest import BASIC
from scipy.stats import mannwhitneyu
from test_biped_runs import RECIPE
from typer.testing import CliRunner

import gaitctl
from gaitctl.apps.cli import app
from gaitctl.core.recipe import load_recipe
from gaitctl.report.comparison import Member, compare
from gaitctl.report.comparison_render import markdown, ranks_csv
from gaitctl.report.extract import RunReport
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.online import RECENT, moving_mean
from gaitctl.runs.runner import run

TRIALS = RECENT + 10  # the mean is of the last RECENT, not of all
SEEDS = (1, 2, 3)
KINDS = {"passive": "actor_critic, learn: false", "feedback": "biped_feedback"}  # w = 0 and the hand-designed law


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def rows_of(text):
    return list(csv.DictReader(io.StringIO(text)))


def scores_of(run_dir):
    return [r["score"] for r in read_log(run_dir / LOG_NAME).records if r["type"] == "trial"]


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """A campaign's folder of biped runs: w = 0, which cannot walk, and the hand-designed law."""
    folder = tmp_path_factory.mktemp("biped-campaign")
    entries = []
    for label, kind in KINDS.items():
        recipe = folder / f"{label}.yaml"
        recipe.write_text((RECIPE % ("", TRIALS)).replace("kind: actor_critic", f"kind: {kind}"))
        for seed in SEEDS:
            where = f"biped/{label}/seed-{seed}"
            run(load_recipe(recipe, {"seed": seed}), folder / where)
            entries.append({"run": where, "problem": "biped", "optimiser": label, "seed": seed, "budget": TRIALS,
                            "variant": None, "optimum": None})
    (folder / "campaign.json").write_text(json.dumps({"campaign": "biped", "runs": entries}))
    return folder


def test_campaign_report_ranks_and_tests_online_learners_by_the_mean_of_their_last_trials(campaign):
    result = invoke("campaign", "report", campaign, "--format", "csv")
    assert result.exit_code == 0, result.output
    ranks = {r["optimiser"]: r for r in rows_of(result.stdout)}
    recent = {label: [np.mean(scores_of(campaign / f"biped/{label}/seed-{s}")[-RECENT:]) for s in SEEDS]
              for label in KINDS}
    best = {label: [max(scores_of(campaign / f"biped/{label}/seed-{s}")) for s in SEEDS] for label in KINDS}
    assert max(np.abs(best["passive"] + best["feedback"])) < 1e-3  # every best step is near 0: they would tie
    assert np.median(recent["passive"]) < np.median(recent["feedback"]) - 0.01  # their means do not
    assert list(ranks) == ["feedback", "passive"]
    for label, row in ranks.items():
        assert float(row["median_recent_mean"]) == pytest.approx(np.median(recent[label]))
        assert (float(row["q25_recent_mean"]), float(row["q75_recent_mean"])) == \
            pytest.approx(tuple(np.percentile(recent[label], [25, 75])))
        assert row["median_best"] == row["q25_best"] == row["median_regret_of_measured_best"] == ""
    assert float(ranks["feedback"]["mean_rank"]) == pytest.approx(2.0) and float(ranks["passive"]["mean_rank"]) == 5
    (pair,) = rows_of((campaign / "report" / "pairs.csv").read_text())
    first, second = pair["optimiser_a"], pair["optimiser_b"]
    test = mannwhitneyu(recent[first], recent[second], alternative="two-sided")
    assert (float(pair["u"]), float(pair["p"]), pair["statistic"]) == (test.statistic, test.pvalue, "recent_mean")
    curves = rows_of((campaign / "report" / "curves.csv").read_text())
    for label in KINDS:
        moving = np.array([moving_mean(scores_of(campaign / f"biped/{label}/seed-{s}")) for s in SEEDS])
        mine = [r for r in curves if r["optimiser"] == label]
        assert [float(r["median"]) for r in mine] == pytest.approx(list(np.median(moving, axis=0)))
        assert {r["statistic"] for r in mine} == {"recent_mean"}
    md = (campaign / "report" / "comparison.md").read_text()
    assert f"| problem | trials | optimiser | runs | median mean of last {RECENT} | IQR mean of last {RECENT} |" in md
    assert "median best" not in md and f"on the runs' means of their last {RECENT} trials" in md
    assert "best score" not in (campaign / "report" / "comparison.tex").read_text()


def test_at_n_an_online_run_is_judged_by_the_mean_of_its_last_trials_up_to_n(campaign, tmp_path):
    runs = sorted((campaign / "biped").glob("*/seed-*"))
    result = invoke("report", *runs, "--compare", "--at", f"50,{TRIALS}", "--format", "json", "--out", tmp_path)
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    for count in (50, TRIALS):
        for label in KINDS:
            (rank,) = [r for r in data["ranks"] if r["budget"] == count and r["optimiser"] == label]
            means = [np.mean(scores_of(campaign / f"biped/{label}/seed-{s}")[:count][-RECENT:]) for s in SEEDS]
            assert rank["statistic"] == "recent_mean" and rank["median"] == pytest.approx(np.median(means))
            (curve,) = [c for c in data["curves"] if c["budget"] == count and c["optimiser"] == label]
            assert len(curve["median"]) == count and curve["statistic"] == "recent_mean"
    from matplotlib.image import imread
    assert imread(tmp_path / "biped.png").shape[0] > 100


def report(optimiser, online, scores):
    best_so_far = list(np.maximum.accumulate(scores))
    return RunReport(run=f"r/{optimiser}/{len(scores)}-{scores[0]}", name="p", optimiser=optimiser, robot="biped",
                     status="completed", budget=len(scores), trials=len(scores), completed=len(scores), abandoned=0,
                     failed_attempts=0, best={"trial": int(np.argmax(scores)), "params": {}, "score": max(scores)},
                     confirm=None, units={}, trial_index=list(range(len(scores))), scores=list(scores),
                     best_so_far=best_so_far, online=online, moving_mean=moving_mean(scores) if online else [])


def test_online_and_other_optimisers_of_one_problem_are_ranked_apart_with_a_note():
    # the online learner's lucky steps (1.0) beat every score of the other; its mean does not
    online = [[1.0] + [-0.5] * 9, [-0.4] * 9 + [1.0], [1.0, -0.6, -0.6, -0.6]]
    other = [[0.1, 0.2], [0.3, 0.0], [0.0, 0.05]]
    members = [Member("p", "ac", 10, seed, None, report("actor_critic", True, s)) for seed, s in enumerate(online)]
    members += [Member("p", "rs", 10, seed, None, report("random", False, s)) for seed, s in enumerate(other)]
    comparison = compare(members)
    ranks = {r.optimiser: r for r in comparison.ranks}
    assert ranks["ac"].statistic == "recent_mean" and ranks["rs"].statistic == "best"
    assert ranks["ac"].median == pytest.approx(np.median([np.mean(s) for s in online]))
    assert ranks["rs"].median == pytest.approx(0.2)
    assert ranks["ac"].mean_rank == ranks["rs"].mean_rank == 2.0  # each among its own three runs
    assert comparison.pairs == []  # a mean is never tested against a maximum
    (note,) = comparison.notes
    assert note.startswith("p, 10 trials: the online learners (ac) are ranked and tested among themselves by the "
                           f"mean of their last {RECENT} trials, the other optimisers (rs) by their best score")
    md = markdown(comparison)
    assert f"Not ranked together: {note}." in md
    assert "| p | 10 | rs | 3 | 0.2 |" in md and "| p | 10 | ac | 3 | " in md
    assert md.index("median best") < md.index("| p | 10 | rs |") < md.index(f"median mean of last {RECENT}") \
        < md.index("| p | 10 | ac |")  # two tables, each under its own heads
    rows = {r["optimiser"]: r for r in rows_of(ranks_csv(comparison))}
    assert rows["rs"]["median_best"] == "0.2" and rows["rs"]["median_recent_mean"] == ""
    assert float(rows["ac"]["median_recent_mean"]) == pytest.approx(ranks["ac"].median) and rows["ac"]["median_best"] == ""


def test_the_run_csv_and_json_of_an_online_run_hold_its_final_policy_not_its_best_step(campaign, tmp_path, write):
    online = campaign / "biped/feedback/seed-1"
    offline = tmp_path / "basic"
    run(load_recipe(write(BASIC)), offline)
    end = next(r for r in read_log(online / LOG_NAME).records if r["type"] == "end")
    result = invoke("report", online, offline, "--format", "csv", "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    mine, theirs = rows_of(result.stdout)
    assert "policy" not in mine and "noise" not in mine  # the lucky step's w + z is not the run's
    assert json.loads(mine["final_policy"]) == end["final"]["policy"] and theirs["final_policy"] == ""
    assert mine["best_trial"] == str(end["best"]["trial"]) and float(mine["best_score"]) == end["best"]["score"]
    assert float(mine["online_recent_mean"]) == pytest.approx(np.mean(scores_of(online)[-RECENT:]))
    best = gaitctl.load_run(offline).best
    assert (float(theirs["x"]), float(theirs["y"])) == (best["params"]["x"], best["params"]["y"]) and mine["x"] == ""
    assert (tmp_path / "out" / "report.csv").read_text() == result.stdout
    data = json.loads(invoke("report", online, offline, "--format", "json", "--out", tmp_path / "out").stdout)
    first, second = data["runs"]
    assert first["final"] == end["final"] and first["best"] == {"trial": end["best"]["trial"],
                                                                "score": end["best"]["score"]}
    assert second["best"]["params"] == best["params"]


class Observing:
    """A robot whose observations are of every kind and differ in each repeat."""

    def __init__(self):
        self.calls = 0

    def __call__(self, params):
        self.calls += 1
        return {"score": float(params["x"]), "observations": {
            "count": self.calls, "label": f"call-{self.calls}", "even": self.calls % 2 == 0, "lost": None,
            "duration_s": 0.5 * self.calls, "trace": [1.0, 2.0], "pose": {"x": 1.0}}}


def test_trials_export_has_each_trials_single_valued_observations_of_its_last_repeat(write, tmp_path):
    recipe = write(BASIC.replace('"helpers:bump"', '"test_online_exports:Observing"')
                   .replace("budget: {trials: 12}", "budget: {trials: 3}\nmeasure: {repeats: 2}"))
    run(load_recipe(recipe), tmp_path / "run")
    frame = gaitctl.load_run(tmp_path / "run").trials_frame()
    observed = [c for c in frame.columns if c.startswith("obs_")]
    assert observed[:5] == ["obs_count", "obs_label", "obs_even", "obs_lost", "obs_duration_s"]
    assert not {"obs_trace", "obs_pose", "trace", "count"} & set(frame.columns)  # lists and mappings stay in the log
    assert list(frame.obs_count) == [2, 4, 6] and list(frame.obs_label) == ["call-2", "call-4", "call-6"]
    assert list(frame.obs_even) == [True] * 3 and frame.obs_lost.isna().all()
    assert list(frame.obs_duration_s) == [1.0, 2.0, 3.0] and (frame.duration_s != frame.obs_duration_s).all()
    result = invoke("report", tmp_path / "run", "--format", "csv", "--trials")
    assert result.exit_code == 0, result.output
    rows = rows_of(result.stdout)
    assert [r["obs_label"] for r in rows] == ["call-2", "call-4", "call-6"] and rows[0]["obs_lost"] == ""
    assert [r["obs_even"] for r in rows] == ["True"] * 3


def test_a_biped_steps_observations_are_columns_of_its_trials(campaign):
    run_dir = campaign / "biped/passive/seed-1"
    frame = gaitctl.load_run(run_dir).trials_frame()
    wanted = ("roll_velocity", "start_roll_velocity", "true_roll_velocity", "outcome", "clearance_mm", "duration_s",
              "since_reset_s")
    assert {f"obs_{name}" for name in wanted} <= set(frame.columns)
    records = [r for r in read_log(run_dir / LOG_NAME).records if r["type"] == "trial"]
    for name in wanted:
        assert list(frame[f"obs_{name}"]) == [r["repeats"][-1]["observations"][name] for r in records], name
    assert "obs_state" not in frame.columns  # the simulator's state vector stays in the log
