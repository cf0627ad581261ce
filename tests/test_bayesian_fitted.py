"""The fitted mode of `bayesian`: the GP, its hyperparameter fit, log-EI's gradient, the search
over continuous, constrained, mixed and grid spaces, the incumbent and the initial design."""

import math
import textwrap

import numpy as np
import pytest

from gaitctl.bo.acquisition import Encoding
from gaitctl.bo.gp import log_expected_improvement_with_gradient
from gaitctl.bo.gpfit import FittedGP, Hyperparameters, _neg_log_posterior, fit_hyperparameters, length_scale_prior
from gaitctl.core.optimiser import ask_rng
from gaitctl.core.recipe import load_recipe
from gaitctl.core.space import ParameterSpace, SpaceSpec
from gaitctl.optimisers.bayesian import BayesianConfig, BayesianOptimisation
from gaitctl.systems.functions.objectives import branin
from gaitctl.testing import completed


def space(dimensions, constraints=()):
    return ParameterSpace.from_spec(SpaceSpec.model_validate({"dimensions": dimensions, "constraints": list(constraints)}))


def drive(opt, objective, n, seed=0):
    out = []
    for i in range(n):
        params = opt.ask(ask_rng(seed, i))
        score = objective(params)
        opt.tell(completed(i, params, score))
        out.append((params, score))
    return out


def numeric_gradient(f, x, h=1e-6):
    grad = np.zeros_like(x)
    for i in range(len(x)):
        step = np.zeros_like(x)
        step[i] = h
        grad[i] = (f(x + step) - f(x - step)) / (2 * h)
    return grad


def sklearn_kernel(kind, length_scales):
    from sklearn.gaussian_process.kernels import RBF, Matern

    return Matern(length_scales, nu=2.5) if kind == "matern52" else RBF(length_scales)


@pytest.mark.parametrize("kernel", ["matern52", "rbf"])
def test_posterior_equals_scikit_learn_for_the_same_hyperparameters(kernel):
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import WhiteKernel

    rng = np.random.default_rng(0)
    x, y = rng.random((25, 3)), rng.normal(size=25)
    hyper = Hyperparameters(np.array([0.3, 0.7, 1.5]), 0.05, kernel)
    ours = FittedGP(x, y, hyper)
    theirs = GaussianProcessRegressor(sklearn_kernel(kernel, hyper.length_scales) + WhiteKernel(0.05),
                                      optimizer=None, alpha=1e-9).fit(x, y)
    test = np.vstack([rng.random((40, 3)), x[:3]])  # at observed points too, where r = 0
    mean, variance = ours.predict(test)
    want_mean, want_std = theirs.predict(test, return_std=True)
    np.testing.assert_allclose(mean, want_mean, atol=1e-8)
    np.testing.assert_allclose(variance, want_std**2 - 0.05, atol=1e-8)  # ours is of the latent function


@pytest.mark.parametrize("kernel", ["matern52", "rbf"])
def test_gradients_of_the_posterior_and_the_fit_objective_match_finite_differences(kernel):
    rng = np.random.default_rng(1)
    x, y = rng.random((12, 2)), rng.normal(size=12)
    gp = FittedGP(x, y, Hyperparameters(np.array([0.4, 0.25]), 0.01, kernel))
    for p in (rng.random((1, 2)), x[:1]):  # anywhere, and at an observed point (r = 0)
        _, _, dmean, dvariance = gp.predict_with_gradient(p)
        np.testing.assert_allclose(dmean[0], numeric_gradient(lambda q: gp.predict(q[None])[0][0], p[0]), rtol=1e-5)
        np.testing.assert_allclose(dvariance[0], numeric_gradient(lambda q: gp.predict(q[None])[1][0], p[0]),
                                   rtol=1e-5, atol=1e-8)

    theta = np.array([math.log(0.3), math.log(0.6), math.log(0.02)])
    f = lambda t: _neg_log_posterior(t, x, y, length_scale_prior(2), kernel)
    np.testing.assert_allclose(f(theta)[1], numeric_gradient(lambda t: f(t)[0], theta), rtol=1e-5)


def test_the_fit_of_either_kernel_matches_scikit_learns_maximum_likelihood():
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import WhiteKernel

    rng = np.random.default_rng(5)
    x = rng.random((30, 2))
    y = np.sin(6 * x[:, 0]) + 0.3 * x[:, 1] + rng.normal(0, 0.05, 30)
    y = (y - y.mean()) / y.std()
    for kernel in ("matern52", "rbf"):
        ours = fit_hyperparameters(x, y, np.random.default_rng(0), kernel, restarts=3, use_prior=False)
        theirs = GaussianProcessRegressor(sklearn_kernel(kernel, [0.5, 0.5]) + WhiteKernel(0.01, (1e-6, 1.0)),
                                          alpha=1e-9, n_restarts_optimizer=1, random_state=0).fit(x, y)
        # sklearn's kernel has no signal variance here either, so the two maximise the same likelihood
        np.testing.assert_allclose(ours.length_scales, theirs.kernel_.k1.length_scale, rtol=0.05)


def test_log_ei_gradient_matches_finite_differences():
    for mean, variance in ((0.3, 0.2), (-3.0, 0.01), (-40.0, 0.5)):  # the last far into underflow of EI
        _, d_mean, d_variance = log_expected_improvement_with_gradient(np.array([mean]), np.array([variance]), 0.5, 0.0)
        f = lambda m, v: log_expected_improvement_with_gradient(np.array([m]), np.array([v]), 0.5, 0.0)[0][0]
        assert d_mean[0] == pytest.approx((f(mean + 1e-6, variance) - f(mean - 1e-6, variance)) / 2e-6, rel=1e-4)
        assert d_variance[0] == pytest.approx((f(mean, variance + 1e-7) - f(mean, variance - 1e-7)) / 2e-7, rel=1e-4)


def test_the_prior_keeps_a_fit_on_three_points_away_from_the_bounds():
    x = np.array([[0.1, 0.2], [0.5, 0.9], [0.8, 0.4]])
    y = np.array([-1.0, 0.2, 0.8])
    for kernel in ("matern52", "rbf"):
        hyper = fit_hyperparameters(x, y, np.random.default_rng(0), kernel)
        assert np.all((hyper.length_scales > 3e-2) & (hyper.length_scales < 0.9e3))
        assert 1.5e-6 < hyper.noise_variance < 0.9


def test_fitted_mode_finds_the_optimum_of_a_continuous_function():
    s = space({"x1": {"low": -5, "high": 10}, "x2": {"low": 0, "high": 15}})
    best = max(score for _, score in drive(BayesianOptimisation(space=s, seed=3), branin, 30, seed=3))
    assert -best < 0.45  # optimum 0.397887; random search's median best of 30 is about 3


def test_constraints_hold_on_every_proposal_even_where_almost_nothing_is_feasible():
    # x + y <= 0.01 leaves 5e-5 of the square: rejection sampling would not find it
    s = space({"x": {"low": 0, "high": 1}, "y": {"low": 0, "high": 1}}, ["x + y <= 0.01", "x - y >= -0.005"])
    results = drive(BayesianOptimisation(space=s, seed=1), lambda p: p["x"] - 3 * p["y"], 12)
    for params, _ in results:
        assert s.violation(params) is None
    assert max(score for _, score in results) > -0.03


def test_mixed_spaces_learn_the_choice_and_snap_to_the_grid():
    s = space({"x": {"low": 0, "high": 1}, "n": {"low": 0, "high": 10, "step": 2},
               "gait": {"choices": ["trot", "pace", "bound"]}, "k": 7})
    target = {"trot": 0.0, "pace": 1.0, "bound": 0.3}
    results = drive(BayesianOptimisation(space=s, seed=2),
                    lambda p: target[p["gait"]] - (p["x"] - 0.3) ** 2 - 0.01 * (p["n"] - 6) ** 2, 25)
    assert all(s.violation(p) is None for p, _ in results)
    late = [p for p, _ in results[-8:]]
    assert sum(p["gait"] == "pace" for p in late) >= 6
    best = max(results, key=lambda r: r[1])[0]
    assert best["gait"] == "pace" and abs(best["x"] - 0.3) < 0.1 and best["n"] in (4, 6, 8)


def test_a_grid_is_ranked_exactly_and_abandoned_points_are_never_proposed_again():
    from gaitctl.core.trial import FinishedTrial, TrialStatus

    s = space({"a": {"low": 0, "high": 10, "step": 1}, "b": {"low": 0, "high": 10, "step": 1}})
    opt = BayesianOptimisation(space=s, seed=0)
    peak = {"a": 7, "b": 3}
    seen = []
    for i in range(20):
        params = opt.ask(ask_rng(0, i))
        assert s.violation(params) is None
        seen.append(params)
        if params == peak:  # the robot falls over at the peak, every time
            opt.tell(FinishedTrial(i, params, TrialStatus.ABANDONED))
        else:
            opt.tell(completed(i, params, -((params["a"] - 7) ** 2 + (params["b"] - 3) ** 2)))
    assert seen.count(peak) <= 1
    assert sum(abs(p["a"] - 7) + abs(p["b"] - 3) <= 1 for p in seen) >= 3  # it closes in all the same


def test_the_incumbent_is_the_best_posterior_mean_not_the_luckiest_measurement():
    s = space({"x": {"low": 0, "high": 1}})
    truth = {0.2: 0.3, 0.5: 0.5, 0.8: 0.4}
    rng = np.random.default_rng(4)
    trials = [completed(i, {"x": x}, truth[x] + rng.normal(0, 0.1))
              for i, x in enumerate([0.2, 0.5, 0.8] * 4)]  # each set measured four times
    lucky = max(t.score for t in trials)
    models = {}
    for incumbent in ("posterior_mean", "observed"):
        opt = BayesianOptimisation(BayesianConfig(incumbent=incumbent, initial=[t.params for t in trials]),
                                   space=s, seed=0)
        for t in trials:
            opt.tell(t)
        models[incumbent] = opt.fitted.posterior(np.random.default_rng(0)).best
    at_best = np.mean([t.score for t in trials if t.params["x"] == 0.5])
    assert models["posterior_mean"] < lucky - 0.05  # the luckiest reading is not believed
    assert abs(models["posterior_mean"] - at_best) < 0.1  # but the repeats around it are
    assert models["observed"] == lucky


def test_the_initial_design_does_not_depend_on_the_scores_and_the_model_does():
    s = space({"x": {"low": 0, "high": 1}, "y": {"low": 0, "high": 1}, "z": {"low": 0, "high": 1}})
    first = drive(BayesianOptimisation(space=s, seed=9), lambda p: p["x"], 11, seed=9)
    second = drive(BayesianOptimisation(space=s, seed=9), lambda p: -p["x"], 11, seed=9)
    assert [p for p, _ in first[:10]] == [p for p, _ in second[:10]]  # 10 design points by default
    assert first[10][0] != second[10][0]
    assert len({p["x"] for p, _ in first[:10]}) == 10  # uniform draws by default
    sobol = drive(BayesianOptimisation(BayesianConfig(design="sobol", initial_design=4), space=s, seed=9),
                  lambda p: p["x"], 4, seed=9)
    xs = sorted(p["x"] for p, _ in sobol)
    assert [sum(x < 0.5 for x in xs), sum(x >= 0.5 for x in xs)] == [2, 2]  # a Sobol design is balanced
    assert [p for p, _ in sobol] != [p for p, _ in first[:4]]
    big = BayesianOptimisation(space=space({f"d{i}": {"low": 0, "high": 1} for i in range(12)}), seed=0)
    assert big.fitted.design_size == 13  # D + 1 where that is more than 10


def test_encoding_round_trips_every_kind_of_dimension():
    s = space({"x": {"low": -1, "high": 3}, "f": {"segments": [{"low": 0.5, "high": 2, "step": 0.5},
                                                               {"low": 2, "high": 20, "step": 2}]},
               "c": {"choices": [1, 2, 4, 8]}, "g": ["a", "b"], "k": 7})
    enc = Encoding(s)
    assert enc.width == 5  # x, f, c by value; g one-hot; k not at all
    params = {"x": 0.25, "f": 6, "c": 4, "g": "b", "k": 7}
    assert enc.decode(enc.encode(params)) == params
    assert enc.decode(np.array([2.0, 0.0, 0.47, 0.2, 0.9]))["c"] == 4  # 0.47 of 1..8 is 4.29: nearest 4


def test_a_proposal_at_a_bound_is_the_bound_itself():
    # a gradient search stopped at a face leaves float noise (phase=1.063e-14); decoding removes it
    s = space({"phase": {"low": 0, "high": 6.283}, "x": {"low": 0.1, "high": 0.7}}, ["phase + x <= 6.5"])
    noisy = np.array([1.7e-15, 1 - 3e-16])
    assert Encoding(s).decode(noisy) == s.decode(noisy) == {"phase": 0.0, "x": 0.7}
    assert Encoding(s).decode(np.array([1e-6, 0.5]))["phase"] == pytest.approx(6.283e-6)  # off the face: as it is
    results = drive(BayesianOptimisation(space=s, seed=1), lambda p: p["phase"] - p["x"], 12, seed=1)
    assert [(p["phase"], p["x"]) for p, _ in results[10:]] == [(6.283, 0.1)] * 2  # the best corner, exactly


def test_fitted_only_options_are_refused_in_paper_mode():
    idle = BayesianOptimisation.inapplicable(BayesianConfig(mode="paper", kernel="rbf"))
    assert [(i.option, i.setting) for i in idle] == [("kernel", "mode: paper")] and "fitted mode" in idle[0].message
    assert BayesianOptimisation.inapplicable(BayesianConfig(mode="paper", xi=0.2)) == []


def test_paper_only_options_are_refused_in_fitted_mode_with_their_location(write):
    path = write(textwrap.dedent("""\
        name: t
        robot: {kind: function, target: "helpers:bump"}
        space:
          dimensions:
            x: {low: 0, high: 1}
        optimiser:
          kind: bayesian
          length_scales: 0.2
        budget: {trials: 5}
        """), "t.yaml")
    from gaitctl.core.errors import InputError

    with pytest.raises(InputError) as caught:
        load_recipe(path)
    problem = caught.value.problems[0]
    assert problem.line == 8 and "mode: paper" in problem.message


def test_the_shipped_millirobot_recipes_name_the_paper_mode():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    for path in [root / "recipes" / "bo_prior.yaml", *sorted((root / "recipes" / "millirobot").glob("*.yaml"))]:
        recipe = load_recipe(path)
        if recipe.recipe.optimiser.kind == "bayesian":
            assert recipe.optimiser.config.mode == "paper", path.name


def test_a_grid_too_large_to_list_is_searched_by_gradient_and_snapped():
    s = space({f"d{i}": {"low": 0, "high": 999, "step": 1} for i in range(4)})  # 10^12 points
    results = drive(BayesianOptimisation(BayesianConfig(initial_design=5), space=s, seed=0),
                    lambda p: -sum((p[f"d{i}"] - 700) ** 2 for i in range(4)) / 1e5, 12)
    assert all(s.violation(p) is None for p, _ in results)
    assert max(score for _, score in results) > max(score for _, score in results[:5])  # the model improves on the design


def test_the_search_of_log_ei_does_at_least_as_well_as_a_dense_random_search():
    from gaitctl.bo.acquisition import maximise
    from gaitctl.systems.functions.objectives import hartmann6

    names = [f"x{i}" for i in range(1, 7)]
    s = space({n: {"low": 0, "high": 1} for n in names})
    opt = BayesianOptimisation(space=s, seed=2)
    drive(opt, lambda p: -hartmann6.value(np.array([p[n] for n in names])), 20, seed=2)
    posterior = opt.fitted.posterior(np.random.default_rng(0))
    found = maximise(opt.fitted.encoding, posterior.log_ei, posterior.log_ei_with_gradient,
                     np.random.default_rng(1), posterior.gp.x, set())
    dense = posterior.log_ei(np.random.default_rng(2).random((50_000, 6))).max()
    assert posterior.log_ei(np.array([[found[n] for n in names]]))[0] >= dense
