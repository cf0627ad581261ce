"""The MuJoCo QuadraTot against the real robot's logs: the fitted model in calibration.json is
this model's, and it agrees with the robot as far as docs/quadratot.md says."""

import json

import numpy as np
import pytest

from gaitctl.quadratot import calibration as cal
from gaitctl.quadratot.simulator import CALIBRATION, Body, calibrated_body

from conftest import ROOT

LOGS = ROOT / "tests" / "data" / "quadratot_logs"
FITTED = json.loads(CALIBRATION.read_text())


@pytest.fixture(scope="module")
def real():
    return cal.read_real(LOGS)


def test_the_calibration_points_are_the_robots_random_gaits_and_explore_sweeps(real):
    assert len(real.random_params) == len(real.random_speeds) == 200
    assert np.median(real.random_speeds) == pytest.approx(0.2514, abs=1e-4)
    assert real.random_speeds.max() == pytest.approx(17.26, abs=0.01)
    assert sorted(real.sweeps) == sorted(f"{v}:{d}" for v in "ab" for d in
                                         ("amplitude", "wavelength", "scale", "front_back", "left_right"))
    assert all(len(params) == len(speeds) == 20 for params, speeds in real.sweeps.values())


def test_the_stored_fit_is_this_models_walks_of_the_robots_gaits(real):
    assert calibrated_body() == Body(**FITTED["body"]) != Body()
    again = cal.simulate(real.random_params[:6])
    assert again == pytest.approx(FITTED["random_sim"][:6], rel=1e-6, abs=1e-6)


def test_the_stored_agreement_is_computed_from_the_stored_walks(real):
    stored = FITTED["agreement"]
    sim = np.array(FITTED["random_sim"])
    assert np.quantile(sim, cal.QUANTILES) == pytest.approx(stored["sim_quantiles"])
    assert np.mean(sim > 5) == pytest.approx(stored["sim_above_5"])
    assert FITTED["cost"] < FITTED["unfitted_cost"]


def test_the_fitted_model_agrees_with_the_robot_as_far_as_the_docs_say(real):
    stored = FITTED["agreement"]
    real_q, sim_q = np.array(stored["real_quantiles"]), np.array(stored["sim_quantiles"])
    middle_and_upper = np.array(cal.QUANTILES) >= 0.5
    assert np.all(sim_q[middle_and_upper] / real_q[middle_and_upper] < 2.0)  # the median 1.7x, the rest within 15 %
    assert np.all(sim_q[middle_and_upper] / real_q[middle_and_upper] > 0.8)
    assert abs(stored["sim_above_5"] - stored["real_above_5"]) <= 0.01  # 2.0 % against 2.5 %
    assert stored["random_spearman"] > 0.3
    assert stored["sweep_r"]["a:wavelength"] > 0.7  # the sweep the robot's speed varies most along
    # the gaits the robot walked fastest are fast in the simulator too
    sim = np.array(FITTED["random_sim"])
    order = np.argsort(real.random_speeds)
    assert sim[order[-50:]].mean() > 2 * sim[order[:50]].mean()
