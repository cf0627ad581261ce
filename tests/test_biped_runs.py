"""Biped runs through the runner: bad learner options, and SIGKILL at moments chosen by the
log's progress, after which the resumed run has the same weights and the same next proposal."""

import random
import signal
import subprocess
import time

import numpy as np
import pytest
from test_process import completed, env, gaitctl
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.recipe import load_recipe
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.runner import run
from gaitctl.systems.biped.actor_critic import learned

RECIPE = """name: biped-short
seed: 5
robot: {kind: biped, start_roll_velocity: 0.5}
space:
  dimensions:
    policy: {structured: true}
    noise: {structured: true}
optimiser: {kind: actor_critic%s}
budget: {trials: %d}
"""


def write(tmp_path, options="", trials=40, name="recipe.yaml"):
    path = tmp_path / name
    path.write_text(RECIPE % (options, trials))
    return path


@pytest.mark.parametrize("options, field, fragment", [
    (", eta_w: -0.5", "optimiser.eta_w", "greater than or equal to 0"),
    (", eta_v: -1", "optimiser.eta_v", "greater than or equal to 0"),
    (", gamma: 1.0", "optimiser.gamma", "less than 1"),
    (", gamma: -0.1", "optimiser.gamma", "greater than or equal to 0"),
    (", sigma: -0.01", "optimiser.sigma", "greater than or equal to 0"),
    (", policy_roll: {low: -0.1, high: 0.1, tiles: 5}", "optimiser.policy_roll", "activate no tile"),
    (", value_roll_velocity: {low: 0.5, high: 2, tiles: 11}", "optimiser.value_roll_velocity", "activate no tile"),
    (", policy_roll_velocity: {low: 1, high: -1, tiles: 7}", "optimiser.policy_roll_velocity", "`low < high`"),
])
def test_bad_learner_options_are_located_exit_2_errors(tmp_path, monkeypatch, options, field, fragment):
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, options)
    for command in (["validate", str(path)], ["run", str(path)]):
        result = CliRunner().invoke(app, command)
        assert result.exit_code == 2, result.output + result.stderr
        assert f"{path}:8:" in result.stderr and field in result.stderr and fragment in result.stderr, result.stderr
        assert "Traceback" not in result.stderr
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize("kind", ["actor_critic", "biped_feedback"])
@pytest.mark.parametrize("section, fragment", [
    ("measure: {repeats: 2}", "10:20: measure.repeats: is 2, but '%s' runs online, one step a trial"),
    ("confirm: {repeats: 3}", "10:20: confirm.repeats: is 3, but '%s' runs online and its best trial is one step"),
])
def test_an_online_optimiser_refuses_repeats_and_a_confirmation(tmp_path, monkeypatch, kind, section, fragment):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "recipe.yaml"
    path.write_text((RECIPE % ("", 40)).replace("kind: actor_critic", f"kind: {kind}") + section + "\n")
    for command in (["validate", str(path)], ["run", str(path)]):
        result = CliRunner().invoke(app, command)
        assert result.exit_code == 2, result.output + result.stderr
        assert f"{path}:{fragment % kind}" in result.stderr and "Traceback" not in result.stderr, result.stderr
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize("options, warning", [
    (", sigma: 0", "8:40: optimiser.sigma: is 0 while learn is true, so the policy never changes"),
    (", eta_w: 0.0", "8:40: optimiser.eta_w: is 0 while learn is true, so the policy never changes"),
    (", command_limit: 0.5", "8:48: optimiser.command_limit: is 0.5 rad, beyond the biped's servos' 0.15 rad"),
    (", sigma: 0, learn: false", None),
    (", eta_w: 0.5", None),
])
def test_learning_with_no_exploration_or_no_step_is_run_with_a_warning(tmp_path, monkeypatch, options, warning):
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, options, trials=1)
    for command in (["validate", str(path)], ["run", str(path), "-q"]):
        result = CliRunner().invoke(app, command)
        assert result.exit_code == 0, result.output + result.stderr  # a probe may mean it: said, not refused
        if warning:
            assert f"warning: {path}:{warning}" in result.stderr, result.stderr
        else:
            assert "warning" not in result.stderr, result.stderr


def test_resume_campaigns_and_sessions_say_a_recipes_warning_once(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, ", sigma: 0", trials=2)
    said = "optimiser.sigma: is 0 while learn is true"
    result = CliRunner().invoke(app, ["run", str(path), "-q", "--output", "runs/one"])
    assert result.exit_code == 0 and result.stderr.count(said) == 1, result.stderr
    result = CliRunner().invoke(app, ["resume", "runs/one", "-q"])  # the logged recipe's own warning
    assert result.exit_code == 0 and result.stderr.count(said) == 1, result.stderr
    (tmp_path / "camp.yaml").write_text(f"name: camp\nproblems: [{{recipe: {path}}}]\noptimisers: [{{kind: actor_critic, "
                                        "sigma: 0}]\nseeds: {start: 1, count: 3}\nevaluations: 2\n")
    result = CliRunner().invoke(app, ["campaign", "run", "camp.yaml", "--dry-run"])
    assert result.exit_code == 0 and result.stderr.count("is 0 while learn is true") == 1, result.stderr
    (tmp_path / "rig.yaml").write_text("rig: bench\nkind: sim\nsimulated: true\n")
    (tmp_path / "night.yaml").write_text(f"name: night\nrig: rig.yaml\nqueue:\n  - {{recipe: {path}, seeds: [1, 2]}}\n")
    result = CliRunner().invoke(app, ["session", "run", "night.yaml", "--dry-run"])
    assert result.exit_code == 0 and result.stderr.count(said) == 1, result.stderr


def test_a_policy_read_from_a_run_made_with_other_inputs_than_its_recipe_says_what_to_do(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write(tmp_path, trials=3, name="flat.yaml")
    assert CliRunner().invoke(app, ["run", "flat.yaml", "--output", "flat", "-q", "--set", "budget.trials=2"]).exit_code == 0
    evaluate = write(tmp_path, ", learn: false,\n            start_from: {run: flat, recipe: flat.yaml}", 2, "evaluate.yaml")
    for force in ([], ["--force"]):  # the evaluation's --force is not the source run's
        result = CliRunner().invoke(app, ["run", str(evaluate), "--output", "evaluated", *force])
        assert result.exit_code == 2, result.output + result.stderr
        assert result.stderr.startswith(f"error: {evaluate}:9:25: optimiser.start_from: flat, the run this reads, was "
                                        "made with other inputs than flat.yaml"), result.stderr
        assert "  recipe budget.trials: 2 -> 3\n" in result.stderr and "leave `recipe:` out" in result.stderr
        assert "resume with --force" not in result.stderr and not (tmp_path / "evaluated").exists()
    command = result.stderr.split("instead: ")[1].split()  # what it says, done: the evaluation then runs
    assert command[:2] == ["gaitctl", "run"] and "--force" in command
    assert CliRunner().invoke(app, [*command[1:], "-q"]).exit_code == 0
    assert CliRunner().invoke(app, ["run", str(evaluate), "--output", "evaluated", "-q"]).exit_code == 0


def test_a_policy_is_read_only_into_the_tilings_it_was_learned_on(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert CliRunner().invoke(app, ["run", str(write(tmp_path, trials=2)), "--output", "learnt", "-q"]).exit_code == 0
    other = write(tmp_path, ", policy_roll: {low: -0.3, high: 0.3, tiles: 3}, start_from: {run: learnt}", 1, "other.yaml")
    result = CliRunner().invoke(app, ["run", str(other), "--output", "other"])
    assert result.exit_code == 2, result.output + result.stderr
    assert (f"{other}:8:" in result.stderr and "optimiser.start_from: learnt: it learned on the tiling policy_roll: "
            "{low: -0.3, high: 0.3, tiles: 5}, not this recipe's {low: -0.3, high: 0.3, tiles: 3}") in result.stderr
    assert not (tmp_path / "other").exists()


def records(run_dir):
    return [(r["trial"], r["params"], r["score"], r["repeats"][0]["observations"]) for r in completed(run_dir)]


def test_sigkill_at_log_moments_resumes_with_the_same_weights_and_next_proposal(tmp_path):
    recipe = write(tmp_path, trials=30)
    reference = tmp_path / "reference"
    run(load_recipe(recipe), reference)
    want = records(reference)
    killed = tmp_path / "killed"
    command = gaitctl("run", str(recipe), "--output", str(killed), "--resume", "--quiet")
    chooser, kills = random.Random(11), 0
    while True:
        done = len(completed(killed)) if (killed / LOG_NAME).exists() else 0
        target = done + chooser.randint(2, 7)
        process = subprocess.Popen(command, env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        while process.poll() is None and not ((killed / LOG_NAME).exists() and len(completed(killed)) >= target):
            time.sleep(0.01)  # polling: the kill follows the log's progress, not a clock
        if process.poll() is not None:
            assert process.returncode == 0, process.stderr.read().decode()
            break
        process.send_signal(signal.SIGKILL)
        process.wait()
        kills += 1
    assert kills >= 3
    assert records(killed) == want  # same proposals, same steps walked, same costs
    w_ref, v_ref, _ = learned(str(reference), load_recipe(recipe).space)
    w_got, v_got, _ = learned(str(killed), load_recipe(recipe).space)
    assert np.array_equal(w_ref, w_got) and np.array_equal(v_ref, v_got) and np.any(w_got != 0)
    events = [r for r in read_log(killed / LOG_NAME).records if r["type"] == "event" and r.get("event") == "reset"]
    reference_events = [r for r in read_log(reference / LOG_NAME).records if r["type"] == "event"
                        and r.get("event") == "reset"]
    assert [(e["trial"], e["reason"], e["roll_velocity"]) for e in events] == \
        [(e["trial"], e["reason"], e["roll_velocity"]) for e in reference_events]
