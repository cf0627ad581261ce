import json
from pathlib import Path

from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.runs.log import LOG_NAME, read_log

RECIPE = """
name: ex
seed: 2
robot: {kind: function, target: "helpers:bump", noise_std: 0.05}
space:
  dimensions:
    x: {low: 0, high: 1, unit: mm}
    y: {low: 0, high: 1, step: 0.25}
    k: 3
  constraints: ["x + y <= 1.8"]
optimiser: {kind: random}
budget: {trials: 5}
"""


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def test_each_dimension_is_swept_around_the_centre_with_repeats(tmp_path, write):
    recipe = write(RECIPE)
    result = invoke("explore-dimensions", recipe, "--around", "x=0.9,y=0.75", "--points", 6, "--repeats", 3,
                    "--output", tmp_path / "sweep", "-q")
    assert result.exit_code == 0, result.stderr
    trials = [r for r in read_log(tmp_path / "sweep" / LOG_NAME).records if r["type"] == "trial"]
    xs = [t["params"]["x"] for t in trials if t["params"]["y"] == 0.75]
    ys = [t["params"]["y"] for t in trials if t["params"]["x"] == 0.9]
    assert sorted(set(ys)) == [0.0, 0.25, 0.5, 0.75]  # y = 1.0 would break x + y <= 1.8
    assert len(xs) >= 6 and all(len(t["repeats"]) == 3 for t in trials)
    assert all(t["params"]["k"] == 3 for t in trials)
    data = json.loads(invoke("report", tmp_path / "sweep", "--format", "json").stdout)
    dims = data["explore"][0]["dimensions"]
    assert set(dims) == {"x", "y"} and all(p["n"] >= 3 for points in dims.values() for p in points)
    assert (tmp_path / "sweep" / "report" / "ex-sweep-explore.png").exists()  # recipe name + run folder


def test_around_the_best_of_a_run_and_only_some_dimensions(tmp_path, write):
    recipe = write(RECIPE)
    assert invoke("run", recipe, "--output", tmp_path / "run", "-q").exit_code == 0
    best = max((r for r in read_log(tmp_path / "run" / LOG_NAME).records if r["type"] == "trial"),
               key=lambda r: r["score"])
    result = invoke("explore-dimensions", recipe, "--around", f"best-of:{tmp_path / 'run'}", "--dimensions", "y",
                    "--output", tmp_path / "sweep", "-q")
    assert result.exit_code == 0, result.stderr
    trials = [r for r in read_log(tmp_path / "sweep" / LOG_NAME).records if r["type"] == "trial"]
    assert {t["params"]["x"] for t in trials} == {best["params"]["x"]}
    assert len(trials) == len({t["params"]["y"] for t in trials})
    result = invoke("report", tmp_path)
    assert result.exit_code == 0, result.stderr
    figures = {Path(f).name for f in result.stderr.split("figures: ")[1].strip().split(", ")}
    assert figures == {"ex-run-learning-curve.png", "ex-sweep-explore.png"}  # a sweep is no learning run
    assert not list((tmp_path / "sweep" / "report").glob("*learning-curve*"))


def test_a_centre_outside_the_space_is_bad_input(tmp_path, write):
    recipe = write(RECIPE)
    result = invoke("explore-dimensions", recipe, "--around", "x=2", "--output", tmp_path / "sweep")
    assert result.exit_code == 2 and "optimiser.centre" in result.stderr and not (tmp_path / "sweep").exists()
    result = invoke("explore-dimensions", recipe, "--around", "x", "--output", tmp_path / "sweep")
    assert result.exit_code == 2 and "name=value" in result.stderr


def test_every_sweep_measures_the_centre_among_its_values():
    from gaitctl.core.space import ParameterSpace, SpaceSpec
    from gaitctl.optimisers.explore import ExploreConfig, sweep_points
    from gaitctl.systems.quadratot.space import SINE5_DIMENSIONS, STARTING_VECTORS

    space = ParameterSpace.from_spec(SpaceSpec.model_validate({"dimensions": SINE5_DIMENSIONS}))
    centre = STARTING_VECTORS["a"]
    points = sweep_points(space, ExploreConfig(centre=centre, points=10))
    assert len(points) == 55  # 10 values and the centre, for each of the five dimensions
    for i, name in enumerate(space.names):
        sweep = points[11 * i:11 * (i + 1)]
        assert all(p[n] == centre[n] for p in sweep for n in space.names if n != name)
        swept = [p[name] for p in sweep]
        assert centre[name] in swept and swept == sorted(swept), name


CHOICES = """
name: gaits
seed: 3
robot: {kind: function, target: "gaitctl.systems.functions.objectives:gaussian_bump"}
space:
  dimensions:
    x: {low: 0, high: 1}
    y: {low: 0, high: 1, step: 0.5}
    gait: {choices: [trot, pace, bound]}
    mode: fast
  constraints: ["x + y <= 1.8"]
optimiser: {kind: random}
budget: {trials: 3}
"""


def test_a_swept_choice_has_a_point_per_value_in_the_recipes_order(tmp_path, write):
    recipe = write(CHOICES)
    result = invoke("explore-dimensions", recipe, "--around", "gait=pace", "--points", 3, "--repeats", 1,
                    "--output", tmp_path / "sweep", "-q")
    assert result.exit_code == 0, result.stderr
    result = invoke("report", tmp_path / "sweep", "--format", "json")
    assert result.exit_code == 0, result.stderr
    dims = json.loads(result.stdout)["explore"][0]["dimensions"]
    assert [(p["value"], p["centre"]) for p in dims["gait"]] == [("trot", False), ("pace", True), ("bound", False)]
    assert [p["value"] for p in dims["x"]] == [0.0, 0.5, 1.0] and set(dims) == {"x", "y", "gait"}
    assert (tmp_path / "sweep" / "report" / "gaits-sweep-explore.png").exists()
    for form in ("table", "csv", "md"):
        assert invoke("report", tmp_path, "--format", form).exit_code == 0, form


def test_a_choice_held_at_the_centre_is_compared_by_equality(tmp_path, write):
    recipe = write(CHOICES)
    result = invoke("explore-dimensions", recipe, "--around", "gait=bound", "--dimensions", "y", "--repeats", 1,
                    "--output", tmp_path / "sweep", "-q")
    assert result.exit_code == 0, result.stderr
    dims = json.loads(invoke("report", tmp_path / "sweep", "--format", "json").stdout)["explore"][0]["dimensions"]
    assert {name: [p["value"] for p in points] for name, points in dims.items()} == {"y": [0, 0.5, 1]}


def test_a_trial_without_a_value_for_a_dimension_is_bad_input(tmp_path, write):
    from gaitctl.runs.log import encode_record

    recipe = write(CHOICES)
    assert invoke("explore-dimensions", recipe, "--around", "gait=pace", "--output", tmp_path / "sweep",
                  "-q").exit_code == 0
    records = read_log(tmp_path / "sweep" / LOG_NAME).records
    trial = next(r for r in records if r["type"] == "trial")
    for record in records:  # its start too: a trial record must have its trial_start's params
        if record["type"] in ("trial_start", "trial") and record["trial"] == trial["trial"]:
            record["params"].pop("gait", None)
    (tmp_path / "sweep" / LOG_NAME).write_bytes(b"".join(encode_record(r) for r in records))
    result = invoke("report", tmp_path / "sweep")
    assert result.exit_code == 2, result.output
    assert f"trial {trial['trial']} has no value for gait" in result.stderr and "internal" not in result.stderr
