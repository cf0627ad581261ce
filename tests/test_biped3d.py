"""The 3-D biped (body3d.py, walker3d.py): a passive step at the calibrated gait, the contact and
servo figures a step reports, the torque limit, a foot held down, the recipe's body options,
resume, and the physics timestep."""

import json

import numpy as np
import pytest
from helpers import recipe_script
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.space import ParameterSpace, Structured
from gaitctl.core.trial import FinishedTrial, Measurement, TrialStatus
from gaitctl.systems.biped.body3d import CALIBRATION, calibrated
from gaitctl.systems.biped.model import FLAT, Body, Terrain
from gaitctl.systems.biped.robot import Biped, BipedConfig, walker_for
from gaitctl.systems.biped.tiles import ZERO_ROLL, ZERO_VELOCITY, TilePolicy, passive
from gaitctl.systems.biped.walker import Noise, State, Walker
from gaitctl.systems.biped.walker3d import Walker3D

QUIET = Noise(0.0, 0.0, 0.0)
RAMP = Terrain(ramp=0.027)
SPACE = ParameterSpace({"policy": Structured(structured=True), "noise": Structured(structured=True)})


def fitted():
    return json.loads(CALIBRATION.read_text())


def walk(walker, steps, policy=None, terrain=RAMP, start=1.0, seed=0):
    state, rng, out = State.crossing(start), np.random.default_rng(seed), []
    for _ in range(steps):
        step, state = walker.step(state, policy or passive(), terrain, rng)
        out.append(step)
        if step.outcome != "crossed":
            break
    return out, state


def test_a_passive_step_down_the_ramp_crosses_at_the_calibrated_gait():
    targets = {row["target"]: row for row in fitted()["targets"]}
    steps, _ = walk(Walker3D(calibrated(), noise=QUIET), 12)
    assert [s.outcome for s in steps] == ["crossed"] * 12
    judged = steps[-6:]
    assert np.mean([s.duration for s in judged]) == pytest.approx(targets["duration"]["model"], rel=0.02)
    assert np.mean([s.true_roll_velocity for s in judged]) == pytest.approx(targets["roll_velocity"]["model"],
                                                                            rel=0.02)
    assert all(s.touchdowns >= 1 and s.airtime > 0.1 for s in judged)


def test_a_step_reports_its_contact_forces_torques_and_slips_within_the_physics():
    body = calibrated()
    steps, _ = walk(Walker3D(body, noise=Noise()), 4)
    weight = body.mass * 9.81
    for s in steps:
        assert 0.0 < s.friction_demand <= body.mu + 1e-6
        assert 0.0 <= s.min_normal < weight
        assert 0.0 < s.max_ankle_torque <= body.servo_torque + 1e-9
        assert isinstance(s.slips, int) and 0 <= s.slips
    frontal, _ = Walker(Body(), noise=QUIET).step(State.crossing(1.0), passive(), FLAT, np.random.default_rng(0))
    assert frontal.friction_demand is frontal.min_normal is frontal.max_ankle_torque is frontal.slips is None


def test_a_command_beyond_the_servos_torque_gives_the_torque_limit():
    body = calibrated(servo_torque=0.3)
    leaning = TilePolicy(ZERO_ROLL, ZERO_VELOCITY, [10.0] * (ZERO_ROLL.tiles * ZERO_VELOCITY.tiles))
    step, _ = Walker3D(body, noise=QUIET).step(State.crossing(0.5), leaning, FLAT, np.random.default_rng(0))
    assert step.max_ankle_torque == pytest.approx(0.3, rel=1e-6)
    free, _ = Walker3D(calibrated(), noise=QUIET).step(State.crossing(0.5), leaning, FLAT, np.random.default_rng(0))
    assert 0.3 < free.max_ankle_torque <= 1.5


class _HeldDown(Walker3D):
    """A hand holds the right foot on the floor with 100 N."""

    def forces(self, sim, side, torque):
        super().forces(sim, side, torque)
        sim.data.xfrc_applied[sim.feet[1], 2] = -100.0


def test_a_foot_held_down_cannot_take_a_walking_step():
    steps, _ = walk(_HeldDown(calibrated(), noise=QUIET), 3)
    assert all(s.airtime < 0.02 for s in steps)
    walking, _ = walk(Walker3D(calibrated(), noise=QUIET), 3)
    assert all(s.airtime > 0.1 for s in walking)


RECIPE = """name: biped-3d
seed: 5
robot: {kind: biped, model: mujoco%s}
space:
  dimensions:
    policy: {structured: true}
    noise: {structured: true}
optimiser: {kind: actor_critic}
budget: {trials: 2}
"""


@pytest.mark.parametrize("body, field, fragment", [
    ("mu: 0", "robot.body.mu", "greater than 0"),
    ("servo_torque_nm: -1.5", "robot.body.servo_torque_nm", "greater than 0"),
    ("servo_speed_rpm: 0", "robot.body.servo_speed_rpm", "greater than 0"),
    ("foot_width_m: 0.09", "robot.body", "the feet overlap: foot_width_m (0.09) must be less than foot_spacing_m"),
])
def test_bad_body_options_are_located_exit_2_errors(tmp_path, monkeypatch, body, field, fragment):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "recipe.yaml"
    path.write_text(RECIPE % f", body: {{{body}}}")
    for command in ("validate", "run"):
        result = CliRunner().invoke(app, [command, str(path)])
        assert result.exit_code == 2, result.output + result.stderr
        assert f"{path}:3:" in result.stderr and field in result.stderr and fragment in result.stderr, result.stderr
        assert "Traceback" not in result.stderr
    assert not (tmp_path / "results").exists()


def test_the_3d_model_without_mujoco_is_a_recipe_error_naming_what_to_install(tmp_path, monkeypatch):
    import sys

    monkeypatch.chdir(tmp_path)
    path = tmp_path / "recipe.yaml"
    path.write_text(RECIPE % "")
    monkeypatch.setitem(sys.modules, "mujoco", None)  # not importable
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2 and "Traceback" not in result.stderr
    assert f"{path}:3:" in result.stderr and "needs MuJoCo" in result.stderr, result.stderr
    assert "pip install 'gaitctl[biped]'" in result.stderr
    path.write_text(RECIPE.replace("model: mujoco", "model: frontal") % "")
    assert CliRunner().invoke(app, ["validate", str(path)]).exit_code == 0  # the frontal model needs nothing


def test_the_config_picks_the_simulator_and_passes_the_body_options():
    assert isinstance(walker_for(BipedConfig()), Walker)
    walker = walker_for(BipedConfig(model="mujoco", body={"mu": 0.5, "servo_torque_nm": 1.2, "servo_speed_rpm": 30,
                                                         "foot_spacing_m": 0.09, "foot_width_m": 0.05}))
    b = walker.body
    assert isinstance(walker, Walker3D)
    assert (b.mu, b.servo_torque, b.foot_spacing, b.foot_width) == (0.5, 1.2, 0.09, 0.05)
    assert b.servo_speed == pytest.approx(np.pi) and b.foot_radius == calibrated().foot_radius


def test_a_state_without_physics_stands_on_both_feet_and_one_with_it_round_trips():
    walker = Walker3D(calibrated(), noise=QUIET)
    step, end = walker.step(State(), passive(), FLAT, np.random.default_rng(0))
    assert step.outcome == "halted" and step.duration < 0.5 and step.touchdowns == 0
    normal, _, _, other = walker.sim(FLAT).contacts()
    weight = calibrated().mass * 9.81
    assert normal[0] == pytest.approx(weight / 2, rel=0.05) == normal[1] and not other
    assert State.from_list(json.loads(json.dumps(end.as_list()))) == end and end.physics


def _robot():
    return Biped(BipedConfig(model="mujoco", start_roll_velocity=0.9), space=SPACE, seed=0)


def test_a_resumed_run_walks_on_exactly_as_the_whole_run():
    policy = passive()
    params = {"policy": policy.as_params(), "noise": [0.0] * policy.size}
    whole, trials = _robot(), []
    for i in range(6):
        execution = whole.execute(params, np.random.default_rng(i))
        observations = json.loads(json.dumps(execution.observations))  # as the log keeps them
        trials.append(FinishedTrial(i, params, TrialStatus.COMPLETED, execution.truth,
                                    (Measurement(execution.truth, observations),)))
    assert len(trials[2].observations["state"]) > 10
    resumed = _robot()
    for trial in trials[:3]:
        resumed.replay(trial)
    for i in range(3, 6):
        again = json.loads(json.dumps(resumed.execute(params, np.random.default_rng(i)).observations))
        assert again == trials[i].observations


def test_a_smaller_physics_timestep_gives_the_same_steps():
    """1 ms (the model's) against 0.5 ms: the gait to a few milliseconds, hundredths of a rad/s and
    millimetres of step; the lowest normal force, read once a control period through the
    touch-downs, to 3 N of 28."""
    coarse, _ = walk(Walker3D(calibrated(), noise=QUIET), 3)
    walker = Walker3D(calibrated(), noise=QUIET, timestep=0.0005)
    fine, _ = walk(walker, 3)
    assert walker.sim(RAMP).model.opt.timestep == 0.0005 and walker.sim(RAMP).substeps == 20
    assert [s.outcome for s in fine] == [s.outcome for s in coarse] == ["crossed"] * 3
    for a, b in zip(coarse, fine):
        assert a.duration == pytest.approx(b.duration, abs=0.005)
        assert a.true_roll_velocity == pytest.approx(b.true_roll_velocity, abs=0.04)
        assert a.airtime == pytest.approx(b.airtime, abs=0.01)
        assert a.advance == pytest.approx(b.advance, abs=0.002)
    for a, b in zip(coarse[:2], fine[:2]):
        assert a.min_normal == pytest.approx(b.min_normal, abs=3.0)


def test_the_terrain_tilts_gravity_damps_the_roll_and_draws_each_foothold():
    walker = Walker3D(calibrated(), noise=QUIET)
    gravity = walker.sim(Terrain(ramp=0.027, lateral_slope=0.02)).model.opt.gravity
    assert gravity[0] == pytest.approx(9.81 * np.sin(0.027)) and gravity[1] < 0 and gravity[2] < -9.7
    plain, _ = walk(Walker3D(calibrated(), noise=QUIET), 3)
    carpet, _ = walk(Walker3D(calibrated(), noise=QUIET), 3, terrain=RAMP.with_changes(rolling_damping=0.05))
    assert carpet[-1].true_roll_velocity < plain[-1].true_roll_velocity - 0.1
    bumpy = RAMP.with_changes(bumps_mm=2.0)
    steps, end = walk(Walker3D(calibrated(), noise=QUIET), 2, terrain=bumpy)
    lanes = end.physics[-9:-7]  # the lanes' heights, left and right
    assert steps[0].outcome == "crossed" and 0 < abs(lanes[0]) < 0.008 and 0 < abs(lanes[1]) < 0.008
    assert lanes[0] != lanes[1]


def test_rolling_too_fast_tips_the_robot_over_its_soles_outer_edge():
    body = calibrated()
    step, _ = Walker3D(body, noise=QUIET).step(State.crossing(2.0), passive(), FLAT, np.random.default_rng(0))
    # caught as the centre of mass passes the edge (~0.3 rad), not when a leg reaches the floor
    assert step.outcome == "fell" and step.true_roll_velocity == 0.0 and body.edge_roll < step.roll < 0.4
    slow, _ = Walker3D(body, noise=QUIET).step(State.crossing(1.0), passive(), FLAT, np.random.default_rng(0))
    assert slow.outcome == "crossed"


def test_the_contact_time_constant_sets_how_far_the_standing_robot_sinks_into_the_floor():
    depths = []
    for contact_time in (0.002, 0.01):
        walker = Walker3D(calibrated(contact_time=contact_time), noise=QUIET)
        walker.step(State(), passive(), FLAT, np.random.default_rng(0))
        data = walker.sim(FLAT).data
        assert walker.sim(FLAT).model.geom_solref[walker.sim(FLAT).soles[0], 0] == pytest.approx(contact_time)
        depths.append(-min(data.contact.dist[:data.ncon]))
    # MuJoCo's contact is a spring of stiffness ~1 / time constant^2: 5x the time, ~25x the depth
    assert 0.0 < depths[0] and depths[1] > 10 * depths[0]


def test_the_docs_calibration_residuals_are_what_the_calibrated_body_walks():
    """docs/biped.md's table of calibrate_3d.py's residuals against the passive gait the
    calibrated body walks now: the script's own `walk` at calibration3d.json's parameters."""
    import re

    from conftest import ROOT

    script = recipe_script("biped", "calibrate_3d")
    walked = script.walk(calibrated())
    docs = (ROOT / "docs" / "biped.md").read_text()
    for name, target, unit, what in script.TARGETS:
        row = re.search(rf"\| {re.escape(what)} \| {target:g} {unit} \| ([0-9.]+) {unit} \|", docs)
        assert row, what
        assert float(row.group(1)) == pytest.approx(walked[name], abs=5e-5), what
