"""Online learners (the biped's actor_critic) on the console, in the report and in the live
view: structured parameters as short summaries, and the mean of the last trials with the final
policy in place of a best trial that is one lucky step."""

import io
import json
import re

import numpy as np
import pytest
from rich.console import Console
from test_biped_runs import write

from gaitctl.apps.serve.runs import RunIndex
from gaitctl.core.paramtext import format_params, summary
from gaitctl.core.recipe import load_recipe
from gaitctl.report import render
from gaitctl.report.extract import RunReport, extract
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.online import RECENT, is_online, moving_mean, recent_mean
from gaitctl.runs.progress import PlainObserver, RichObserver
from gaitctl.runs.runner import run
from gaitctl.systems.biped.actor_critic import learned

TRIALS = RECENT + 20  # more than the window, so the mean is of the last RECENT only


@pytest.fixture(scope="module")
def biped_run(tmp_path_factory):
    """A learning run of the biped, its console lines as a pipe shows them, and its log."""
    folder = tmp_path_factory.mktemp("online")
    plain = io.StringIO()
    run(load_recipe(write(folder, trials=TRIALS)), folder / "run", observer=PlainObserver(plain))
    return folder / "run", plain.getvalue().splitlines(), read_log(folder / "run" / LOG_NAME).records


def test_a_structured_value_reads_as_its_size_and_spread():
    weights = [0.01, -0.041, 0.0, 0.02]
    policy = {"roll": {"low": -0.3, "high": 0.3, "tiles": 2}, "roll_velocity": {"low": -2, "high": 2, "tiles": 2},
              "weights": weights}
    assert summary(policy) == f"4 weights within ±0.041, sd {np.std(weights):.2g}"  # its settings left out
    assert summary([0.0] * 35) == "35 values, all 0"
    assert summary([[1.0, -2.0, 0.5], [0.0, 0.0, 0.0]]).startswith("2 x 3 values within ±2, sd ")
    genome = {"key": 3, "nodes": {"0": {"bias": 0.1}, "1": {"bias": 0.2}}, "connections": [{"in": -1, "out": 0}]}
    assert summary(genome) == "2 nodes; 1 connections"
    assert summary(["trot", "pace"]) == "2 values" and summary({"a": 1}) == "1 fields"
    assert format_params({"policy": policy, "f": 2.25, "gait": "trot"}, {"f": "Hz"}) == \
        f"policy=({summary(policy)}), f=2.25 Hz, gait=trot"


def test_trial_lines_summarise_the_policy_and_the_log_keeps_it_whole(biped_run):
    run_dir, lines, records = biped_run
    trial_lines = [line for line in lines if line.startswith("trial ")]
    assert len(trial_lines) == TRIALS
    assert all(len(line) < 250 for line in trial_lines), max(trial_lines, key=len)
    assert all(re.search(r"policy=\(35 weights within ±[\d.e-]+, sd [\d.e-]+\), noise=\(35 values within ±", line)
               for line in trial_lines), trial_lines[0]
    assert "'weights': [" not in "\n".join(lines)
    trials = [r for r in records if r["type"] == "trial"]
    assert all(len(r["params"]["policy"]["weights"]) == 35 and len(r["params"]["noise"]) == 35 for r in trials)


def test_an_online_run_stands_by_its_recent_mean_and_ends_with_its_final_policy(biped_run):
    run_dir, lines, records = biped_run
    scores = [r["score"] for r in records if r["type"] == "trial"]
    mean = np.mean(scores[-RECENT:])
    assert not any("best" in line for line in lines)  # its best is one lucky step
    last_trial = [line for line in lines if line.startswith("trial ")][-1]
    assert f"| mean {mean:.4g} over the last {RECENT} trials |" in last_trial
    end = next(r for r in records if r["type"] == "end")
    weights, _, _ = learned(str(run_dir), load_recipe(write(run_dir.parent, trials=TRIALS)).space)
    assert end["final"]["policy"]["weights"] == list(weights)  # the learner's w after the last step, replayed
    assert end["best"]["score"] == max(scores)  # the log keeps the best too
    (end_line,) = [line for line in lines if line.startswith("end ")]
    assert end_line == (f"end completed: budget of {TRIALS} trials reached; mean {mean:.4g} over the last {RECENT} "
                        f"trials; final {format_params(end['final'])}")


def test_the_live_line_of_an_online_run_shows_the_recent_mean(tmp_path):
    screen = io.StringIO()
    console = Console(file=screen, force_terminal=True, width=160, color_system=None)
    run(load_recipe(write(tmp_path, trials=30)), tmp_path / "run", observer=RichObserver(console))
    text = screen.getvalue()
    assert re.search(r"biped-short .* 15/30 ETA \d:\d\d:\d\d mean -?[\d.e-]+ over the last 15 trials", text)
    assert "best" not in text and "end completed" in text


def test_the_report_of_an_online_run_is_one_short_row_with_the_recent_mean_and_the_final_policy(biped_run):
    run_dir, _, records = biped_run
    report = extract(run_dir)
    scores = [r["score"] for r in records if r["type"] == "trial"]
    end = next(r for r in records if r["type"] == "end")
    assert report.online and report.recent == {"mean": pytest.approx(np.mean(scores[-RECENT:])), "trials": RECENT}
    assert report.final == end["final"] and report.best["score"] == max(scores)
    assert report.moving_mean[-1] == pytest.approx(report.recent["mean"]) and len(report.moving_mean) == TRIALS
    console = Console(file=io.StringIO(), width=80)  # as `gaitctl report` prints it, without the paper's tables
    console.print(render.rich_table([report], 80), crop=False)
    lines = console.file.getvalue().splitlines()
    assert all(len(line.rstrip()) <= 80 for line in lines), lines
    rule = next(i for i, line in enumerate(lines) if line.startswith("───"))
    row = lines[rule + 1:]
    assert 1 <= len(row) <= 3, row  # the run's row, not a cell of 40 lines
    assert "mean of" in lines[rule - 2] and "last 100" in lines[rule - 1] and "final parameters" in lines[rule - 1]
    words = set(" ".join(row).split())
    assert {"run", "completed", f"{TRIALS}/{TRIALS}", f"{report.recent['mean']:.4g}", "policy=(35"} <= words, row
    md = render.markdown([report])
    assert md.startswith("| run | optimiser | status | trials | mean of last 100 | confirmed | final parameters |")
    assert f"| {report.recent['mean']:.4g} |  | policy=(35 weights within ±" in md and "'weights':" not in md
    data = json.loads(render.json_text([report]))["runs"][0]
    assert data["online"] and data["final"] == end["final"] and len(data["curve"]["moving_mean"]) == TRIALS


def test_best_stays_for_other_optimisers_and_their_structured_values_are_summarised_too():
    weights = [[0.5, -1.0], [0.25, 0.0]]
    report = RunReport(run="r", name="n", optimiser="hyperneat", robot="quadratot", status="completed", budget=2,
                       trials=2, completed=2, abandoned=0, failed_attempts=0,
                       best={"trial": 1, "score": 3.5, "params": {"weights": weights, "speed": 0.5}}, confirm=None,
                       units={"weights": "", "speed": "m/s"})
    assert render.columns([report])[4:] == ("best score", "confirmed", "best parameters")
    assert render.rows([report])[0][4:] == ("3.5", "", f"weights=({summary(weights)}), speed=0.5 m/s")
    online = RunReport(**{**report.__dict__, "optimiser": "actor_critic", "online": True,
                          "recent": {"mean": -0.25, "trials": 30}, "final": {"speed": 0.25}})
    assert render.columns([report, online])[4] == f"best score (online: mean of last {RECENT})"
    assert [row[4:] for row in render.rows([report, online])][1] == ("-0.25 (of 30)", "", "speed=0.25 m/s")


def test_the_one_decision_of_online_is_the_optimisers_class_attribute():
    assert is_online("actor_critic") and is_online("biped_feedback")
    assert not any(is_online(kind) for kind in ("random", "bayesian", "hyperneat", "no_such_optimiser"))


def test_the_recent_mean_and_its_curve():
    scores = list(np.random.default_rng(1).normal(size=RECENT + 37))
    assert recent_mean([]) is None and recent_mean(scores[:5]) == (pytest.approx(np.mean(scores[:5])), 5)
    assert recent_mean(scores) == (pytest.approx(np.mean(scores[-RECENT:])), RECENT)
    naive = [np.mean(scores[max(0, i + 1 - RECENT):i + 1]) for i in range(len(scores))]
    assert moving_mean(scores) == pytest.approx(naive)


def test_the_live_view_shows_an_online_run_by_its_recent_mean_and_summaries(biped_run):
    run_dir, _, _ = biped_run
    index = RunIndex(run_dir.parent)
    (row,) = index.overview()
    assert row["online"] and row["recent"]["trials"] == RECENT and row["recent_window"] == RECENT
    assert row["params_text"].startswith("policy=(35 weights within ±")
    detail = index.detail(row["id"])
    assert len(detail["curve"]["moving_mean"]) == TRIALS
    first = detail["trials_table"][0]
    assert first["policy"].startswith("(35 weights") and first["noise"].startswith("(35 values")
