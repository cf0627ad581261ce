import math

import numpy as np
import pytest
from conftest import ROOT
from scipy.stats import norm
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from gaitctl.bo.gp import JITTER, GridGP, log_expected_improvement
from gaitctl.core.recipe import load_recipe


@pytest.fixture(scope="module")
def millirobot_gp():
    space = load_recipe(ROOT / "recipes" / "millirobot_space.yaml").space
    levels = space.levels()
    scales = np.array([(lv[-1] - lv[0]) / 4 for lv in levels])
    prior = np.sin(np.arange(space.grid_size()) / 5000.0)  # any prior mean over the grid
    gp = GridGP(levels, space.flat_indices(), scales, 1.85, 0.09, prior, chunk=1 << 15)
    rng = np.random.default_rng(3)
    rows = rng.choice(space.grid_size(), 40, replace=False)
    for row in rows:
        gp.add(gp.points[row], float(2 + np.cos(gp.points[row].sum() / 7) + rng.normal(0, 0.3)), prior[row])
    off_grid = np.array([10.0, 11.0, 30.0, 60.0])  # the hand-tuned set: 11 Hz is not a grid value
    gp.add(off_grid, 1.6, 0.0)
    gp.add(gp.points[rows[0]], 2.5, prior[rows[0]])  # a repeated point
    return gp, scales


def test_posterior_equals_scikit_learn_with_the_same_fixed_kernel(millirobot_gp):
    gp, scales = millirobot_gp
    kernel = ConstantKernel(1.85, "fixed") * RBF(scales, "fixed")
    reference = GaussianProcessRegressor(kernel, alpha=0.09 + JITTER, optimizer=None, normalize_y=False)
    reference.fit(gp.x, gp.y - gp._prior_at_x)
    mean, std = reference.predict(gp.points, return_std=True)
    assert np.max(np.abs(mean + gp.prior - gp.mean)) < 1e-8
    assert np.max(np.abs(std**2 - gp.variance)) < 1e-8


def test_incremental_updates_equal_a_full_recompute(millirobot_gp):
    gp, _ = millirobot_gp
    mean, variance = gp.full_posterior()
    assert np.max(np.abs(mean - gp.mean)) < 1e-10
    assert np.max(np.abs(variance - gp.variance)) < 1e-10


def test_mean_at_any_point_matches_the_grid(millirobot_gp):
    gp, _ = millirobot_gp
    for row in (0, 1234, len(gp.points) - 1):
        assert gp.mean_at(gp.points[row], gp.prior[row]) == pytest.approx(gp.mean[row], abs=1e-10)


def test_log_ei_matches_plain_ei_where_that_is_representable():
    rng = np.random.default_rng(0)
    mean, variance = rng.normal(0, 1, 2000), rng.uniform(0.01, 2, 2000)
    sigma = np.sqrt(variance)
    z = (mean - 1.0 - 0.1) / sigma
    plain = (mean - 1.1) * norm.cdf(z) + sigma * norm.pdf(z)
    ok = plain > 1e-300
    assert np.allclose(log_expected_improvement(mean, variance, 1.0, 0.1)[ok], np.log(plain[ok]), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("z", [-5.0, -30.0, -1e3, -1e5, -1e7])
def test_log_ei_is_finite_and_ordered_where_plain_ei_underflows(z):
    # late in a run every candidate is far below the best: plain EI is exactly 0 for all of them
    mean = np.array([z, z * 1.01, z * 1.02]) + 1.1
    variance = np.ones(3)
    with np.errstate(under="ignore"):
        plain = (mean - 1.1) * norm.cdf(mean - 1.1) + norm.pdf(mean - 1.1)
    log_ei = log_expected_improvement(mean, variance, 1.0, 0.1)
    assert np.isfinite(log_ei).all()
    assert np.all(np.diff(log_ei) < 0)  # the least bad candidate still ranks first
    if plain[0] > 0:
        assert log_ei[0] == pytest.approx(math.log(plain[0]), rel=1e-6)
    else:  # h(z) -> phi(z) / z^2 as z -> -infinity
        assert abs(z) >= 1e3
        expected = -0.5 * z**2 - 0.5 * math.log(2 * math.pi) - 2 * math.log(abs(z))
        assert log_ei[0] == pytest.approx(expected, rel=1e-6)


def test_the_split_turns_the_update_into_a_matrix_product_over_the_whole_grid():
    levels = [np.arange(3.0), np.arange(4.0), np.arange(5.0)]
    feasible = np.arange(60)
    gp = GridGP(levels, feasible, np.ones(3), 1.0, 0.1)
    weights = np.array([0.3, -1.2])
    points = np.array([[0.0, 1.0, 2.0], [2.0, 3.0, 4.0]])
    for p in points:
        gp.add(p, 1.0, 0.0)
    assert np.allclose(gp.weighted_rows(weights), weights @ gp.kernel(points, gp.points))
