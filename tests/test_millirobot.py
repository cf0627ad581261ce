"""The millirobot waveform, coil currents and simulator, calibrated against the paper."""

import json
from dataclasses import replace

import numpy as np
import pytest
from conftest import ROOT

from gaitctl.core.profiles import load_profile
from gaitctl.core.recipe import load_recipe
from gaitctl.systems.millirobot import calibration, model, waveform
from gaitctl.systems.millirobot.robot import Millirobot, MillirobotConfig
from gaitctl.testing import RobotContract

HAND = {"B_max": 10, "f": 11, "alpha1": 30, "alpha2": 60}
SPACE = load_recipe(ROOT / "recipes" / "millirobot_space.yaml").space


def robot(**options):
    r = Millirobot(MillirobotConfig(**options), space=SPACE)
    r.connect()
    return r


def strides(r, params, n=10, seed=0):
    return np.array([r.execute(params, np.random.default_rng([seed, i])).truth for i in range(n)])


def expected(replica, surface, b, f, a1, a2):
    """Noise-free stride for arrays of parameters at one frequency (a coarse grid sweep)."""
    magnitude, angle = waveform.field(b[..., None], a1[..., None], a2[..., None], np.arange(240) / 240)
    cycle = model.steady_cycle(model.REPLICAS[replica], model.SURFACES[surface], f, magnitude, angle)
    return cycle.stride * (1 - model.trap_probability(model.SURFACES[surface], f, cycle))


@pytest.fixture(scope="module")
def coarse_grid():
    b, a1, a2 = np.meshgrid(np.arange(5, 13.0), np.arange(10, 51.0, 4), np.arange(40, 81.0, 4), indexing="ij")
    keep = a2 - a1 >= 3
    return b[keep], a1[keep], a2[keep]


def best_on(coarse_grid, replica, surface="smooth"):
    b, a1, a2 = coarse_grid
    best = (-np.inf, None)
    for f in SPACE.dimensions["f"].values():
        s = expected(replica, surface, b, f, a1, a2)
        i = int(np.argmax(s))
        if s[i] > best[0]:
            best = (float(s[i]), (b[i], f, a1[i], a2[i]))
    return best


# -- waveform --------------------------------------------------------------------------------
def test_waveform_follows_fig_2a():
    magnitude, angle = waveform.one_period(10, 11, 30, 60)
    assert len(magnitude) == round(1200 / 11)  # sampled at the controller's 1.2 kHz
    phase = np.arange(len(magnitude)) / len(magnitude)
    deg = np.degrees(angle)
    relaxed = phase < 0.2
    assert magnitude[relaxed].max() <= 4.0 and np.allclose(deg[relaxed], 30)
    rising = (phase >= 0.2) & (phase < 0.4)
    assert np.all(np.diff(magnitude[rising]) > 0) and np.allclose(deg[rising], 30)
    rotating = (phase >= 0.4) & (phase < 0.7)
    assert np.allclose(magnitude[rotating], 10) and np.all(np.diff(deg[rotating]) > 0)
    falling = (phase >= 0.7) & (phase < 0.95)
    assert np.all(np.diff(magnitude[falling]) < 0) and np.allclose(deg[falling], 60)
    assert np.all(magnitude[phase >= 0.95] == 0)  # reset before the next period
    assert magnitude.max() == pytest.approx(10)


def test_coil_currents_make_the_field_in_the_y_z_plane():
    profile = load_profile(ROOT / "hardware_profiles" / "millirobot_sim.yaml")
    magnitude, angle = waveform.one_period(12, 8, 20, 65)
    b = waveform.field_vector(magnitude, angle)
    currents = waveform.coil_currents(profile.actuation, b)
    assert currents.shape == (len(magnitude), 6)
    assert np.allclose(waveform.produced_field(profile.actuation, currents), b, atol=1e-9)
    assert np.allclose(b[:, 0], 0) and np.abs(currents).max() < profile.limits.coil_current_a


def test_the_coil_current_limit_caps_the_field_the_robot_feels(tmp_path):
    text = (ROOT / "hardware_profiles" / "millirobot_sim.yaml").read_text().replace("coil_current_a: 6.0",
                                                                                  "coil_current_a: 1.5")
    (tmp_path / "weak.yaml").write_text(text)
    weak = Millirobot(MillirobotConfig(profile=str(tmp_path / "weak.yaml"), variation=False), space=SPACE)
    weak.connect()
    strong = robot(variation=False)
    params = {"B_max": 12, "f": 8, "alpha1": 20, "alpha2": 65}
    limited = weak.execute(params, np.random.default_rng(0))
    assert limited.observations["current_limited"] is True
    assert limited.truth < strong.execute(params, np.random.default_rng(0)).truth


# -- calibration against the paper -------------------------------------------------------------
SMOOTH = model.SURFACES["smooth"]


def as_params(theta):
    return dict(zip(("B_max", "f", "alpha1", "alpha2"), theta))


@pytest.mark.parametrize("point", calibration.TABLE_I, ids=lambda p: p.label)
def test_each_table_i_optimum_gives_its_stride_within_15_percent_on_its_robot(point):
    noise_free = calibration.mean_stride(model.REPLICAS[point.replica], SMOOTH, [point.theta])[0]
    assert noise_free == pytest.approx(point.mean_mm, rel=0.15)
    # measured through the trial-to-trial perturbations, which lower the mean at a sharp peak
    # (the fit does not see them): 40 trials, within 20 %
    simulated = strides(robot(replica=point.replica), as_params(point.theta), n=40).mean()
    assert simulated == pytest.approx(point.mean_mm, rel=0.2)


@pytest.mark.parametrize("replica", [1, 2, 3])
def test_the_hand_tuned_set_gives_1_57_mm_within_its_std(replica):
    assert abs(strides(robot(replica=replica), HAND, n=20).mean() - 1.57) <= 0.38


def test_no_robot_has_a_much_better_optimum_than_table_i_nor_reaches_the_body_length(coarse_grid):
    for replica in (1, 2, 3):
        best_measured = max(p.mean_mm for p in calibration.TABLE_I if p.replica == replica)
        value, _ = best_on(coarse_grid, replica)
        assert value <= 1.25 * best_measured and value < 3.7


def test_the_robots_differ_as_table_i_says(coarse_grid):
    bests = [best_on(coarse_grid, r) for r in (1, 2, 3)]
    assert len({where for _, where in bests}) == 3
    grid = calibration.coarse_grid()
    landscapes = [calibration.mean_stride(model.REPLICAS[r], SMOOTH, grid) for r in (1, 2, 3)]
    assert np.corrcoef(landscapes)[np.triu_indices(3, 1)].max() < 0.8


@pytest.mark.parametrize("replica", [1, 2, 3])
def test_stride_is_not_monotonic_in_frequency_at_the_hand_tuned_angles(replica):
    curve = calibration.fig_2b(model.REPLICAS[replica])
    steps = np.sign(np.diff(curve))
    assert (steps > 0).any() and (steps < 0).any() and np.argmax(curve) not in (0, len(curve) - 1)
    assert curve[-1] <= 0.7 * curve.max()


def test_repeat_spread_matches_the_papers_in_root_mean_square():
    relative = []
    for point in calibration.TABLE_I + calibration.TABLE_II:
        s = strides(robot(replica=point.replica, surface=point.surface), as_params(point.theta), n=20)
        relative.append(s.std(ddof=1) / s.mean())
    paper = [p.std_mm / p.mean_mm for p in calibration.TABLE_I + calibration.TABLE_II]
    assert np.sqrt(np.mean(np.square(relative))) == pytest.approx(np.sqrt(np.mean(np.square(paper))), rel=0.5)


def test_the_loaded_foot_s_grip_shapes_the_landscape():
    body = model.REPLICAS[1]
    theta = [(12, 8, 20, 65)]
    tipping = calibration.mean_stride(replace(body, roll_tilt=body.roll_tilt / 2), SMOOTH, theta)
    assert abs(tipping[0] - calibration.mean_stride(body, SMOOTH, theta)[0]) > 0.1


def test_the_committed_residuals_are_the_model_s():
    fitted = json.loads(model.CALIBRATION.read_text())
    pairs = calibration.point_residuals(model.REPLICAS, model.SURFACES)
    assert [p.label for p, _ in pairs] == [r["point"] for r in fitted["residuals"]]
    assert [got for _, got in pairs] == pytest.approx([r["model_mm"] for r in fitted["residuals"]], abs=1e-3)


def test_rough_surface(coarse_grid):
    smooth_optimum, rough_optimum = calibration.TABLE_II
    on_rough = strides(robot(surface="rough"), as_params(smooth_optimum.theta), n=40).mean()
    assert on_rough == pytest.approx(0.93, rel=0.15)
    assert strides(robot(surface="rough"), as_params(rough_optimum.theta), n=40).mean() == pytest.approx(1.15, rel=0.15)
    value, (b, f, a1, a2) = best_on(coarse_grid, 1, "rough")
    assert 1.0 <= value <= 1.15 * 1.25 and f <= 2  # slow steps climb out of the cavities


def test_rough_surface_traps_fast_steps():
    r = robot(surface="rough")
    fast = [r.execute({"B_max": 12, "f": 16, "alpha1": 30, "alpha2": 60}, np.random.default_rng(i)) for i in range(20)]
    assert np.mean([e.observations["trapped_steps"] for e in fast]) > 3


def test_trajectory_artifact_is_the_filmed_com_track():
    execution = robot(record_trajectory=True).execute(HAND, np.random.default_rng(1))
    track = execution.artifacts["com_mm"]
    t, x = track[:, 0], track[:, 1]
    assert t[-1] == pytest.approx(10 / 11) and np.allclose(np.diff(t[:-1]), 1 / 60)
    assert np.allclose((x / 0.027) - np.round(x / 0.027), 0, atol=1e-9)  # whole pixels
    assert execution.truth == pytest.approx((x[-1] - x[0]) / 10)


def test_the_robot_checks_its_parameters_and_units(write):
    path = write("""
        name: m
        robot: {kind: millirobot}
        space: {dimensions: {B_max: {value: 10, unit: T}, f: 11, alpha1: 30}}
        optimiser: {kind: grid}
        budget: {trials: 1}
        """)
    from gaitctl.core.errors import InputError
    with pytest.raises(InputError) as caught:
        load_recipe(path)
    text = str(caught.value)
    assert "must be in mT, not 'T'" in text and "needs a dimension 'alpha2'" in text


class TestMillirobotContract(RobotContract):
    kind = "millirobot"
    options = {"replica": 2}
    space_spec = {"dimensions": {"B_max": {"low": 5, "high": 12, "step": 1, "unit": "mT"},
                                 "f": {"low": 2, "high": 20, "step": 2, "unit": "Hz"},
                                 "alpha1": {"low": 10, "high": 50, "step": 5, "unit": "deg"},
                                 "alpha2": {"low": 40, "high": 80, "step": 5, "unit": "deg"}},
                  "constraints": ["alpha2 - alpha1 >= 3"]}
