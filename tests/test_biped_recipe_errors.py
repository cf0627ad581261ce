"""A biped recipe's mistakes, said where they are written and why: a learned policy taken from a
run that is not there, a discount that leaves the critic no starting value, an optimiser that
cannot search the space (and the ones that can); and what `validate` says `run` makes first."""

import pytest
from test_biped_runs import RECIPE, write
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.recipe import load_recipe
from gaitctl.core.space import ParameterSpace, Structured
from gaitctl.runs.runner import run


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def refused(result, *fragments):
    assert result.exit_code == 2, result.output + result.stderr
    assert all(f in result.stderr for f in fragments) and "Traceback" not in result.stderr, result.stderr


def test_a_policy_from_a_run_that_is_not_there_is_a_located_error(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, ", learn: false, start_from: {run: gone}")
    for command in ("validate", "run"):
        refused(invoke(command, path), f"{path}:8:65: optimiser.start_from.run: not a run directory (no log.jsonl) "
                                       "at 'gone'; produce that run first, or name the recipe that does")
    refused(invoke("run", write(tmp_path, name="plain.yaml"), "--set", "optimiser.start_from={run: /tmp/gone}"),
            "--set optimiser.start_from={run: /tmp/gone}: optimiser.start_from.run: not a run directory")
    assert not (tmp_path / "results").exists()


def test_a_recipe_named_to_make_a_run_that_is_not_there_is_a_located_error(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, ", learn: false, start_from: {run: gone, recipe: elsewhere/flat.yaml}")
    for command in ("validate", "run"):
        refused(invoke(command, path), f"{path}:8:59: optimiser.start_from: elsewhere/flat.yaml, the recipe named "
                                       f"to make gone, is not there (a relative path is read from the working "
                                       f"directory, {tmp_path})")
    assert not (tmp_path / "gone").exists() and not (tmp_path / "results").exists()


def test_validate_names_the_run_that_run_makes_first_and_then_reads(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write(tmp_path, trials=3, name="learn.yaml")
    path = write(tmp_path, ", learn: false, start_from: {run: learnt, recipe: learn.yaml}", trials=2)
    result = invoke("validate", path)
    assert result.exit_code == 0, result.stderr
    assert result.stdout.splitlines()[-1] == "  needs learnt, made first by learn.yaml (3 trials)"
    run(load_recipe(tmp_path / "learn.yaml"), tmp_path / "learnt")
    assert invoke("validate", path).stdout.splitlines()[-1] == "  reads learnt (complete)"
    write(tmp_path, trials=4, name="learn.yaml")  # the run there is no longer the one its recipe makes
    refused(invoke("validate", path), f"{path}:8:59: optimiser.start_from: learnt, the run this reads, was made "
                                      "with other inputs than learn.yaml", "recipe budget.trials: 3 -> 4")


@pytest.mark.parametrize("gamma", ["1.0", "1.5"])
def test_a_discount_of_1_or_more_says_the_critic_would_have_no_starting_value(tmp_path, monkeypatch, gamma):
    monkeypatch.chdir(tmp_path)
    refused(invoke("validate", write(tmp_path, f", gamma: {gamma}")),
            f"8:40: optimiser.gamma: must be less than 1, but got {float(gamma):g}: the critic starts at v(0), "
            "J_v = g / (1 - gamma)", "0 <= gamma <= 1 is the range of its derivation")
    assert invoke("validate", write(tmp_path, ", gamma: 0.99", name="ok.yaml")).exit_code == 0


@pytest.mark.parametrize("kind", ["random", "nelder_mead", "bayesian"])
def test_an_optimiser_of_numbers_names_those_that_search_the_bipeds_space(tmp_path, monkeypatch, kind):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "recipe.yaml"
    path.write_text((RECIPE % ("", 5)).replace("{kind: actor_critic}", f"{{kind: {kind}}}"))
    refused(invoke("validate", path), "optimiser: needs a space of numbers and choices; this one has structured "
                                      "dimensions, which actor_critic and biped_feedback search")


def test_the_optimisers_named_are_those_whose_check_accepts_the_space():
    from gaitctl.core.optimiser import accepting, structured_problem

    hyperneat = ParameterSpace({"weights": Structured(structured=True), "genome": Structured(structured=True)})
    assert accepting(hyperneat) == ["hyperneat"]
    assert structured_problem(hyperneat).endswith("structured dimensions, which hyperneat searches")
    assert structured_problem(ParameterSpace({"net": Structured(structured=True)})).endswith(
        "which no registered optimiser searches")


def test_a_hand_designed_law_pumping_to_another_target_than_the_robot_scores_is_refused():
    from conftest import ROOT

    path = ROOT / "recipes" / "biped" / "feedback.yaml"
    refused(invoke("validate", path, "--set", "robot.target_roll_velocity=0.8"),
            "the law's target_roll_velocity is 1 rad/s, but the robot's is 0.8 rad/s",
            "optimiser.target_roll_velocity is not in the recipe, so this is its default")
    agreed = invoke("validate", path, "--set", "robot.target_roll_velocity=0.8", "--set",
                    "optimiser.target_roll_velocity=0.8")
    assert agreed.exit_code == 0, agreed.output + agreed.stderr
