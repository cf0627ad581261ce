"""Messages about bad input that say what to do: a default hardware profile not found from
another folder, a tab in YAML, a misspelt recipe file; and `validate` showing the options in
use of the mode in use, with `--set` as `run` has it."""

import pytest
from conftest import BASIC, ROOT
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.optimisers.bayesian_fitted import FITTED_ONLY, PAPER_ONLY


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def test_a_default_profile_not_found_from_another_folder_is_said_to_be_the_default(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the recipe names no profile: the default is relative to the project
    result = invoke("validate", ROOT / "recipes" / "millirobot" / "freq_sweep_robot1.yaml")
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert ("robot: hardware_profiles/millirobot_sim.yaml: no such file (expected a hardware profile (YAML)); "
            "robot.profile is not in the recipe, so this is its default, read from the working directory "
            f"({tmp_path}): run gaitctl from the folder it is relative to, or set robot.profile") in result.stderr


def test_a_profile_the_recipe_names_is_not_called_a_default(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = invoke("validate", ROOT / "recipes" / "millirobot" / "freq_sweep_robot1.yaml",
                    "--set", "robot.profile=rigs/coil.yaml")
    assert result.exit_code == 2 and "rigs/coil.yaml: no such file" in result.stderr
    assert "default" not in result.stderr


@pytest.mark.parametrize("text, line", [
    ("name: x\nspace:\n\tdimensions: {}\n", 3),  # a line indented with a tab
    ("name: x\nrobot: {kind: function,\ttarget: a}\n", 2),  # a tab between tokens
])
def test_a_tab_in_yaml_says_to_indent_with_spaces(write, text, line):
    result = invoke("validate", write(text))
    assert result.exit_code == 2
    assert f"recipe.yaml:{line}:" in result.stderr
    assert "YAML allows no tabs in indentation or between tokens: indent with spaces" in result.stderr


def test_other_yaml_errors_say_nothing_of_tabs(write):
    result = invoke("validate", write("name: x\nbudget: {trials: 3\noutput: y\n"))
    assert result.exit_code == 2 and "not valid YAML" in result.stderr and "tab" not in result.stderr


def test_a_misspelt_recipe_file_gets_the_close_names_of_its_folder(tmp_path, write):
    write(BASIC, "bo_prior.yaml")
    write(BASIC, "bo_priors.yaml")
    write(BASIC, "quickstart.yaml")
    result = invoke("run", tmp_path / "bo_prio.yaml")
    assert result.exit_code == 2
    assert (f"error: {tmp_path / 'bo_prio.yaml'}: no such file (expected a recipe (YAML)); did you mean "
            f"{tmp_path / 'bo_prior.yaml'} or {tmp_path / 'bo_priors.yaml'}?") in result.stderr
    assert "quickstart" not in result.stderr
    nothing_close = invoke("validate", tmp_path / "walker.yaml")
    assert nothing_close.exit_code == 2 and "did you mean" not in nothing_close.stderr
    write(BASIC, "list.yaml")  # close to "nonexist.yaml" only by the suffix they share
    assert "did you mean" not in invoke("validate", tmp_path / "nonexist.yaml").stderr
    other_suffix = invoke("validate", tmp_path / "quickstart.yml")
    assert f"did you mean {tmp_path / 'quickstart.yaml'}?" in other_suffix.stderr


def _options_line(output: str, component: str) -> str:
    """A component's options in `validate`'s summary, unwrapped."""
    lines = output.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"  {component}:"))
    end = next((i for i in range(start + 1, len(lines)) if not lines[i].startswith("      ")), len(lines))
    return " ".join(line.strip() for line in lines[start:end])


@pytest.mark.parametrize("mode, own, other", [("fitted", FITTED_ONLY, PAPER_ONLY), ("paper", PAPER_ONLY, FITTED_ONLY)])
def test_validate_shows_only_the_options_of_the_bayesian_mode_in_use(write, mode, own, other):
    recipe = write(BASIC.replace("optimiser: {kind: random}", f"optimiser: {{kind: bayesian, mode: {mode}}}")
                   .replace("x: {low: 0, high: 1, unit: mm}", "x: {low: 0, high: 1, step: 0.1, unit: mm}"))
    result = invoke("validate", recipe)
    assert result.exit_code == 0, result.stderr
    shown = _options_line(result.stdout, "optimiser bayesian")
    assert all(f" {name}: " in shown for name in own) and " prior_mean: 0.0" in shown
    assert not [name for name in other if f" {name}: " in shown]


def test_validate_takes_set_as_run_does(write):
    recipe = write(BASIC)
    result = invoke("validate", recipe, "--set", "optimiser.kind=bayesian", "--set", "budget.trials=30")
    assert result.exit_code == 0, result.stderr
    assert "basic: bayesian on robot function" in result.stdout and "budget: 30 trials x 1 repeat" in result.stdout
    refused = invoke("validate", recipe, "--set", "budget.trials=0")
    assert refused.exit_code == 2
    assert "--set budget.trials=0: budget.trials: Input should be greater than or equal to 1" in refused.stderr
    malformed = invoke("validate", recipe, "--set", "budget.trials")
    assert malformed.exit_code == 2 and "expected dotted.path=value" in malformed.stderr
