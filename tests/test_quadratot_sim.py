"""SineModel5/7, the servo safety layer, and the MuJoCo QuadraTot."""

import numpy as np
import pytest
from conftest import ROOT

from gaitctl.core.profiles import load_profile
from gaitctl.core.space import ParameterSpace, SpaceSpec
from gaitctl.rigs.servo_profile import ServoProfile
from gaitctl.rigs.servo_safety import ServoSafety
from gaitctl.systems.quadratot import simulator
from gaitctl.systems.quadratot.bump import RandomBump
from gaitctl.systems.quadratot.motion import SERVOS, sine_model5, sine_model7
from gaitctl.systems.quadratot.robot import Quadratot, QuadratotConfig
from gaitctl.systems.quadratot.space import SINE5_DIMENSIONS
from gaitctl.testing import RobotContract

PROFILE = load_profile(ROOT / "hardware_profiles" / "quadratot_sim.yaml", ServoProfile)
SPACE = ParameterSpace.from_spec(SpaceSpec.model_validate({"dimensions": SINE5_DIMENSIONS}))
GOOD = {"amplitude": 300, "wavelength": 1.5, "scale": -1.0, "front_back": 1.0, "left_right": -0.5}


def test_sine_model5_positions():
    params = {"amplitude": 100.0, "wavelength": 2.0, "scale": 0.5, "front_back": -1.0, "left_right": 0.5}
    t = np.array([0.5])  # a quarter period: s(t) = amplitude
    row = sine_model5(params, t)[0]
    # the original's multipliers: front left left_right, front right front_back,
    # back left left_right x front_back, back right 1
    m = np.array([0.5, -1.0, -0.5, 1.0])
    assert np.allclose(row[:4], 800 + 100 * m)
    assert np.allclose(row[4:8], 40 + 0.5 * 100 * m)
    assert row[8] == 512 and len(SERVOS) == 9


def _original_sine_model5(t, amp, tau, scale, mult_fb, mult_lr):
    """The original SineModel5.model, index by index: servos interleaved inner/outer per leg,
    legs in the order front left, front right, back right, back left, the centre last."""
    base = amp * np.sin(2 * np.pi * t / tau)
    ret = [512.0] * 9
    for i in (0, 2, 4, 6):
        ret[i], ret[i + 1] = base, base * scale
    for front, back in zip((0, 1, 2, 3), (4, 5, 6, 7)):
        ret[front] = mult_fb * ret[back]
    for left, right in zip((6, 7, 0, 1), (2, 3, 4, 5)):
        ret[left] = mult_lr * ret[right]
    for i in (0, 2, 4, 6):
        ret[i] += 800
        ret[i + 1] += 40
    return ret


def test_sine_model5_is_the_original_models_output_in_this_servo_order():
    rng = np.random.default_rng(5)
    legs = {"fl": 0, "fr": 1, "br": 2, "bl": 3}  # the original's leg index
    for _ in range(20):
        amp, tau, scale, fb, lr = rng.uniform([0, 0.5, -2, -1, -1], [400, 8, 2, 1, 1])
        t = rng.uniform(0, 12)
        ours = sine_model5({"amplitude": amp, "wavelength": tau, "scale": scale, "front_back": fb,
                            "left_right": lr}, np.array([t]))[0]
        original = _original_sine_model5(t, amp, tau, scale, fb, lr)
        for i, name in enumerate(SERVOS[:8]):
            kind, leg = name.split("_")
            assert ours[i] == pytest.approx(original[2 * legs[leg] + (kind == "outer")])
        assert ours[8] == original[8]


def test_sine_model7_shifts_the_outer_joints_and_the_back_legs():
    params = {"amplitude": 100.0, "wavelength": 2.0, "scale": 1.0, "front_back": 1.0, "left_right": 1.0,
              "outer_phase": np.pi / 2, "back_phase": np.pi}
    row = sine_model7(params, np.array([0.0]))[0]
    assert np.allclose(row[:4], [800, 800, 800, 800])
    assert np.allclose(row[4:8], [140, 140, -60, -60])


def test_sine_model7_at_zero_phases_is_sine_model5_and_its_recipe_learns_the_phases(tmp_path):
    from gaitctl.core.recipe import load_recipe
    from gaitctl.runs.log import LOG_NAME, read_log
    from gaitctl.runs.runner import run
    from gaitctl.systems.quadratot.space import SINE7_DIMENSIONS

    t = np.linspace(0, 12, 601)
    gait = {"amplitude": 180.0, "wavelength": 1.7, "scale": -0.6, "front_back": 0.4, "left_right": -0.8}
    assert np.array_equal(sine_model7({**gait, "outer_phase": 0.0, "back_phase": 0.0}, t), sine_model5(gait, t))
    recipe = load_recipe(ROOT / "recipes" / "quadratot" / "sim_sine7_gaussian_hill_climb.yaml",
                         {"budget.trials": 4, "robot.duration_s": 2.0})
    assert set(recipe.space.dimensions) == set(SINE7_DIMENSIONS)
    assert {n: (d.low, d.high) for n, d in recipe.space.dimensions.items()} == \
        {n: (d["low"], d["high"]) for n, d in SINE7_DIMENSIONS.items()}
    run(recipe, tmp_path / "run")
    trials = [r for r in read_log(tmp_path / "run" / LOG_NAME).records if r["type"] == "trial"]
    assert len(trials) == 4 and trials[0]["params"]["outer_phase"] == 0
    assert any(t["params"]["outer_phase"] != 0 and t["params"]["back_phase"] != 0 for t in trials[1:])
    assert all(t["score"] >= 0 for t in trials)
    from gaitctl.runs.sources import read_run
    from gaitctl.systems.quadratot import report as quadratot

    assert quadratot.extract([read_run(str(tmp_path / "run"))]) is None  # no SineModel5 run for Table 1


def test_the_safety_layer_clamps_limits_slew_and_ramps_in_and_out():
    safety = ServoSafety(PROFILE)
    t = np.arange(600) / 50.0
    wanted = sine_model5({"amplitude": 400.0, "wavelength": 0.5, "scale": 2.0, "front_back": 1.0, "left_right": -1.0}, t)
    safe = safety.run(wanted, 12.0)
    low = np.array([s.min for s in PROFILE.servos])
    high = np.array([s.max for s in PROFILE.servos])
    home = np.array([s.home for s in PROFILE.servos])
    assert np.all(safe >= low) and np.all(safe <= high)
    assert np.max(np.abs(np.diff(safe, axis=0))) <= PROFILE.limits.slew_units_per_s / PROFILE.limits.control_hz + 1e-9
    assert np.allclose(safe[0], home, atol=PROFILE.limits.slew_units_per_s / 50) and np.allclose(safe[-1], home)
    assert len(safe) > len(wanted)  # it holds the return to rest after the run


def test_every_simulated_command_has_passed_the_safety_layer(monkeypatch):
    seen = []
    real = simulator.walk
    monkeypatch.setattr("gaitctl.systems.quadratot.robot.walk", lambda positions, *a, **k: seen.append(positions) or real(positions, *a, **k))
    robot = Quadratot(QuadratotConfig(duration_s=3.0), space=SPACE)
    robot.connect()
    robot.execute({"amplitude": 400, "wavelength": 0.5, "scale": 2, "front_back": 1, "left_right": 1}, np.random.default_rng(0))
    low = np.array([s.min for s in PROFILE.servos])
    high = np.array([s.max for s in PROFILE.servos])
    assert seen and np.all(seen[0] >= low) and np.all(seen[0] <= high)


def speed(params, seed=0):
    robot = Quadratot(QuadratotConfig(), space=SPACE)
    robot.connect()
    return robot.execute(params, np.random.default_rng(seed)).truth


def test_standing_still_goes_nowhere():
    assert speed({**GOOD, "amplitude": 0.0}) < 0.3


def test_the_floor_friction_is_what_the_feet_grip():
    def on(friction):
        robot = Quadratot(QuadratotConfig(friction=friction, friction_spread=0.0, servo_noise=0.0), space=SPACE)
        robot.connect()
        return robot.execute(GOOD, np.random.default_rng(0)).truth

    assert on(0.5) != on(0.8) != on(0.99)  # the floor's friction, not the larger of floor and foot


def test_runs_vary_with_the_floor_and_the_servos_but_repeat_with_the_seed():
    assert speed(GOOD, 1) == speed(GOOD, 1)
    assert speed(GOOD, 1) != speed(GOOD, 2)


def test_the_profile_must_name_the_nine_servos_in_order(tmp_path, write):
    text = (ROOT / "hardware_profiles" / "quadratot_sim.yaml").read_text().replace("inner_fl", "hip_fl")
    (tmp_path / "odd.yaml").write_text(text)
    recipe = write(f"""
        name: q
        robot: {{kind: quadratot, profile: {tmp_path / 'odd.yaml'}}}
        space: {{dimensions: {{amplitude: 100, wavelength: 2, scale: 1, front_back: 0}}}}
        optimiser: {{kind: random}}
        budget: {{trials: 1}}
        """)
    from gaitctl.core.errors import InputError
    from gaitctl.core.recipe import load_recipe
    with pytest.raises(InputError) as caught:
        load_recipe(recipe)
    assert "the servos must be" in str(caught.value) and "needs a dimension 'left_right'" in str(caught.value)


def test_the_random_bump_peaks_at_its_seeded_centre():
    bump = RandomBump(peak=100, width=0.2, centre_seed=3)
    centre = {n: d["low"] + bump.centre[n] * (d["high"] - d["low"]) for n, d in SINE5_DIMENSIONS.items()}
    assert bump(centre) == pytest.approx(100)
    assert RandomBump(centre_seed=3).centre == bump.centre != RandomBump(centre_seed=4).centre


class TestQuadratotContract(RobotContract):
    kind = "quadratot"
    options = {"duration_s": 2.0}
    space_spec = {"dimensions": SINE5_DIMENSIONS}


def test_hyperneat_evolves_substrate_controllers_logs_genomes_and_resumes_identically(tmp_path):
    from gaitctl.core.recipe import load_recipe
    from gaitctl.runs.log import LOG_NAME, read_log
    from gaitctl.runs.runner import run

    recipe = load_recipe(ROOT / "recipes" / "quadratot" / "sim_hyperneat.yaml",
                         {"optimiser.population": 4, "budget.trials": 10, "robot.duration_s": 2.0})
    run(recipe, tmp_path / "reference")
    data = (tmp_path / "reference" / LOG_NAME).read_bytes()
    trials = [r for r in read_log(tmp_path / "reference" / LOG_NAME).records if r["type"] == "trial"]
    assert len(trials) == 10
    assert all(len(t["params"]["weights"]) == 9 and len(t["params"]["weights"][0]) == 3 for t in trials)
    assert all({"nodes", "connections"} <= set(t["params"]["genome"]) for t in trials)
    keys = [t["params"]["genome"]["key"] for t in trials]
    assert keys[:4] == [1, 2, 3, 4] and max(keys[4:8]) > 4  # a second generation was bred (elites kept)
    cut = [i + 1 for i, b in enumerate(data) if b == ord("\n")][14]
    (tmp_path / "cut").mkdir()
    (tmp_path / "cut" / LOG_NAME).write_bytes(data[:cut])
    run(recipe, tmp_path / "cut", resume=True)
    resumed = [r for r in read_log(tmp_path / "cut" / LOG_NAME).records if r["type"] == "trial" and r["status"] == "completed"]
    assert [t["params"] for t in resumed] == [t["params"] for t in trials]


def test_the_reports_hand_coded_number_labels_real_logs_only(tmp_path, write):
    import json

    from typer.testing import CliRunner

    from gaitctl.apps.cli import app

    recipe = write(f"""
name: sim-random
seed: 1
robot: {{kind: quadratot, duration_s: 2.0, profile: {ROOT / "hardware_profiles" / "quadratot_sim.yaml"}}}
space: {{dimensions: {json.dumps(SINE5_DIMENSIONS)}}}
optimiser: {{kind: random, start_vector: a}}
budget: {{trials: 2}}
""")
    assert CliRunner().invoke(app, ["run", str(recipe), "--output", str(tmp_path / "run"), "-q"]).exit_code == 0
    result = CliRunner().invoke(app, ["report", str(tmp_path / "run"), "--format", "json"])
    data = json.loads(result.stdout)
    assert data["quadratot"]["hand_coded"] is None  # 5.16 is the paper's robot, never a simulated row
    md = CliRunner().invoke(app, ["report", str(tmp_path / "run"), "--format", "md"]).stdout
    assert "Random search" in md and "hand-coded" not in md


@pytest.mark.parametrize("duration, warned", [(2.0, True), (2.05, False)])
def test_a_trial_of_at_most_two_ramps_is_run_with_a_warning_naming_file_line_field_and_ramp(
        tmp_path, write, duration, warned):
    import json

    from typer.testing import CliRunner

    from gaitctl.apps.cli import app

    profile = ROOT / "hardware_profiles" / "quadratot_sim.yaml"
    recipe = write(f"""
name: short
seed: 1
robot:
  kind: quadratot
  duration_s: {duration}
  profile: {profile}
space: {{dimensions: {json.dumps(SINE5_DIMENSIONS)}}}
optimiser: {{kind: random}}
budget: {{trials: 1}}
""")
    assert PROFILE.limits.ramp_s == 1.0  # two ramps: 2 s
    warning = (f"warning: {recipe}:5:15: robot.duration_s: {duration:g} s is at most two ramps of ramp_s 1 s "
               f"({profile})")
    for args in (["validate", str(recipe)], ["run", str(recipe), "--output", str(tmp_path / "run"), "-q"]):
        result = CliRunner().invoke(app, args)
        assert result.exit_code == 0, result.stderr  # a short trial may be meant: said, not refused
        assert (warning in result.stderr) is warned, result.stderr
