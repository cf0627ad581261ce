"""What defines each QuadraTot strategy, beyond the shared optimiser contract."""

import numpy as np
import pytest
from conftest import ROOT
from scipy.optimize import minimize

from gaitctl.core.optimiser import ask_rng
from gaitctl.core.space import ParameterSpace, SpaceSpec
from gaitctl.optimisers.hill_climb import GaussianHillClimb, UniformHillClimb
from gaitctl.optimisers.nelder_mead import NelderMead, simplex_steps
from gaitctl.optimisers.policy_gradient import PolicyGradient
from gaitctl.optimisers.regression import LinearRegressionSearch, SVRSearch
from gaitctl.systems.quadratot.logs import parse
from gaitctl.systems.quadratot.space import SINE5_DIMENSIONS, STARTING_VECTORS
from gaitctl.testing import completed, drive

SPACE = ParameterSpace.from_spec(SpaceSpec.model_validate({"dimensions": SINE5_DIMENSIONS}))
START = {"amplitude": 216.7, "wavelength": 7.08, "scale": 1.96, "front_back": 0.028, "left_right": -0.428}
INNER = {"amplitude": 200.0, "wavelength": 4.0, "scale": 0.5, "front_back": 0.1, "left_right": -0.2}  # off the edges
WEIGHTS = np.array([1.0, -2.0, 0.5, 0.0, 3.0])


def linear(params):
    return float(SPACE.encode(params) @ WEIGHTS)


def bump(params):
    return float(100 * np.exp(-np.sum(((SPACE.encode(params) - 0.3) / 0.2) ** 2) / 2))


def test_every_strategy_starts_from_the_starting_vector():
    for cls in (UniformHillClimb, GaussianHillClimb, PolicyGradient, NelderMead, LinearRegressionSearch, SVRSearch):
        strategy = cls(cls.Config(start=START), space=SPACE, seed=1)
        assert strategy.ask(ask_rng(1, 0)) == pytest.approx(START), cls.__name__


def test_uniform_hill_climbing_changes_one_parameter_of_the_best():
    strategy = UniformHillClimb(UniformHillClimb.Config(start=START, patience=None), space=SPACE, seed=2)
    history = drive(strategy, linear, 40, seed=2)
    for i, (params, _) in enumerate(history[1:], start=1):
        best = max(history[:i], key=lambda h: h[1])[0]
        changed = [n for n in SPACE.names if not np.isclose(params[n], best[n])]
        assert len(changed) == 1


def test_gaussian_hill_climbing_moves_every_parameter_by_five_percent():
    strategy = GaussianHillClimb(GaussianHillClimb.Config(start=START, patience=None), space=SPACE, seed=3)
    strategy.tell(completed(0, START, 1.0))
    steps = np.array([SPACE.encode(strategy.ask(ask_rng(3, i))) - SPACE.encode(START) for i in range(1, 400)])
    assert np.all(np.abs(steps) > 0)
    inner = np.abs(SPACE.encode(START) - 0.5) < 0.3  # away from the edges, where redraws cut the tails
    assert np.std(steps[:, inner], axis=0) == pytest.approx(0.05, rel=0.15)


def test_policy_gradient_perturbs_by_epsilon_then_steps_along_the_gradient():
    config = PolicyGradient.Config(start=INNER, policies=30, epsilon=0.05, step=0.1, patience=None)
    strategy = PolicyGradient(config, space=SPACE, seed=4)
    centre = SPACE.encode(INNER)
    drive(strategy, linear, 1, seed=4)
    for i in range(1, 31):
        params = strategy.ask(ask_rng(4, i))
        offset = (SPACE.encode(params) - centre) / 0.05
        assert np.allclose(offset, np.round(offset)) and set(np.round(offset)) <= {-1, 0, 1}
        strategy.tell(completed(i, params, linear(params)))
    moved = strategy.centre - centre
    assert np.linalg.norm(moved) == pytest.approx(0.1)
    strong = np.abs(WEIGHTS) >= 2  # a 30-vector estimate resolves these against the others' noise
    assert np.all(np.sign(moved[strong]) == np.sign(WEIGHTS[strong]))
    assert moved[np.abs(WEIGHTS) == 0] == pytest.approx(0.0, abs=0.06)


def test_policy_gradient_measures_its_current_vector_in_each_iteration_of_eight():
    strategy = PolicyGradient(PolicyGradient.Config(start=INNER, patience=None), space=SPACE, seed=4)
    history = drive(strategy, linear, 27, seed=4)
    centres = [SPACE.encode(p) for p, _ in history[::9]]
    assert np.allclose(centres[0], SPACE.encode(INNER))
    for a, b in zip(centres, centres[1:]):
        assert np.linalg.norm(b - a) == pytest.approx(0.1)


def test_policy_gradient_files_a_perturbation_clipped_at_a_bound_as_unmoved():
    at_edge = {**INNER, "scale": 2.0}  # scale at its upper bound: +epsilon is clipped to no move
    strategy = PolicyGradient(PolicyGradient.Config(start=at_edge, policies=8, patience=None), space=SPACE, seed=4)
    centre = SPACE.encode(at_edge)

    def score(params):  # amplitude helps; lowering scale hurts; nothing else matters
        offset = SPACE.encode(params) - centre
        return 5.0 * np.sign(offset[0]) - 10.0 * (offset[2] < 0)

    drive(strategy, score, 9, seed=4)
    # scale has no real +epsilon group, and unmoved beats -epsilon: no gradient along it, so the
    # whole step goes to the other dimensions (filed under the sign drawn, clipped "+epsilon"
    # vectors would give scale a gradient of +10 that takes most of the step into the bound)
    moved = strategy.centre - centre
    assert moved[2] == pytest.approx(0.0) and np.linalg.norm(moved) == pytest.approx(0.1)
    assert moved[0] > 0.05


def rosenbrock(x):
    return float(sum(100 * (x[1:] - x[:-1] ** 2) ** 2 + (1 - x[:-1]) ** 2))


@pytest.mark.parametrize("function, start", [(rosenbrock, [-1.2, 1.0, 0.5]), (lambda x: float(np.sum(x**2)), [3.0, -2.0])])
def test_the_simplex_evaluates_exactly_the_points_scipy_does(function, start):
    start = np.array(start)
    initial = np.array([start] + [start + 0.1 * np.eye(len(start))[i] for i in range(len(start))])
    seen = []
    minimize(lambda x: seen.append(np.array(x)) or function(x), start, method="Nelder-Mead",
             options={"initial_simplex": initial, "maxfev": 200, "xatol": 1e-12, "fatol": 1e-12})
    steps = simplex_steps(initial)
    ours = [next(steps)]
    while len(ours) < len(seen):
        ours.append(steps.send(function(ours[-1])))
    assert np.allclose(np.array(ours), np.array(seen), rtol=0, atol=1e-12)


def test_the_simplex_strategy_builds_its_initial_simplex_from_a_tenth_of_each_range():
    strategy = NelderMead(NelderMead.Config(start=INNER, patience=None), space=SPACE, seed=5)
    vertices = [p for p, _ in drive(strategy, bump, 6, seed=5)]
    offsets = np.array([SPACE.encode(v) - SPACE.encode(INNER) for v in vertices[1:]])
    assert np.allclose(offsets, 0.1 * np.eye(5))


def test_the_simplex_steps_back_where_a_tenth_forward_would_leave_the_range_as_in_the_real_log():
    vector_a = STARTING_VECTORS["a"]  # scale 1.96 of [-2, 2]: +0.4 would pass the bound
    strategy = NelderMead(NelderMead.Config(start=vector_a, patience=None), space=SPACE, seed=5)
    vertices = [p for p, _ in drive(strategy, bump, 6, seed=5)]
    logged = [row.params for row in parse(ROOT / "tests/data/quadratot_logs/log_simplex_a.txt").rows[:6]]
    for ours, real in zip(vertices, logged):
        assert [ours[n] for n in SPACE.names] == pytest.approx(real)
    assert vertices[3]["scale"] == pytest.approx(vector_a["scale"] - 0.4)


def test_linear_regression_samples_then_chains_steps_along_the_fit_from_the_last_point():
    config = LinearRegressionSearch.Config(start=INNER, initial=7, step=0.1, patience=None)
    strategy = LinearRegressionSearch(config, space=SPACE, seed=6)
    # seven vectors, so that the first fit already determines the five slopes and the intercept
    history = drive(strategy, linear, 7, seed=6)
    best = max(history, key=lambda h: h[1])[0]
    first = strategy.ask(ask_rng(6, 7))
    expected = np.clip(SPACE.encode(best) + 0.1 * WEIGHTS / np.linalg.norm(WEIGHTS), 0, 1)
    assert np.allclose(SPACE.encode(first), expected, atol=1e-6)
    previous = first
    strategy.tell(completed(7, first, -100.0))
    for i in range(8, 12):  # every step is worse than the best, yet the chain goes on from it
        nxt = strategy.ask(ask_rng(6, i))
        assert np.linalg.norm(SPACE.encode(nxt) - SPACE.encode(previous)) == pytest.approx(0.1)
        strategy.tell(completed(i, nxt, -100.0))
        previous = nxt


def test_linear_regression_never_proposes_a_point_twice_when_the_fit_points_out_of_the_range():
    config = LinearRegressionSearch.Config(start=START, initial=5, step=0.1, patience=None)
    strategy = LinearRegressionSearch(config, space=SPACE, seed=9)
    history = drive(strategy, linear, 40, seed=9)
    units = np.array([SPACE.encode(p) for p, _ in history])
    assert len(np.unique(units.round(9), axis=0)) == len(units)
    # the chain walks into the corner the linear score favours and keeps moving along scale,
    # the one dimension still free to improve (the original's clipped steps: slow, never stuck)
    assert units[-1][[0, 1, 4]] == pytest.approx([1, 0, 1])
    assert np.all(np.diff(units[-10:, 2]) > 0)


def test_svr_starts_in_a_neighbourhood_then_climbs_the_simulated_bump():
    strategy = SVRSearch(SVRSearch.Config(start=START, patience=None), space=SPACE, seed=7)
    history = drive(strategy, bump, 60, seed=7)
    first = np.array([SPACE.encode(p) for p, _ in history[1:8]])
    assert np.all(np.abs(first - SPACE.encode(START)) < 0.5)
    assert max(s for _, s in history[30:]) > 2 * max(s for _, s in history[:8])


def test_the_stopping_rule_waits_for_a_fraction_of_the_trials_without_improvement():
    strategy = UniformHillClimb(UniformHillClimb.Config(start=START, patience=1 / 3, min_trials=4), space=SPACE, seed=8)
    stops = []
    for i, score in enumerate([5, 6, 7, 1, 1, 1]):
        strategy.tell(completed(i, START, score))
        stops.append(strategy.stop_reason() is not None)
    # 4 trials: 1 without improvement, not more than a third; 5 trials: 2 of 5 are
    assert stops == [False, False, False, False, True, True]
