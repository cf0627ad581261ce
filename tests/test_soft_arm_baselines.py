"""Baselines beside the bootstrapped ensemble (per-phase ridge, a recurrent model, one pooled
model, one-shot) and the data-support term of eq. 9: the model kinds, what each run trains,
resume, and the recipe checks."""

import json
import shutil
import sys

import numpy as np
import pytest
from conftest import ROOT
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.extras import MissingExtra
from gaitctl.core.recipe import load_recipe
from gaitctl.runs.log import LOG_NAME, load_artifact, read_log
from gaitctl.runs.runner import run
from gaitctl.systems.soft_arm import arm, cpg, forward_model, tasks
from gaitctl.systems.soft_arm.cpg_bootstrap import CPGBootstrap, Member, babbling_context

TRAJECTORY = ROOT / "recipes" / "soft_arm" / "trajectory.yaml"
ARM = arm.Arm()
DT = 0.01


def small_recipe(write, *, trials=3, options="", robot="", name="recipe.yaml"):
    """The trajectory recipe at test size (4 babbling cycles, 10 epochs, a small swarm) with
    more optimiser options."""
    text = TRAJECTORY.read_text().replace("babbling_cycles: 80", "babbling_cycles: 4")
    if "model: ridge" not in options and "model: rnn" not in options:  # the MLP's options at their defaults
        text = text.replace("epochs: 1000", "epochs: 10")
    text = text.replace("particles: 50", "particles: 6")
    text = text.replace("iterations: 500", "iterations: 4" + options).replace("trials: 10", f"trials: {trials}")
    if robot:
        text = text.replace("task: double_loop", robot)
    if "strategy" in options:
        text = text.replace("strategy: select-last-three, ", "")
    return write(text, name)


def records(run_dir, kind):
    return [r for r in read_log(run_dir / LOG_NAME).records if r["type"] == kind]


def recorded(gaits, seed=0):
    """Consecutive gaits (cycles, 6, 8) played from rest on the simulator, as a dataset."""
    t = np.arange(int(np.ceil(len(gaits) * cpg.period() / DT)) + 1) * DT
    psi = cpg.phase(t)
    u = cpg.commands(gaits, psi)
    tips = arm.sense(ARM, arm.tips(ARM, u, DT), np.random.default_rng(seed))
    return forward_model.dataset(gaits, np.column_stack([t, psi, u]), np.column_stack([t, tips]))


def babbling(base, cycles, seed):
    rng = np.random.default_rng(seed)
    gaits = np.concatenate([np.repeat(base[None], 3, 0), np.clip(base + rng.normal(0, 15, (cycles, 6, 8)), 0, 90)])
    return gaits, recorded(gaits, seed)


@pytest.fixture
def rnn_calls(monkeypatch):
    """The keyword arguments of every training of the recurrent model (rnn_model.train, run)."""
    from gaitctl.systems.soft_arm import rnn_model

    calls, real = [], rnn_model.train
    monkeypatch.setattr(rnn_model, "train", lambda data, **kw: calls.append(kw) or real(data, **kw))
    return calls


def random_data(n=160):
    rng = np.random.default_rng(1)
    return forward_model.Dataset(rng.uniform(0, 90, (n, 144)), rng.normal(0, 20, (n, 4)), np.arange(n) % 8)


# -- the model kinds ------------------------------------------------------------------------------
@pytest.mark.parametrize("kind, options", [("mlp", {"hidden": 8, "epochs": 5, "seed": 1}), ("ridge", {"alpha": 0.1}),
                                           ("rnn", {"hidden": 8, "epochs": 5, "seed": 1})])
def test_each_kind_predicts_its_shapes_and_round_trips_its_arrays_exactly(kind, options, rnn_calls):
    model, loss = forward_model.train(random_data(), kind=kind, **options)
    assert model.kind == kind and np.isfinite(loss)
    windows = np.random.default_rng(2).uniform(0, 90, (5, 8, 144))
    gaits = np.random.default_rng(3).uniform(0, 90, (5, 6, 8))
    assert model.predict(windows).shape == (5, 8, 4) and model.predict_gaits(gaits).shape == (5, 8, 4)
    arrays = model.to_arrays()
    assert str(arrays["kind"]) == kind
    again = forward_model.from_arrays({n: a.copy() for n, a in arrays.items()})
    assert type(again) is type(model)
    assert np.array_equal(again.predict(windows), model.predict(windows))
    assert all(np.array_equal(a, again.to_arrays()[n]) for n, a in arrays.items())
    # one window per row, each seen by its own phase's model: what predict gives at that phase
    phases = np.random.default_rng(4).integers(0, 8, 5)
    at = model.predict_at(windows[np.arange(5), phases], phases)
    assert np.allclose(at, model.predict(windows)[np.arange(5), phases], rtol=1e-12, atol=1e-9)
    data = random_data(40)
    error = np.mean(np.sum((model.predict_at(data.windows, data.phases) - data.tips) ** 2, axis=1))
    assert forward_model.estimation_error(model, data) == pytest.approx(error)


def test_arrays_without_a_kind_are_the_mlp_of_older_logs_and_an_rnn_without_torch_says_what_to_install(monkeypatch):
    data = random_data()
    model, _ = forward_model.train(data, hidden=8, epochs=5, seed=1)
    unmarked = {n: a for n, a in model.to_arrays().items() if n != "kind"}
    assert isinstance(forward_model.from_arrays(unmarked), forward_model.PhaseModels)
    rnn, _ = forward_model.train(data, kind="rnn", hidden=3, epochs=2, seed=1)
    monkeypatch.setitem(sys.modules, "torch", None)  # as on an install without torch
    loaded = forward_model.from_arrays(rnn.to_arrays())  # a logged rnn model predicts with NumPy alone
    assert np.array_equal(loaded.predict(data.windows[:2, None].repeat(8, 1)), rnn.predict(data.windows[:2, None].repeat(8, 1)))
    with pytest.raises(MissingExtra, match="PyTorch"):
        forward_model.train(data, kind="rnn", hidden=3, epochs=2, seed=1)


def test_ridge_beats_the_mean_on_held_out_babbling_of_the_simulator():
    base = np.random.default_rng(5).uniform(20, 70, (6, 8))
    _, train = babbling(base, 80, seed=1)
    _, held_out = babbling(base, 20, seed=2)
    model, _ = forward_model.train(train, kind="ridge")
    spread = np.mean(np.sum((held_out.tips - train.tips.mean(0)) ** 2, axis=1))
    assert forward_model.estimation_error(model, held_out) < 0.1 * spread  # 0.03 measured


# -- what a run trains ----------------------------------------------------------------------------
def recordings(run_dir):
    out = []
    for trial in records(run_dir, "trial"):
        art = {a["name"]: load_artifact(run_dir, a) for a in trial["repeats"][-1]["artifacts"]}
        out.append(forward_model.dataset(art["gaits"], art["commands"], art["tips"]))
    return out


def model_of(run_dir, note):
    return forward_model.from_arrays({a["name"]: load_artifact(run_dir, a) for a in note["artifacts"]})


def test_pooled_keeps_one_model_trained_on_every_recording_so_far(tmp_path, write):
    recipe = small_recipe(write, options=", model: ridge, pooling: pooled")
    assert run(load_recipe(recipe), tmp_path / "run").status == "completed"
    learnt, data = records(tmp_path / "run", "learnt"), recordings(tmp_path / "run")
    assert [n["trained_on"] for n in learnt] == [["trial 0"], ["trial 0", "trial 1"], ["trial 0", "trial 1", "trial 2"]]
    assert [n["selected"] for n in learnt] == [[], ["trial 0"], ["trial 1"]]  # one member: the newest pooled model
    assert learnt[2]["samples"] == sum(len(d.phases) for d in data)
    expected, _ = forward_model.train(forward_model.concatenated(data), kind="ridge")
    assert np.array_equal(model_of(tmp_path / "run", learnt[2]).coef, expected.coef)
    assert records(tmp_path / "run", "header")[0]["optimiser"]["pooling"] == "pooled"


def test_one_shot_trains_on_iteration_one_only_and_synthesises_from_it_with_a_new_swarm_each_time(tmp_path, write,
                                                                                                 monkeypatch):
    trained = []
    real = forward_model.train
    monkeypatch.setattr(forward_model, "train", lambda data, **kw: trained.append(kw) or real(data, **kw))
    recipe = small_recipe(write, options=", model: ridge, bootstrap: false")
    assert run(load_recipe(recipe), tmp_path / "run").status == "completed"
    assert len(trained) == 1
    learnt, trials = records(tmp_path / "run", "learnt"), records(tmp_path / "run", "trial")
    assert [n["selected"] for n in learnt] == [[], ["trial 0"], ["trial 0"]]
    assert [n["trained_on"] for n in learnt] == [["trial 0"]] * 3
    assert "samples" in learnt[0] and not any("samples" in n for n in learnt[1:])
    assert len({tuple(a["sha256"] for a in n["artifacts"]) for n in learnt}) == 1  # the one model, logged each time
    assert trials[1]["params"] != trials[2]["params"] and all(t["repeats"][-1]["artifacts"] for t in trials)
    assert records(tmp_path / "run", "header")[0]["optimiser"]["bootstrap"] is False


RESUMED = {"mlp": "", "ridge": ", model: ridge", "pooled": ", model: ridge, pooling: pooled",
           "one-shot": ", model: ridge, bootstrap: false", "rnn": ", model: rnn, rnn_hidden: 5, rnn_epochs: 7",
           "trust_region": ", model: ridge, support: trust_region, support_weight: 0.5"}


def _cut(run_dir, keep):
    """The log as a kill leaves it: the records before the first that `keep` refuses."""
    lines = (run_dir / LOG_NAME).read_text().splitlines(keepends=True)
    at = next(i for i, line in enumerate(lines) if not keep(json.loads(line)))
    (run_dir / LOG_NAME).write_text("".join(lines[:at]))


@pytest.mark.parametrize("kind", list(RESUMED))
def test_resume_restores_the_models_and_the_next_gait_and_trains_a_killed_training_again_identically(
        tmp_path, write, monkeypatch, rnn_calls, kind):
    recipe = small_recipe(write, options=RESUMED[kind])
    run(load_recipe(recipe), tmp_path / "reference")

    def outcome(run_dir):
        return ([(t["trial"], t["params"], t["score"]) for t in records(run_dir, "trial")],
                [[a["sha256"] for a in n["artifacts"]] for n in records(run_dir, "learnt")],
                [(n["predicted_error"], n.get("support")) for n in records(run_dir, "learnt")])

    trained = []
    real = forward_model.train
    monkeypatch.setattr(forward_model, "train", lambda data, **kw: trained.append(kw) or real(data, **kw))
    after_models = tmp_path / "after-models"  # killed as trial 2 began: models of trials 0 and 1 logged
    shutil.copytree(tmp_path / "reference", after_models)
    _cut(after_models, lambda r: not (r["type"] == "trial_start" and r["trial"] == 2))
    assert run(load_recipe(recipe), after_models, resume=True).status == "completed"
    assert outcome(after_models) == outcome(tmp_path / "reference")
    assert len(trained) == (0 if kind == "one-shot" else 1)  # trial 2's own model only: none restored by training
    while_training = tmp_path / "while-training"  # killed while trial 1's model was trained
    shutil.copytree(tmp_path / "reference", while_training)
    _cut(while_training, lambda r: not (r["type"] == "learnt" and r["trial"] == 1))
    trained.clear()
    assert run(load_recipe(recipe), while_training, resume=True).status == "completed"
    assert outcome(while_training) == outcome(tmp_path / "reference")
    assert len(trained) == (0 if kind == "one-shot" else 2)
    notes = records(tmp_path / "reference", "learnt")
    if kind == "trust_region":
        assert all(n["support"] >= 0 for n in notes[1:]) and "support" not in notes[0]
    else:
        assert not any("support" in n for n in notes)
    if kind == "rnn":
        assert rnn_calls[0]["hidden"] == 5 and rnn_calls[0]["epochs"] == 7
        assert records(tmp_path / "reference", "header")[0]["optimiser"]["rnn_hidden"] == 5


# -- the data-support term ------------------------------------------------------------------------
def _reaching(support, weight, members_from, kind):
    """The optimiser at iteration 4 of a reach: three members from babbling around beta = 0 and
    two mild gaits, the target a point the arm reached in that data."""
    experiment = load_recipe(TRAJECTORY)
    options = {"model": kind, "particles": 30, "iterations": 150, "selected": 3, "support": support,
               **({"support_weight": weight} if support != "none" else {})}
    optimiser = CPGBootstrap(CPGBootstrap.Config(**options), space=experiment.space, seed=0)
    for index, (base, gaits, data) in enumerate(members_from):
        model, _ = forward_model.train(data, kind=kind, **({"hidden": 16, "epochs": 200, "seed": index}
                                                            if kind == "mlp" else {}))
        optimiser.members.append(Member(model, base, f"trial {index}", (babbling_context(gaits, base),),
                                        (f"trial {index}",)))
    reach = members_from[1][2].tips[members_from[1][2].phases == 1][0, 2:]  # a distal tip the arm reached at Phi_2
    optimiser.target = tasks.reach(tuple(reach), phase=2)
    return optimiser


@pytest.fixture(scope="module")
def babbled():
    out = []
    for seed, level in enumerate((0.0, 10.0, 20.0)):
        base = np.full((6, 8), level)
        gaits, data = babbling(base, 12, seed)
        out.append((base, gaits, data))
    return out


def _beyond_data(optimiser, gait):
    """kPa beyond the babbling radius of the nearest recording the selected models learnt from."""
    return min(max(np.linalg.norm(gait - c.gait) - c.radius, 0.0) for m in optimiser.members for c in m.contexts)


def test_the_trust_region_keeps_a_one_point_reach_near_the_data_where_eq_9_alone_does_not(babbled):
    found = {}
    for support, weight in (("none", 0.0), ("trust_region", 1.0)):
        optimiser = _reaching(support, weight, babbled, "ridge")
        gaits = [tasks.gait_from_params(optimiser.ask(np.random.default_rng(seed))) for seed in (1, 2)]
        losses = [optimiser.losses(g[None], optimiser.selection()) for g in gaits]
        found[support] = [(_beyond_data(optimiser, g), float(loss[0]), float(term[0]))
                          for g, (loss, term) in zip(gaits, losses)]
    assert all(beyond > 50 for beyond, _, _ in found["none"]), found  # exact zeros of eq. 9 far from the data
    assert all(beyond < 5 and loss < 50 for beyond, loss, _ in found["trust_region"]), found  # near it, still reaching


def test_disagreement_is_the_selected_models_variance_at_every_output(babbled):
    optimiser = _reaching("disagreement", 2.0, babbled, "ridge")
    gaits = np.random.default_rng(0).uniform(0, 90, (4, 6, 8))
    members = optimiser.selection()
    loss, term = optimiser.losses(gaits, members)
    predictions = np.stack([m.model.predict_gaits(gaits) for m in members])
    assert np.allclose(term, 2.0 * predictions.var(axis=0).sum(axis=-1).mean(axis=-1)) and np.all(term > 0)
    assert np.array_equal(loss, optimiser.predicted_errors(gaits, members))  # eq. 9's loss per model, without the term
    same = [members[0]] * 3
    assert np.allclose(optimiser.losses(gaits, same)[1], 0, atol=1e-20)


# -- the recipe checks ----------------------------------------------------------------------------
BAD = [
    ("pooled-competent", ", pooling: pooled, strategy: select-competent-three", "pooling", "select-competent-three"),
    ("one-shot-pooled", ", pooling: pooled, bootstrap: false", "bootstrap", "nothing to pool"),
    ("one-shot-competent", ", bootstrap: false, strategy: select-competent-three", "bootstrap", "nothing to choose"),
    ("negative-weight", ", support: trust_region, support_weight: -1", "support_weight", "greater than or equal to 0"),
    ("weight-without-support", ", support_weight: 2", "support_weight", "no support term"),
    ("disagreement-of-one", ", pooling: pooled, support: disagreement", "support", "use trust_region"),
    ("alpha-of-mlp", ", ridge_alpha: 0.3", "ridge_alpha", "applies to model: ridge"),
    ("rnn-option-of-ridge", ", model: ridge, rnn_epochs: 3", "rnn_epochs", "applies to model: rnn"),
    ("unknown-model", ", model: gp", "model", "'mlp', 'ridge' or 'rnn'"),
    ("hidden-of-ridge", ", model: ridge", "hidden", "applies to model: mlp, not ridge", "optimiser.hidden=20"),
    ("epochs-of-rnn", ", model: rnn", "epochs", "applies to model: mlp, not rnn", "optimiser.epochs=10"),
    ("l2-of-ridge", ", model: ridge", "l2", "its options: ridge_alpha", "optimiser.l2=0.5"),
    ("selected-of-pooled", ", pooling: pooled, selected: 2", "selected", "pooling: pooled keeps one model"),
    ("selected-of-one-shot", ", bootstrap: false, selected: 5", "selected", "bootstrap: false keeps one model"),
]


def _validate(path, *sets):
    return CliRunner().invoke(app, ["validate", str(path), *(a for s in sets for a in ("--set", s))])


@pytest.mark.parametrize("options, field, fragment, sets", [(*b[1:4], b[4:]) for b in BAD], ids=[b[0] for b in BAD])
def test_a_bad_combination_is_an_input_error_at_its_field(write, options, field, fragment, sets):
    result = _validate(small_recipe(write, options=options), *sets)
    assert result.exit_code == 2, result.output + result.stderr
    assert f"optimiser.{field}" in result.stderr and fragment in result.stderr, result.stderr
    assert "Traceback" not in result.stderr


def test_reuse_refuses_models_of_another_kind_or_a_run_that_kept_one_model(tmp_path, write):
    run(load_recipe(small_recipe(write, trials=1, name="mlp.yaml")), tmp_path / "mlp")
    run(load_recipe(small_recipe(write, trials=1, options=", model: ridge, pooling: pooled", name="pooled.yaml")),
        tmp_path / "pooled")
    for source, options, fragment in (("mlp", ", model: ridge", "its forward models are mlp"),
                                      ("pooled", ", model: ridge", "kept one model (pooled or one-shot)"),
                                      ("mlp", ", pooling: pooled", "cannot reuse")):
        reuse = small_recipe(write, trials=1, options=f"{options}, ensemble: {{run: {tmp_path / source}}}",
                             name="reuse.yaml")
        result = _validate(reuse)
        assert result.exit_code == 2 and fragment in result.stderr, result.stderr
    fine = small_recipe(write, trials=1, options=f", ensemble: {{run: {tmp_path / 'mlp'}}}", name="fine.yaml")
    assert _validate(fine).exit_code == 0


def test_an_rnn_without_torch_is_refused_at_the_optimiser_naming_the_extra(write, monkeypatch):
    monkeypatch.setitem(sys.modules, "torch", None)
    result = _validate(small_recipe(write, options=", model: rnn"))
    assert result.exit_code == 2 and "optimiser.kind" in result.stderr and "needs PyTorch" in result.stderr, \
        result.stderr


@pytest.mark.parametrize("sets", [("optimiser.model=ridge",), ("optimiser.model=rnn",),
                                  ("optimiser.model=ridge", "optimiser.selected=3", "optimiser.pooling=pooled",
                                   "optimiser.strategy=select-last-three", "optimiser.ensemble=null")],
                         ids=["ridge", "rnn", "pooled"])
def test_the_shipped_recipes_state_the_mlp_defaults_so_another_model_set_on_them_is_valid(sets):
    recipes = sorted((ROOT / "recipes" / "soft_arm").glob("*.yaml"))
    result = CliRunner().invoke(app, ["validate", *map(str, recipes), *(a for s in sets for a in ("--set", s))])
    assert result.exit_code == 0, result.output + result.stderr
    assert result.output.count(": ok") == len(recipes)
