"""A corpus of malformed recipes: each must exit 2 with file and line, no traceback, nothing written."""

import pytest
from typer.testing import CliRunner

from gaitctl.apps.cli import app

GOOD = {
    "name": "name: bad",
    "robot": 'robot: {kind: function, target: "helpers:bump"}',
    "space": "space:\n  dimensions:\n    x: {low: 0, high: 1, step: 0.25}",
    "optimiser": "optimiser: {kind: random}",
    "budget": "budget: {trials: 3}",
}


AP = "space:\n  dimensions:\n    amplitude: {low: 0, high: 1}\n    phase: {low: 0, high: 1}"
BIG_GRID = "space:\n  dimensions:\n" + "".join(f"    d{i}: {{low: 0, high: 999, step: 1}}\n" for i in range(4))


def recipe(**replace):
    parts = {**GOOD, **replace}
    return "\n".join(v for v in parts.values() if v) + "\n"


# (id, file content, message fragment, line of the problem or None)
CORPUS = [
    ("empty", "", "file is empty", None),
    ("only-comment", "# nothing here\n", "file is empty", None),
    ("not-yaml", "name: [unclosed\nrobot: x\n", "not valid YAML", 2),
    ("unclosed-mapping", "name: x\nbudget: {trials: 3\noutput: y\n",
     "not valid YAML: expected ',' or '}', but got ':' (while parsing a flow mapping that starts at line 2, column 9)", 3),
    ("tab-indent", "name: x\nspace:\n\tdimensions: {}\n", "not valid YAML", 3),
    ("top-level-list", "- name: x\n", "a recipe is a mapping", 1),
    ("top-level-scalar", "just text\n", "a recipe is a mapping", 1),
    ("python-tag", recipe(name='name: !!python/object/apply:os.system ["echo pwned"]'), "YAML tag", 1),
    ("custom-tag", recipe(name="name: !Ref other"), "YAML tag", 1),
    ("binary-tag", recipe(name="name: !!binary aGVsbG8="), "YAML tag", 1),
    ("alias-bomb", "a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
                   "c: [*b, *b, *b, *b, *b, *b, *b, *b, *b]\n", "aliases", 2),
    ("merge-key", "base: &base {trials: 3}\n" + recipe(budget="budget: {<<: *base}"), "aliases", 8),
    ("duplicate-key", recipe() + "name: again\n", "duplicate key 'name' (first defined on line 1)", 8),
    ("unknown-top-key", recipe() + "seeds: 3\n", "unknown field 'seeds'; did you mean 'seed'?", 8),
    ("missing-robot", recipe(robot=""), "missing required field 'robot'", 1),
    ("missing-space", recipe(space=""), "missing required field 'space'", 1),
    ("seed-wrong-type", recipe() + "seed: abc\n", "valid integer", 8),
    ("seed-negative", recipe() + "seed: -1\n", "greater than or equal to 0", 8),
    ("budget-zero", recipe(budget="budget: {trials: 0}"), "greater than or equal to 1", 7),
    ("budget-fraction", recipe(budget="budget: {trials: 2.5}"), "valid integer", 7),
    ("wall-clock-text", recipe(budget="budget: {trials: 3, wall_clock: soon}"), "expected a duration", 7),
    ("repeats-zero", recipe() + "measure: {repeats: 0}\n", "greater than or equal to 1", 8),
    ("aggregate-unknown", recipe() + "measure: {aggregate: average}\n", "'mean', 'median', 'min' or 'max'", 8),
    ("robot-kind-typo", recipe(robot='robot: {kind: functon, target: "helpers:bump"}'), "did you mean 'function'", 2),
    ("optimiser-kind-unknown", recipe(optimiser="optimiser: {kind: simulated-annealing}"), "unknown optimiser kind", 6),
    ("robot-kind-not-text", recipe(robot="robot: {kind: 3}"), "valid string", 2),
    ("target-not-importable", recipe(robot='robot: {kind: function, target: "nosuch.module:f"}'), "cannot load", 2),
    ("target-bad-form", recipe(robot='robot: {kind: function, target: "no colon"}'), "should match pattern", 2),
    ("noise-negative", recipe(robot='robot: {kind: function, target: "helpers:bump", noise_std: -1}'),
     "greater than or equal to 0", 2),
    ("tracker-unknown-option", recipe() + "tracker: {kind: sim, noise: 1}\n", "did you mean 'noise_std'", 8),
    ("low-above-high", recipe(space="space:\n  dimensions:\n    x: {low: 2, high: 1}"), "`low < high` must hold", 5),
    ("step-not-dividing", recipe(space="space:\n  dimensions:\n    x: {low: 0, high: 1, step: 0.3}"),
     "whole number of steps", 5),
    ("segments-overlap", recipe(space="space:\n  dimensions:\n    f: {segments: [{low: 0, high: 4, step: 1}, "
                                      "{low: 2, high: 8, step: 2}]}"), "ascend without overlap", 5),
    ("choices-duplicate", recipe(space="space:\n  dimensions:\n    g: {choices: [a, b, a]}"), "distinct", 5),
    ("dimension-bad-name", recipe(space="space:\n  dimensions:\n    1x: {low: 0, high: 1}"), "should match pattern", 5),
    ("dimensions-empty", recipe(space="space:\n  dimensions: {}"), "at least 1 item", 4),
    ("constraint-unknown-name", recipe(space=GOOD["space"] + "\n  constraints: ['z >= 1']"),
     "unknown dimension 'z'", 6),
    ("constraint-non-linear", recipe(space=GOOD["space"] + "\n  constraints: ['x * x >= 0.1']"), "not linear", 6),
    ("constraint-syntax", recipe(space=GOOD["space"] + "\n  constraints: ['x >= >= 1']"), "cannot parse", 6),
    ("constraint-infeasible", recipe(space=GOOD["space"] + "\n  constraints: ['x >= 2']"),
     "no parameter set satisfies the constraints", 6),
    ("constraint-infeasible-continuous", recipe(space=AP + "\n  constraints: ['amplitude + phase <= -1']"),
     "no parameter set satisfies the constraints", 7),
    ("constraint-only-a-boundary", recipe(space=AP + "\n  constraints: ['amplitude + phase <= 0']"),
     "only a boundary", 7),
    ("constraint-overflows", recipe(space=AP + "\n  constraints: ['amplitude + phase <= 1e400']"), "must be finite", 7),
    ("constraint-on-choices", recipe(space=AP + "\n    gait: [trot, pace]\n  constraints: ['gait + phase <= 1']"),
     "dimension 'gait' is not numeric", 8),
    ("grid-of-a-trillion", recipe(space=BIG_GRID, optimiser="optimiser: {kind: grid}"),
     "1,000,000,000,000 points, more than the 50,000,000", 10),
    ("bayesian-paper-on-a-trillion", recipe(space=BIG_GRID, optimiser="optimiser: {kind: bayesian, mode: paper}"),
     "1,000,000,000,000 points", 10),
    ("step-too-fine", recipe(space="space:\n  dimensions:\n    x: {low: 0, high: 1, step: 1e-9}"),
     "1,000,000,001 values", 5),
    ("step-overflows", recipe(space="space:\n  dimensions:\n    x: {low: 0, high: 1e308, step: 1e-308}"),
     "too many values", 5),
    ("width-overflows", recipe(space="space:\n  dimensions:\n    x: {low: -1e308, high: 1e308}"), "width", 5),
    ("nul-character", recipe(name="name: a\x00b"), "character '\\x00' (U+0000) is not allowed", 1),
    ("bell-character", recipe() + "description: ring \x07\n", "character '\\x07' (U+0007) is not allowed", 8),
    ("noncharacter", recipe(budget="budget: {trials: 3}  # \ufffe"), "character '\\ufffe' (U+FFFE) is not allowed", 7),
    ("deep-lists", recipe() + "description: " + "[" * 3000 + "]" * 3000 + "\n", "nested more than 40 levels", 8),
    ("deep-mappings", recipe() + "measure: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n", "nested more than 40", 8),
    ("enormous-integer", recipe() + "seed: " + "9" * 5000 + "\n", "integer '99999", 8),
    ("enormous-integer-in-a-list", recipe() + "description: [1, -" + "7" * 5000 + "]\n", "is too large", 8),
    ("repeats-a-billion", recipe() + "measure: {repeats: 1000000000}\n",
     "measure.repeats: Input should be less than or equal to 1000", 8),
    ("confirm-repeats-a-billion", recipe() + "confirm: {repeats: 1000000000}\n",
     "confirm.repeats: Input should be less than or equal to 1000", 8),
    ("trials-past-ten-million", recipe(budget="budget: {trials: 10000001}"),
     "budget.trials: Input should be less than or equal to 10000000", 7),
    ("integer-past-64-bits", recipe(robot='robot: {kind: function, target: "helpers:bump", arguments: {n: '
                                          + "9" * 30 + '}}'), "is too large", 2),
    ("enormous-hex-integer", recipe(budget="budget: {trials: 0x" + "f" * 5000 + "}"), "is too large", 7),
    ("infinite-option", recipe(robot='robot: {kind: function, target: "helpers:bump", noise_std: .inf}'),
     "numbers must be finite", 2),
    ("nan-option", recipe() + "tracker: {kind: sim, noise_std: .nan}\n", "numbers must be finite", 8),
    ("nan-in-arguments", recipe(robot='robot: {kind: function, target: "helpers:bump", arguments: {x: -.inf}}'),
     "numbers must be finite", 2),
    ("infinite-as-text", recipe() + "tracker: {kind: sim, noise_std: inf}\n", "must be a finite number", 8),
    ("overflowing-text", recipe() + "tracker: {kind: sim, noise_std: 1e400}\n", "numbers must be finite, but got 1e400", 8),
    ("quoted-overflow", recipe() + "tracker: {kind: sim, noise_std: '1e400'}\n", "must be a finite number", 8),
    ("quoted-number", recipe(budget="budget: {trials: '3'}"), "budget.trials: expected a number, not the text '3'", 7),
    ("bool-number", recipe(budget="budget: {trials: true}"), "budget.trials: expected a number, not true", 7),
    ("field-of-another-dimension-kind", recipe(space="space:\n  dimensions:\n    g: {choices: [1, 2], low: 0}"),
     "unknown field 'low'; allowed:", 5),
    ("output-unknown-field", recipe() + "output: 'results/{user}'\n", "output may use fields", 8),
    ("name-with-slash", recipe(name="name: a/b"), "should match pattern", 1),
]


def invoke(args):
    return CliRunner().invoke(app, args)


@pytest.mark.parametrize("case_id, content, fragment, line", CORPUS, ids=[c[0] for c in CORPUS])
def test_malformed_recipe(tmp_path, monkeypatch, case_id, content, fragment, line):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / f"{case_id}.yaml"
    path.write_text(content)
    for command in (["validate", str(path)], ["run", str(path)]):
        result = invoke(command)
        assert result.exit_code == 2, result.output + result.stderr
        where = f"{path}:{line}:" if line else f"{path}:"
        assert where in result.stderr and fragment in result.stderr, result.stderr
        assert "Traceback" not in result.stderr + result.output and "set_int_max_str_digits" not in result.stderr
        assert len(result.stderr.splitlines()) <= 24
    assert not (tmp_path / "results").exists()


def test_non_utf8_file(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("name: caf\xe9\n".encode("latin-1"))
    result = invoke(["validate", str(path)])
    assert result.exit_code == 2 and "not UTF-8" in result.stderr and str(path) in result.stderr


def test_oversized_file(tmp_path):
    path = tmp_path / "huge.yaml"
    path.write_text("# " + "x" * (1 << 20) + "\n")
    result = invoke(["validate", str(path)])
    assert result.exit_code == 2 and "larger than 1024 KiB" in result.stderr


def test_a_directory(tmp_path):
    result = invoke(["run", str(tmp_path)])
    assert result.exit_code == 2 and "is a directory" in result.stderr


def test_a_missing_file(tmp_path):
    result = invoke(["run", str(tmp_path / "nope.yaml")])
    assert result.exit_code == 2 and "no such file" in result.stderr and "nope.yaml" in result.stderr


def test_debug_shows_the_traceback(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(recipe() + "seeds: 1\n")
    result = invoke(["--debug", "validate", str(path)])
    assert result.exit_code == 2 and "Traceback" in result.stderr


def test_every_problem_is_reported_at_once_in_file_order(tmp_path):
    path = tmp_path / "many.yaml"
    path.write_text(recipe(budget="budget: {trials: 0}") + "seeds: 3\nmeasure: {repeats: 0}\n")
    result = invoke(["validate", str(path)])
    lines = result.stderr.splitlines()
    assert [int(line.split(":")[2]) for line in lines] == [7, 8, 9]


def test_did_you_mean_never_offers_the_word_typed(tmp_path):
    path = tmp_path / "choices.yaml"
    path.write_text(recipe(space="space:\n  dimensions:\n    g: {choices: [1, 2], low: 0}"))
    result = invoke(["validate", str(path)])
    assert result.exit_code == 2 and "unknown field 'low'" in result.stderr
    assert "did you mean 'low'" not in result.stderr


def test_a_target_module_that_fails_on_import_is_the_recipes_problem(tmp_path, monkeypatch):
    (tmp_path / "broken_objective.py").write_text("import math\nSCALE = 1 / 0\ndef f(params):\n    return 0.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "broken.yaml"
    path.write_text(recipe(robot='robot: {kind: function, target: "broken_objective:f"}'))
    result = invoke(["run", str(path)])
    assert result.exit_code == 2, result.stderr
    assert f"{path}:2:" in result.stderr and "ZeroDivisionError" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize("option, fragment", [
    (["--set", "tracker.noise_std=.inf"], "--set tracker.noise_std=.inf: numbers must be finite"),
    (["--set", "tracker.noise_std=.nan"], "--set tracker.noise_std=.nan: numbers must be finite"),
    (["--set", "tracker.noise_std=inf"], "--set tracker.noise_std=inf: tracker.noise_std: must be a finite number"),
    (["--set", "robot.noise_std=1e400"], "--set robot.noise_std=1e400: numbers must be finite"),
    (["--set", "budget.trials=yes"], "--set budget.trials=yes: budget.trials: expected a number, not true"),
    (["--set", "tracker.noise_stdd=1"], "--set tracker.noise_stdd=1: tracker.noise_stdd: unknown field 'noise_stdd'; "
                                        "did you mean 'noise_std'?"),
    (["--set", "budget.trials=0"], "--set budget.trials=0: budget.trials: Input should be greater than or equal to 1"),
    (["--set", "seeds=2"], "--set seeds=2: seeds: unknown field 'seeds'; did you mean 'seed'?"),
    (["--set", "budget.trials=[1"], "--set budget.trials=[1: not valid YAML"),
    (["--set", "budget..trials=1"], "--set budget..trials=1: expected dotted.path=value"),
    (["--seed", "-1"], "--seed -1: seed: Input should be greater than or equal to 0"),
    (["--set", "optimiser.kind=actor_critic"], "--set optimiser.kind=actor_critic: optimiser: actor_critic searches"),
    (["--set", "robot={kind: biped}"], "--set robot={kind: biped}: robot: the biped runs a tile-coded ankle policy"),
])
def test_option_errors_name_the_option_not_a_line_of_the_recipe(tmp_path, monkeypatch, option, fragment):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "good.yaml"
    path.write_text(recipe() + "tracker: {kind: sim}\n")
    result = invoke(["run", str(path), *option])
    assert result.exit_code == 2, result.output + result.stderr
    assert f"error: {fragment}" in result.stderr, result.stderr
    assert str(path) not in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "results").exists()


def test_an_option_of_the_file_refused_by_a_kind_set_on_the_command_line_says_so(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "good.yaml"
    path.write_text(recipe())
    result = invoke(["run", str(path), "--set", "robot.kind=biped"])
    assert result.exit_code == 2, result.output + result.stderr
    assert f"error: {path}:2:25: robot.target: unknown field 'target'" in result.stderr, result.stderr
    assert "(checked as robot kind 'biped', from --set robot.kind=biped)" in result.stderr
    assert not (tmp_path / "results").exists()


@pytest.mark.parametrize("around, fragment", [
    ("nosuch=1", "--around nosuch=1: optimiser.centre"),
    ("x=inf", "--around x=inf: optimiser.centre.x: must be a finite number"),
])
def test_around_errors_name_the_option(tmp_path, monkeypatch, around, fragment):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "good.yaml"
    path.write_text(recipe())
    result = invoke(["explore-dimensions", str(path), "--around", around])
    assert result.exit_code == 2, result.output + result.stderr
    assert f"error: {fragment}" in result.stderr, result.stderr
    assert str(path) not in result.stderr
    assert not (tmp_path / "results").exists()


def test_a_hardware_profile_a_recipe_names_is_checked_with_its_own_lines_and_fields(tmp_path):
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    profile = tmp_path / "coil.yaml"
    profile.write_text((root / "hardware_profiles" / "millirobot_sim.yaml").read_text()
                       .replace("coil_current_a: 6.0", "coil_curent_a: 6.0"))
    recipe_path = tmp_path / "milli.yaml"
    recipe_path.write_text((root / "recipes" / "bo_prior.yaml").read_text()
                           .replace("robot: {kind: millirobot, replica: 2}",
                                    f"robot: {{kind: millirobot, replica: 2, profile: {profile}}}"))
    result = invoke(["validate", str(recipe_path)])
    assert result.exit_code == 2, result.output
    for said in (f"robot.profile: {profile}:15:3: limits.coil_curent_a: unknown field 'coil_curent_a'; "
                 "did you mean 'coil_current_a'?", f"robot.profile: {profile}:15:3: limits: missing required field"):
        assert said in result.stderr, result.stderr


@pytest.mark.parametrize("option, said", [
    ("space.dimensions.x.low=2", "space.dimensions.x: `low < high` must hold"),
    ("space.dimensions.x.step=0", "space.dimensions.x: `step > 0` must hold"),
])
def test_a_set_inside_a_mapping_a_check_refuses_is_named_beside_the_line_of_the_mapping(tmp_path, monkeypatch,
                                                                                        option, said):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "good.yaml"
    path.write_text(recipe())
    result = invoke(["validate", str(path), "--set", option])
    assert result.exit_code == 2, result.output + result.stderr
    assert f"error: {path}:5:" in result.stderr and said in result.stderr and f"(with --set {option})" in result.stderr


def test_a_profile_s_tracker_refuses_values_of_the_wrong_kind_as_a_recipe_s_does(tmp_path):
    from pathlib import Path

    from gaitctl.core.errors import InputError
    from gaitctl.core.profiles import load_profile

    root = Path(__file__).resolve().parents[1]
    path = tmp_path / "rig.yaml"
    path.write_text((root / "hardware_profiles" / "millirobot_rig.yaml").read_text().replace("device: 0", "device: false"))
    with pytest.raises(InputError, match=r"rig.yaml:30:\d+: tracker.device: expected a number, not false"):
        load_profile(path)
