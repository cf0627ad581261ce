"""The standard test problems: their optima at their argmins, and their recipes run."""

import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT

from gaitctl.core.errors import GaitctlError
from gaitctl.core.recipe import load_recipe
from gaitctl.runs.runner import run
from gaitctl.systems.functions.objectives import branin, hartmann6, rosenbrock

RECIPES = sorted((ROOT / "recipes" / "functions").glob("*.yaml"))


@pytest.mark.parametrize("problem", [branin, hartmann6, rosenbrock], ids=lambda p: p.name)
def test_the_optimum_is_the_value_at_every_argmin_and_nothing_nearby_is_lower(problem):
    rng = np.random.default_rng(0)
    for argmin in problem.argmins:
        assert problem.value(argmin) == pytest.approx(problem.optimum, abs=1e-5)
        around = np.asarray(argmin) + rng.normal(0, 1e-2, (50, len(argmin)))
        assert min(problem.value(x) for x in around) > problem.optimum - 1e-5
    named = {f"x{i}": v for i, v in enumerate(problem.argmins[0], start=1)}
    assert problem(named) == pytest.approx(-problem.optimum, abs=1e-5)


def test_rosenbrock_takes_any_number_of_dimensions_and_the_others_their_own():
    assert rosenbrock.argmins_in(5) == ((1.0,) * 5,) and rosenbrock.value([1.0] * 5) == 0.0
    assert rosenbrock.value([0.0, 0.0, 0.0]) == 2.0
    with pytest.raises(GaitctlError, match="hartmann6 takes 6 numeric parameters, but got 2"):
        hartmann6.value([0.1, 0.2])


def test_the_function_recipes_are_valid_and_the_noisy_ones_add_noise():
    experiments = {path.stem: load_recipe(path) for path in RECIPES}
    assert set(experiments) == {"branin", "branin_noisy", "hartmann6", "hartmann6_noisy", "rosenbrock",
                                "rosenbrock_noisy"}
    for name, experiment in experiments.items():
        assert (experiment.robot.config.noise_std > 0) == name.endswith("_noisy"), name


@pytest.mark.parametrize("name", ["branin", "hartmann6_noisy"])
def test_a_function_recipe_runs_and_scores_minus_the_function(tmp_path, name):
    experiment = load_recipe(ROOT / "recipes" / "functions" / f"{name}.yaml",
                             {"budget.trials": 3, "confirm.repeats": 0})
    result = run(experiment, tmp_path / "run")
    assert result.status == "completed"
    problem = {"branin": branin, "hartmann6_noisy": hartmann6}[name]
    params = result.best["params"]
    noiseless = -problem.value(list(params.values()))
    if name == "branin":
        assert result.best["score"] == pytest.approx(noiseless)
    else:
        assert result.best["score"] != pytest.approx(noiseless) and abs(result.best["score"] - noiseless) < 1


BRANIN = """name: b
seed: 1
robot: {kind: function, target: "gaitctl.systems.functions.objectives:branin"}
space:
  dimensions:
%s
optimiser: {kind: random}
budget: {trials: 1}
output: "%s"
"""


@pytest.mark.parametrize("dimensions, says, commands", [
    (["x1", "x2", "x3"], "space.dimensions has x1, x2, x3, unexpected x3", ("validate", "run")),
    (["x1"], "space.dimensions has x1, missing x2", ("validate",)),
    (["x2", "y"], "missing x1, unexpected y", ("validate",)),
])
def test_a_standard_problem_refuses_a_space_not_its_own_at_validate_and_run(tmp_path, dimensions, says, commands):
    recipe = tmp_path / "b.yaml"
    recipe.write_text(BRANIN % ("\n".join(f"    {n}: {{low: 0, high: 1}}" for n in dimensions), tmp_path / "out"))
    for command in commands:
        done = subprocess.run([sys.executable, "-m", "gaitctl", command, str(recipe)], capture_output=True, text=True)
        assert done.returncode == 2, done.stderr
        assert f"{recipe}:3:" in done.stderr and "robot.target: branin takes the numeric dimensions x1, x2" in done.stderr
        assert says in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "out").exists()


def test_a_standard_problem_reads_x_by_name_whatever_the_order_the_recipe_lists_them():
    assert branin({"x2": 12.275, "x1": -np.pi}) == branin({"x1": -np.pi, "x2": 12.275})
    assert branin({"x2": 2.0, "x1": 7.0}) == pytest.approx(-branin.value([7.0, 2.0]))
    assert rosenbrock({"x3": 1.0, "x1": 0.0, "x2": 0.0}) == -rosenbrock.value([0.0, 0.0, 1.0])
    noiseless = -branin.value([7.0, 2.0])
    assert noiseless != pytest.approx(-branin.value([2.0, 7.0]))  # so the order the space lists is not read
