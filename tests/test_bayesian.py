import textwrap

import numpy as np
import pytest

from gaitctl.core.errors import InputError, RunStateError
from gaitctl.core.optimiser import ask_rng
from gaitctl.core.recipe import load_recipe
from gaitctl.core.space import ParameterSpace, SpaceSpec
from gaitctl.optimisers.bayesian import BayesianConfig, BayesianOptimisation
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.runner import run
from gaitctl.testing import completed

SPACE = """
space:
  dimensions:
    B_max: {low: 5, high: 12, step: 1, unit: mT}
    f: {unit: Hz, segments: [{low: 0.5, high: 2, step: 0.5}, {low: 2, high: 20, step: 2}], extra_values: [11]}
    alpha1: {low: 10, high: 50, step: 5, unit: deg}
    alpha2: {low: 40, high: 80, step: 5, unit: deg}
  constraints: ["alpha2 - alpha1 >= 3"]
"""


def recipe(write, name, optimiser, trials=12, extra=""):
    text = f"name: {name}\nseed: 2\nrobot: {{kind: function, target: \"helpers:millirobot_like\"}}\n" \
           f"tracker: {{kind: sim, noise_std: 0.05}}\n{textwrap.dedent(SPACE)}optimiser:\n" \
           f"{textwrap.indent(textwrap.dedent(optimiser).strip(), '  ')}\nbudget: {{trials: {trials}}}\n{extra}"
    return write(text, f"{name}.yaml")


def trials(run_dir):
    return [r for r in read_log(run_dir / LOG_NAME).records if r["type"] == "trial" and r["status"] == "completed"]


def space_of(write):
    return load_recipe(recipe(write, "s", "kind: bayesian\nmode: paper")).space


def test_hyperparameters_follow_the_papers_rules(write):
    bo = BayesianOptimisation(BayesianConfig(mode="paper"), space=space_of(write))
    assert bo.length_scales == {"B_max": 1.75, "f": 4.875, "alpha1": 10.0, "alpha2": 10.0}
    assert bo.signal_variance == 1.85  # half the 3.7 mm body length
    assert BayesianOptimisation(BayesianConfig(mode="paper", length_scales=2.0, signal_variance=1.0),
                                space=space_of(write)).length_scales["f"] == 2.0


def test_noise_variance_from_the_largest_repeat_variance_of_a_run(tmp_path, write):
    from gaitctl.apps.csv_import import import_csv

    space_recipe = recipe(write, "s", "kind: bayesian\nmode: paper")
    table = tmp_path / "sweep.csv"
    table.write_text("B_max,f,alpha1,alpha2,score\n10,11,30,60,1.0\n10,11,30,60,1.4\n10,11,30,60,1.2\n"
                     "10,2,30,60,0.5\n10,2,30,60,0.6\n12,8,20,65,2.0\n")
    import_csv(table, load_recipe(space_recipe), tmp_path / "sweep")
    bo = BayesianOptimisation(BayesianConfig(mode="paper", noise_variance={"from_repeats": str(tmp_path / "sweep")}),
                              space=space_of(write))
    assert bo.noise_variance == pytest.approx(np.var([1.0, 1.4, 1.2], ddof=1))


def test_initial_sets_come_first_even_off_the_grid_then_ei_chooses(tmp_path, write):
    path = recipe(write, "initial", """
        kind: bayesian
        mode: paper
        initial: [{B_max: 10, f: 11, alpha1: 30, alpha2: 60}, {B_max: 12, f: 8, alpha1: 20, alpha2: 65}]
        initial_repeats: 2
        """, trials=8)
    run(load_recipe(path), tmp_path / "run")
    done = trials(tmp_path / "run")
    assert [d["params"]["f"] for d in done[:4]] == [11, 11, 8, 8]
    space = load_recipe(path).space
    assert all(space.row(d["params"]) is not None for d in done[4:])  # EI proposes grid points only


def test_stages_hold_their_dimensions_converge_and_stop(tmp_path, write):
    path = recipe(write, "stages", """
        kind: bayesian
        mode: paper
        noise_variance: 0.01
        initial: [{B_max: 10, f: 11, alpha1: 30, alpha2: 60}]
        stages:
          - {fix: {alpha1: 30, alpha2: 60}, trials: 6}
          - {fix: {B_max: 10, f: 2}, trials: 6, converge_after: 2}
          - {trials: 4}
        """, trials=100)
    result = run(load_recipe(path), tmp_path / "run")
    assert "stages finished" in result.reason
    done = trials(tmp_path / "run")[1:]
    first, rest = done[:6], done[6:]
    assert all((d["params"]["alpha1"], d["params"]["alpha2"]) == (30, 60) for d in first)
    second = [d for d in rest if (d["params"]["B_max"], d["params"]["f"]) == (10, 2)]
    assert 2 <= len(second) <= 6
    assert len(done) < 16 or len(second) == 6


def test_a_late_run_ranks_by_log_ei_not_by_index_zero():
    spec = SpaceSpec.model_validate({"dimensions": {"x": {"low": 0, "high": 99, "step": 1}}})
    space = ParameterSpace.from_spec(spec)
    bo = BayesianOptimisation(BayesianConfig(mode="paper", prior_mean=-50.0, signal_variance=1e-2, length_scales=5.0,
                                             noise_variance=1e-4), space=space)
    bo.tell(completed(0, {"x": 50}, 10.0))
    mean, variance = bo.gp.mean, bo.gp.variance
    with np.errstate(under="ignore"):
        from scipy.stats import norm
        z = (mean - 10.1) / np.sqrt(variance)
        plain = np.sqrt(variance) * (z * norm.cdf(z) + norm.pdf(z))
    assert (plain == 0).all()  # plain EI has underflowed everywhere
    proposal = bo.ask(ask_rng(0, 1))["x"]
    assert proposal != 0 and abs(proposal - 50) <= 5


def test_abandoned_points_are_not_proposed_again(write):
    from gaitctl.core.trial import FinishedTrial, TrialStatus

    bo = BayesianOptimisation(BayesianConfig(mode="paper", initial=[{"B_max": 10, "f": 11, "alpha1": 30, "alpha2": 60}]),
                              space=space_of(write))
    bo.tell(completed(0, {"B_max": 10, "f": 11, "alpha1": 30, "alpha2": 60}, 1.5))
    first = bo.ask(ask_rng(0, 1))
    bo.tell(FinishedTrial(1, first, TrialStatus.ABANDONED))
    assert bo.ask(ask_rng(0, 2)) != first


def test_prior_mean_is_the_posterior_mean_of_the_source_run(tmp_path, write):
    source = recipe(write, "source", "kind: bayesian\nmode: paper\ninitial: [{B_max: 10, f: 11, alpha1: 30, alpha2: 60}]", trials=10)
    run(load_recipe(source), tmp_path / "source")
    target = recipe(write, "target", f"""
        kind: bayesian
        mode: paper
        prior_mean: {{from_runs: ["{tmp_path / 'source'}"]}}
        initial: [{{B_max: 10, f: 11, alpha1: 30, alpha2: 60}}]
        """, trials=6)
    experiment = load_recipe(target)
    bo = experiment.build("optimiser", space=experiment.space, seed=2)
    # the source's own GP, rebuilt from its log with its logged hyperparameters
    header = read_log(tmp_path / "source" / LOG_NAME).records[0]
    hyper = header["optimiser"]["hyperparameters"]
    from gaitctl.bo.gp import grid_gp
    rebuilt = grid_gp(experiment.space, [hyper["length_scales"][n] for n in experiment.space.names],
                      hyper["signal_variance"], hyper["noise_variance"], 0.0)
    for t in trials(tmp_path / "source"):
        rebuilt.add(np.array([float(t["params"][n]) for n in experiment.space.names]), t["score"], 0.0)
    assert np.max(np.abs(bo.prior.at_grid - rebuilt.mean)) < 1e-10
    run(experiment, tmp_path / "target")
    logged = read_log(tmp_path / "target" / LOG_NAME).records[0]["optimiser"]["hyperparameters"]["prior_mean"]
    import hashlib
    digest = hashlib.sha256((tmp_path / "source" / LOG_NAME).read_bytes()).hexdigest()
    assert logged["sources"] == [{"run": str(tmp_path / "source"), "log_sha256": digest, "trials": 10}]


def test_a_grown_prior_run_blocks_resume_unless_forced(tmp_path, write):
    source = recipe(write, "source", "kind: bayesian\nmode: paper\ninitial: [{B_max: 10, f: 11, alpha1: 30, alpha2: 60}]", trials=5)
    run(load_recipe(source), tmp_path / "source")
    target = recipe(write, "target", f'kind: bayesian\nmode: paper\nprior_mean: {{from_runs: ["{tmp_path / "source"}"]}}', trials=4)
    run(load_recipe(target), tmp_path / "target")
    log = tmp_path / "target" / LOG_NAME
    log.write_bytes(b"".join(log.read_bytes().splitlines(keepends=True)[:-3]))  # the target stopped early
    bigger = recipe(write, "source", "kind: bayesian\nmode: paper\ninitial: [{B_max: 10, f: 11, alpha1: 30, alpha2: 60}]", trials=7)
    run(load_recipe(bigger), tmp_path / "source", resume=True, force=True)
    with pytest.raises(RunStateError, match="optimiser's inputs"):
        run(load_recipe(target), tmp_path / "target", resume=True)
    assert run(load_recipe(target), tmp_path / "target", resume=True, force=True).status == "completed"
    forced = [r for r in read_log(log).records if r["type"] == "event" and r["event"] == "force"]
    assert forced[0]["optimiser"]["hyperparameters"]["prior_mean"]["sources"][0]["trials"] == 7


def test_missing_source_run_is_a_clear_input_error(tmp_path, write):
    path = recipe(write, "t", f'kind: bayesian\nmode: paper\nprior_mean: {{from_runs: ["{tmp_path / "nothing"}"]}}')
    with pytest.raises(InputError, match=r"optimiser.prior_mean.from_runs\[0\]: not a run directory"):
        load_recipe(path)


def test_the_paper_mode_needs_a_discrete_numeric_space(write):
    path = write("""
        name: c
        robot: {kind: function, target: "helpers:bump"}
        space: {dimensions: {x: {low: 0, high: 1}}}
        optimiser: {kind: bayesian, mode: paper}
        budget: {trials: 3}
        """)
    with pytest.raises(InputError, match="optimiser.mode: mode: paper needs a discrete numeric space"):
        load_recipe(path)


def test_marginal_likelihood_fitting_changes_the_hyperparameters(write):
    space = space_of(write)
    bo = BayesianOptimisation(BayesianConfig(mode="paper", fit_hyperparameters=True), space=space)
    rng = np.random.default_rng(0)
    from helpers import millirobot_like
    for i in range(8):
        params = space.sample(rng)
        bo.tell(completed(i, params, millirobot_like(params)))
    fitted = bo._fitted_gp()
    assert fitted.n == 8 and not np.allclose(fitted.length_scales, bo.gp.length_scales)
    assert space.violation(bo.ask(ask_rng(0, 8))) is None


def test_resume_from_the_header_recipe_keeps_dimension_order(tmp_path, write):
    path = recipe(write, "order", "kind: grid", trials=20)
    experiment = load_recipe(path)
    run(experiment, tmp_path / "reference")
    data = (tmp_path / "reference" / LOG_NAME).read_bytes().splitlines(keepends=True)
    (tmp_path / "cut").mkdir()
    (tmp_path / "cut" / LOG_NAME).write_bytes(b"".join(data[:12]))
    from typer.testing import CliRunner

    from gaitctl.apps.cli import app
    assert CliRunner().invoke(app, ["resume", str(tmp_path / "cut"), "-q"]).exit_code == 0
    assert [t["params"] for t in trials(tmp_path / "cut")] == [t["params"] for t in trials(tmp_path / "reference")]
    assert list(trials(tmp_path / "cut")[0]["params"]) == ["B_max", "f", "alpha1", "alpha2"]
