"""The peer optimisers (Optuna's TPE and GP samplers, scikit-optimize's GP) behind gaitctl's
ask/tell: grids as their own distributions, constraints kept, abandoned points never again,
and a clear error when their optional packages are missing. The optimiser contract
(tests/test_contracts.py) covers determinism and resuming."""

import sys

import numpy as np
import pytest
from conftest import ROOT
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core import registry
from gaitctl.core.optimiser import ask_rng
from gaitctl.core.space import ParameterSpace, SpaceSpec
from gaitctl.core.trial import FinishedTrial, TrialStatus
from gaitctl.optimisers.peers import from_peer, peer_dimensions, to_peer
from gaitctl.testing import completed

# cheap settings: these tests are about what the adapters do, not how well the peers search
PEERS = {"optuna_tpe": {"n_startup_trials": 2}, "optuna_gp": {"n_startup_trials": 2},
         "skopt_gp": {"n_initial_points": 2, "acq_optimizer": "sampling", "acq_func": "EI"}}


def space(dimensions, constraints=()):
    return ParameterSpace.from_spec(SpaceSpec.model_validate({"dimensions": dimensions, "constraints": list(constraints)}))


def make(kind, s, seed=0):
    cls = registry.resolve("optimisers", kind)
    return cls(cls.Config.model_validate(PEERS[kind]), space=s, seed=seed)


def test_grids_and_choices_reach_the_peer_as_indices_of_the_same_values():
    s = space({"x": {"low": 0, "high": 1}, "f": {"segments": [{"low": 0.5, "high": 2, "step": 0.5},
                                                             {"low": 2, "high": 6, "step": 2}]},
               "gait": {"choices": ["trot", "pace"]}, "k": 7, "one": {"choices": [3]}})
    dims = peer_dimensions(s)
    assert [(d.name, d.values, d.ordinal) for d in dims] == [
        ("x", None, True), ("f", (0.5, 1.0, 1.5, 2.0, 4.0, 6.0), True), ("gait", ("trot", "pace"), False)]
    point = {"x": 0.25, "f": 4.0, "gait": "pace", "k": 7, "one": 3}
    assert to_peer(dims, point) == {"x": 0.25, "f": 4, "gait": 1}
    assert from_peer(s, dims, to_peer(dims, point)) == point


@pytest.mark.parametrize("kind", sorted(PEERS))
def test_no_proposal_leaves_constraints_that_leave_two_percent_of_the_square(kind):
    s = space({"x": {"low": 0, "high": 1}, "y": {"low": 0, "high": 1}}, ["x + y <= 0.2"])
    opt = make(kind, s, seed=1)
    for i in range(6):
        params = opt.ask(ask_rng(1, i))
        assert s.violation(params) is None, params
        opt.tell(completed(i, params, params["x"] - params["y"]))


@pytest.mark.parametrize("kind", sorted(PEERS))
def test_abandoned_points_are_told_as_failed_and_never_proposed_again(kind):
    s = space({"a": {"low": 0, "high": 3, "step": 1}, "b": {"choices": ["p", "q"]}})
    opt = make(kind, s)
    opt.tell(completed(0, {"a": 1, "b": "q"}, 0.5))
    for i, a in enumerate((0, 2, 3), start=1):
        for b in ("p", "q"):
            opt.tell(FinishedTrial(i, {"a": a, "b": b}, TrialStatus.ABANDONED, None, ()))
    # left: (1, p) and the completed (1, q)
    proposals = [opt.ask(ask_rng(0, 7 + i)) for i in range(4)]
    assert all(p["a"] == 1 for p in proposals), proposals


def test_optuna_is_told_abandoned_trials_as_failed_and_scores_negated(monkeypatch):
    import optuna

    studies = []
    create = optuna.create_study
    monkeypatch.setattr(optuna, "create_study", lambda **kw: studies.append(create(**kw)) or studies[-1])
    s = space({"x": {"low": 0, "high": 1}})
    opt = make("optuna_tpe", s)
    opt.tell(completed(0, {"x": 0.25}, 2.0))
    opt.tell(FinishedTrial(1, {"x": 0.75}, TrialStatus.ABANDONED, None, ()))
    opt.ask(ask_rng(0, 2))
    states = [(t.state.name, t.value, t.params["x"]) for t in studies[-1].trials]
    assert states[:2] == [("COMPLETE", -2.0, 0.25), ("FAIL", None, 0.75)]


@pytest.mark.parametrize("kind, extra", [("optuna_tpe", "optuna"), ("optuna_gp", "optuna"), ("skopt_gp", "skopt")])
def test_a_missing_extra_is_a_recipe_error_naming_what_to_install(tmp_path, monkeypatch, kind, extra):
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text((ROOT / "recipes" / "functions" / "branin.yaml").read_text()
                      .replace("optimiser: {kind: bayesian}", f"optimiser: {{kind: {kind}}}"))
    assert CliRunner().invoke(app, ["validate", str(recipe)]).exit_code == 0
    monkeypatch.setitem(sys.modules, {"optuna": "optuna", "skopt": "skopt"}[extra], None)  # not importable
    result = CliRunner().invoke(app, ["validate", str(recipe)])
    assert result.exit_code == 2 and "Traceback" not in result.output
    text = f"optimiser: {{kind: {kind}}}"
    line, column = recipe.read_text().splitlines().index(text) + 1, text.index(kind) + 1
    assert f"recipe.yaml:{line}:{column}: optimiser.kind: {kind} needs " in result.stderr
    assert f"pip install 'gaitctl[{extra}]'" in result.stderr


def test_a_peer_drives_a_function_recipe_and_resumes_where_it_stopped(tmp_path):
    from gaitctl.core.recipe import load_recipe
    from gaitctl.runs.log import LOG_NAME, read_log
    from gaitctl.runs.runner import run

    recipe = ROOT / "recipes" / "functions" / "branin.yaml"
    overrides = {"optimiser": {"kind": "optuna_tpe", "n_startup_trials": 2}, "budget.trials": 6}
    whole = run(load_recipe(recipe, overrides), tmp_path / "whole")
    run(load_recipe(recipe, {**overrides, "budget.trials": 3}), tmp_path / "split")
    resumed = run(load_recipe(recipe, overrides), tmp_path / "split", resume=True, force=True)
    trials = [[(r["params"], r["score"]) for r in read_log(tmp_path / name / LOG_NAME).records if r["type"] == "trial"]
              for name in ("whole", "split")]
    assert whole.status == resumed.status == "completed" and trials[0] == trials[1] and len(trials[0]) == 6
    assert np.isfinite([score for _, score in trials[0]]).all()
    header = read_log(tmp_path / "whole" / LOG_NAME).records[0]
    assert header["optimiser"]["library"].startswith("optuna ")
