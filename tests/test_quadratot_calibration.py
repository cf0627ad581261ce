"""The MuJoCo QuadraTot against the real robot's logs: calibration.json is what
recipes/quadratot/fit_model.py computes (checked on a stated cheap part: a few walks of its
held-out and training gaits, and every held-out metric from the stored walks), the metrics
read held-out gaits only, and the docs' generated sections are the scripts'."""

import json
import re
import sys
from dataclasses import replace

import numpy as np
import pytest
from conftest import ROOT
from helpers import recipe_script
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.report.docsections import section_body
from gaitctl.rigs.servo_profile import ServoProfile
from gaitctl.core.profiles import load_profile
from gaitctl.systems.quadratot import simulator
from gaitctl.systems.quadratot.simulator import CALIBRATION, Body, calibrated_body

FITTED = json.loads(CALIBRATION.read_text())
PROFILE = load_profile(ROOT / "hardware_profiles" / "quadratot_sim.yaml", ServoProfile)


def _script(name):
    sys.path.insert(0, str(ROOT / "recipes" / "quadratot"))  # fit_model imports fit_surrogate beside it
    return recipe_script("quadratot", name)


@pytest.fixture(scope="module")
def fit_model():
    return _script("fit_model")


@pytest.fixture(scope="module")
def logs(fit_model):
    return fit_model.read_logs()


def test_the_splits_hold_out_whole_logs_and_the_json_is_of_these_logs(fit_model, logs):
    assert FITTED["logs_sha256"] == fit_model.logs_sha256()
    names = sorted(log.name for log in logs)
    for name, (train, test, every) in fit_model.splits(logs).items():
        trained, tested = {log.name for log in train}, {log.name for log in test}
        assert not trained & tested and sorted(trained | tested) == names
        stored = FITTED["splits"][name]
        assert stored["metrics"]["test"] == [log.name for log in test] == list(stored["predicted"])
        assert sorted(stored["training_gaits"]) == sorted(trained)
    forward = fit_model.splits(logs)["held_out"]
    assert {log.name for log in forward[0]} == {"random_a", "random_b", "random_c"} and len(forward[1]) == 17


@pytest.mark.parametrize("split", ["held_out", "reverse"])
def test_the_held_out_metrics_are_the_stored_walks_of_held_out_gaits_only(fit_model, logs, split):
    train, test, _ = fit_model.splits(logs)[split]
    stored = FITTED["splits"][split]
    predicted = {k: np.array(v) for k, v in stored["predicted"].items()}
    assert json.loads(json.dumps(fit_model.held_out_metrics(predicted, train, test))) == stored["metrics"]
    # the training logs' gaits and speeds count for nothing but the mean baseline: scrambled
    # (their mean kept), and with predictions of them added, every held-out number is the same
    scrambled = [replace(log, gaits=log.gaits[::-1] * 0, gait_speeds=log.gait_speeds[::-1] * 0 + 7) for log in train]
    walked = {**predicted, **{log.name: np.arange(len(log.gaits)) + 99.0 for log in train}}
    assert fit_model.held_out_metrics(walked, scrambled, test) == fit_model.held_out_metrics(predicted, train, test)
    # and a training log among the tested ones would show
    leaky = fit_model.held_out_metrics(walked, train, test + train[:1])
    assert leaky["test_gaits"] != stored["metrics"]["test_gaits"]


def test_the_stored_walks_are_this_models_walks_with_their_seeds(fit_model, logs):
    """The cheap part of the fit again: the first three gaits of two held-out logs with the
    stored body, and the fit's cost of the first three training gaits of each split."""
    assert calibrated_body() == Body(**FITTED["body"]) == Body(**FITTED["splits"]["held_out"]["body"]) != Body()
    walker = fit_model.Walker(logs, None)
    by_name = {log.name: log for log in logs}
    for name in ("linear_regression_a", "explore_b"):
        part = [(by_name[name], np.arange(3))]
        assert walker.speeds(Body(**FITTED["body"]), part)[0] == \
            pytest.approx(FITTED["splits"]["held_out"]["predicted"][name][:3], abs=1e-8)
    train, _, every = fit_model.splits(logs)["reverse"]
    assert every == fit_model.REVERSE_EVERY == FITTED["splits"]["reverse"]["training_every"]
    assert FITTED["splits"]["reverse"]["training_gaits"] == \
        {log.name: len(indices) for log, indices in fit_model.training_parts(train, every)}


def test_the_fit_beats_its_unfitted_body_on_its_training_gaits():
    for split in FITTED["splits"].values():
        assert split["cost"] < split["unfitted_cost"] and split["evaluations"] > 20


def test_the_calibration_section_of_the_docs_is_what_the_scripts_write():
    update_docs = _script("update_docs")
    text = (ROOT / "docs" / "quadratot.md").read_text()
    wrote = {}
    update_docs.replace_section = lambda doc, name, body, script: wrote.setdefault(name, body)
    update_docs.write_calibration(FITTED)
    wrote["robot's table 1"] = update_docs.robot_logs()
    assert set(wrote) == {"calibration table", "speed bands", "robot's table 1"}
    for name, body in wrote.items():
        assert section_body(ROOT / "docs" / "quadratot.md", name, update_docs.SCRIPT) == body.strip(), name
    comparison = re.search(r"<!-- comparison: generated by recipes/quadratot/update_docs.py -->\n(.*?)"
                           r"<!-- end of comparison -->", text, re.S)[1]
    if update_docs.SIM_RESULTS.exists():  # the runs are not committed: compared where they are
        assert comparison == update_docs.comparison()
    assert "correlate at" in comparison and ("Moved by two places" in comparison or "No strategy moved" in comparison)


def test_the_servos_goal_moves_at_their_moving_speed():
    """A step of 300 units on one inner joint: the joint follows at the servo's moving speed
    (10 rpm, about 205 units/s, as the original code set it), not at once."""
    home = np.array([s.home for s in PROFILE.servos], dtype=float)
    step = np.repeat(home[None, :], 25, axis=0)
    step[:, 0] -= 300

    def moved(body):
        reads = simulator.walk(step, PROFILE, 0.9, 0.0, np.random.default_rng(0), body).reads
        first = reads[(reads[:, 1] == 0) & (reads[:, 0] <= 0.3)]
        return abs(first[-1, 2] - home[0]), first[-1, 0]

    slow, when = moved(Body())
    assert slow <= Body().moving_speed_rpm * 6 / (300 / 1023) * when + 15  # rpm -> units/s, plus the tracking lag
    assert moved(replace(Body(), moving_speed_rpm=114.0))[0] > 2 * slow


@pytest.mark.parametrize("body, field", [("{kp: -1}", "robot.body.kp"), ("{stiffness: 3}", "robot.body.stiffness"),
                                         ("{inner_sign: 0.5}", "robot.body.inner_sign")])
def test_a_bad_body_option_exits_2_naming_the_field(write, body, field):
    recipe = write(f"""
        name: q
        robot: {{kind: quadratot, body: {body}}}
        space: {{dimensions: {{amplitude: 100, wavelength: 2, scale: 1, front_back: 0, left_right: 0}}}}
        optimiser: {{kind: random}}
        budget: {{trials: 1}}
        """)
    result = CliRunner().invoke(app, ["validate", str(recipe)])
    assert result.exit_code == 2 and f"{recipe}:" in result.stderr and field in result.stderr, result.stderr


def test_a_body_option_replaces_the_calibrated_value_and_keeps_the_others():
    from gaitctl.core.space import ParameterSpace, SpaceSpec
    from gaitctl.systems.quadratot.robot import Quadratot, QuadratotConfig
    from gaitctl.systems.quadratot.space import SINE5_DIMENSIONS

    space = ParameterSpace.from_spec(SpaceSpec.model_validate({"dimensions": SINE5_DIMENSIONS}))
    robot = Quadratot(QuadratotConfig(body={"kp": 5.0}), space=space)
    robot.connect()
    assert robot.body == replace(calibrated_body(), kp=5.0)
    # a 12 s run's distance is counted over the 10 s of gait between the ramps, as the logs' factor is
    run = robot.execute({"amplitude": 200, "wavelength": 2, "scale": 1, "front_back": 1, "left_right": 1},
                        np.random.default_rng(0))
    assert run.truth == pytest.approx(run.observations["distance_m"] / PROFILE.body_length_m * 6)
