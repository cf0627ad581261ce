"""The millirobot waveform, coil currents and simulator, calibrated against the paper."""

import json
import re
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import ROOT
from helpers import recipe_script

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
FITTED = json.loads(model.CALIBRATION.read_text())
#: the in-sample relative error each calibration point is held to: the fit's, rounded up to
#: the next 5 % (docs/millirobot.md: the model does not reach the paper's stride at all of them)
IN_SAMPLE = {"Table I, robot 1, no prior": 0.15, "Table I, robot 1, prior": 0.25, "Table I, robot 2, no prior": 0.40,
             "Table I, robot 2, prior": 0.15, "Table I, robot 3, no prior": 0.65, "Table I, robot 3, prior": 0.15,
             "Table II, smooth optimum on sandpaper": 0.10, "Table II, rough optimum": 0.10}


def as_params(theta):
    return dict(zip(("B_max", "f", "alpha1", "alpha2"), theta))


def script(name):
    return recipe_script("millirobot", name)


@pytest.fixture(scope="module")
def fit():
    return script("fit_model")


def test_the_committed_calibration_is_what_the_fit_computes_from_its_parameters(fit):
    """The cheap part of fit_model.py: everything calibration.json states that follows from its
    parameters (residuals, Fig. 2b, the landscape statistics, each leave-one-out prediction
    from its refitted parameters, the first one's percentile in the full grid); the
    least-squares fits, the learner check and the other percentiles are not rerun."""
    pairs = calibration.point_residuals(model.REPLICAS, model.SURFACES)
    assert [p.label for p, _ in pairs] == [r["point"] for r in FITTED["residuals"]]
    assert [got for _, got in pairs] == pytest.approx([r["model_mm"] for r in FITTED["residuals"]], abs=1e-3)
    for robot, curve in FITTED["fig_2b"].items():
        assert calibration.fig_2b(model.REPLICAS[int(robot)]) == pytest.approx(curve, abs=1e-3)
    for robot, land in FITTED["landscape"].items():
        assert vars(calibration.landscape(model.REPLICAS[int(robot)], SMOOTH)) == pytest.approx(land, abs=1e-3)
    points = {p.label: p for p in calibration.POINTS}
    for row in FITTED["loo"]:
        held = points[row["point"]]
        if held.surface == "smooth":
            body, surface = fit.bodies_of(np.array(row["x"]))[held.replica], SMOOTH
        else:
            body, surface = model.REPLICAS[1], fit._surface_with(row["x"])
        assert calibration.mean_stride(body, surface, [held.theta])[0] == pytest.approx(row["held_out_mm"], abs=2e-3)
    first = FITTED["loo"][0]  # one percentile over the full grid (each costs a full-grid sweep)
    strides = calibration.mean_stride(fit.bodies_of(np.array(first["x"]))[calibration.TABLE_I[0].replica], SMOOTH,
                                      fit.full_grid(), samples=fit.FULL_GRID_SAMPLES)
    assert fit.percentile(strides, first["held_out_mm"]) == pytest.approx(first["percentile"], abs=0.1)


def test_the_docs_generated_sections_are_what_the_script_writes():
    docs = script("update_docs")
    text = (ROOT / "docs" / "millirobot.md").read_text()
    for name, body in (("calibration table", docs.calibration_table(FITTED)), ("fitted parameters", docs.parameters_table(FITTED)),
                       ("identifiability", docs.identifiability_table(FITTED)), ("leave-one-out", docs.loo_table(FITTED)),
                       ("coarse sweep", docs.coarse_sweep())):
        section = re.search(rf"<!-- {name}: generated by recipes/millirobot/update_docs.py -->\n(.*?)\n<!-- end of {name} -->",
                            text, re.S)
        assert section and section.group(1) == body.strip(), name


@pytest.mark.parametrize("point", calibration.TABLE_I, ids=lambda p: p.label)
def test_each_table_i_optimum_is_within_its_stated_in_sample_error(point):
    residual = next(r for r in FITTED["residuals"] if r["point"] == point.label)
    noise_free = calibration.mean_stride(model.REPLICAS[point.replica], SMOOTH, [point.theta])[0]
    assert noise_free == pytest.approx(point.mean_mm, rel=IN_SAMPLE[point.label])
    assert noise_free == pytest.approx(residual["model_mm"], abs=1e-3)


@pytest.mark.parametrize("replica", [1, 2, 3])
def test_stride_is_not_monotonic_in_frequency_at_the_hand_tuned_angles(replica):
    curve = calibration.fig_2b(model.REPLICAS[replica])
    steps = np.sign(np.diff(curve))
    assert (steps > 0).any() and (steps < 0).any() and np.argmax(curve) not in (0, len(curve) - 1)
    assert curve[-1] <= 0.7 * curve.max()


def test_the_shared_parameters_are_shared_and_each_replica_keeps_its_own(fit):
    """The design's parameters take one value on all three replicas, the replica's own differ,
    and the fit's parameter vector moves one replica's own parameter on that replica alone."""
    assert set(FITTED["shared"]) == set(fit.SHARED_BOUNDS) and not set(fit.SHARED_BOUNDS) & set(fit.REPLICA_BOUNDS)
    for name in fit.SHARED_BOUNDS:
        assert len({getattr(model.REPLICAS[r], name) for r in (1, 2, 3)}) == 1, name
    for name in fit.REPLICA_BOUNDS:
        assert len({getattr(model.REPLICAS[r], name) for r in (1, 2, 3)}) == 3, name
    x = fit.pack(FITTED["shared"], {int(r): v for r, v in FITTED["replicas"].items()})
    before = fit.bodies_of(x)
    for i in range(x.size):
        moved = x.copy()
        moved[i] += 1e-3
        changed = [r for r, body in fit.bodies_of(moved).items() if body != before[r]]
        assert changed == ([1, 2, 3] if i < len(fit.SHARED_BOUNDS) else [1 + (i - len(fit.SHARED_BOUNDS)) // len(fit.REPLICA_BOUNDS)])


def test_the_leave_one_out_never_fits_the_point_it_predicts(fit, monkeypatch):
    """Each refit sees every Table I point but the held-out one (the fit itself stubbed out:
    the grid is two points)."""
    seen = []

    def refit(points, start, evaluations, x0=None):
        seen.append([p.label for p in points])
        return SimpleNamespace(x=start)

    monkeypatch.setattr(fit, "fit_bodies", refit)
    x = fit.pack(FITTED["shared"], {int(r): v for r, v in FITTED["replicas"].items()})
    rows = fit.loo_table_i(x, x, np.array([(10, 10, 30, 60), (12, 8, 20, 65)], dtype=float))
    labels = [p.label for p in calibration.TABLE_I]
    assert [r["point"] for r in rows] == labels
    assert seen == [[other for other in labels if other != held] for held in labels]
    assert all(r["others_mean_mm"] == pytest.approx(np.mean([p.mean_mm for p in calibration.TABLE_I if p.label != r["point"]]),
                                                   abs=1e-3) for r in rows)


def test_repeat_spread_is_at_least_the_papers_in_root_mean_square_and_under_twice_it():
    """The trial perturbations alone spread the strides more than the paper's repeats (its
    landscape is steep at the optima), so the fitted extra spread is zero (docs/millirobot.md)."""
    relative = []
    for point in calibration.TABLE_I + calibration.TABLE_II:
        s = strides(robot(replica=point.replica, surface=point.surface), as_params(point.theta), n=20)
        relative.append(s.std(ddof=1) / s.mean())
    paper = [p.std_mm / p.mean_mm for p in calibration.TABLE_I + calibration.TABLE_II]
    rms, paper_rms = np.sqrt(np.mean(np.square(relative))), np.sqrt(np.mean(np.square(paper)))
    assert paper_rms <= rms < 2 * paper_rms and FITTED["trial_spread"] == 0.0


def test_the_loaded_foot_s_grip_and_the_static_threshold_shape_the_landscape():
    body = model.REPLICAS[1]
    theta = [(12, 8, 20, 65)]
    here = calibration.mean_stride(body, SMOOTH, theta)[0]
    assert abs(calibration.mean_stride(replace(body, roll_tilt=body.roll_tilt / 2), SMOOTH, theta)[0] - here) > 0.1
    assert abs(calibration.mean_stride(replace(body, static_share=0.0), SMOOTH, theta)[0] - here) > 0.1


def test_rough_surface():
    smooth_optimum, rough_optimum = calibration.TABLE_II
    on_rough = strides(robot(surface="rough"), as_params(smooth_optimum.theta), n=40).mean()
    assert on_rough == pytest.approx(0.93, rel=IN_SAMPLE[smooth_optimum.label])
    assert strides(robot(surface="rough"), as_params(rough_optimum.theta), n=40).mean() == pytest.approx(
        1.15, rel=IN_SAMPLE[rough_optimum.label])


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
