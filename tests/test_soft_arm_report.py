"""The soft arm report from small real runs: medians and IQR as numpy computes them from the logs,
the forward-model variants side by side, Fig. 2 from the models that synthesised each gait, a
reuse run's r over the whole reused ensemble; and the tasks' targets, the shipped campaigns."""

import dataclasses

import numpy as np
import pytest
import yaml
from conftest import ROOT
from helpers import recipe_script
from scipy.stats import mannwhitneyu, wilcoxon

from gaitctl.apps.campaign.expand import load_campaign
from gaitctl.core.recipe import load_recipe
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.runner import run
from gaitctl.runs.sources import read_run
from gaitctl.systems.soft_arm import arm, forward_model, tasks
from gaitctl.systems.soft_arm import figures as soft_arm_figures
from gaitctl.systems.soft_arm import report as soft_arm_report
from gaitctl.systems.soft_arm import results
from gaitctl.systems.soft_arm.cpg_bootstrap import CPGBootstrapConfig
from gaitctl.systems.soft_arm.plant import Plant
from gaitctl.systems.soft_arm.robot import SoftArm

TRAJECTORY = ROOT / "recipes" / "soft_arm" / "trajectory.yaml"
ARM = Plant()  # the robot's default plant, from which its targets are computed


def small(folder, robot="task: double_loop", optimiser="", trials=3, name="recipe.yaml"):
    """The trajectory recipe at test size (the test-size edits of tests/test_cpg_bootstrap.py)."""
    text = TRAJECTORY.read_text().replace("task: double_loop", robot).replace("babbling_cycles: 80", "babbling_cycles: 6")
    text = text.replace("epochs: 1000", "epochs: 15").replace("particles: 50", "particles: 6")
    text = text.replace("iterations: 500", "iterations: 4" + optimiser).replace("trials: 10", f"trials: {trials}")
    if "strategy:" in optimiser:
        text = text.replace("strategy: select-last-three, ", "")
    path = folder / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Three double-loop seeds, a reach run at point 2 and a reuse of it (2 iterations)."""
    folder = tmp_path_factory.mktemp("soft_arm_runs")
    loop = small(folder)
    for seed in (1, 2, 3):
        assert run(load_recipe(loop, {"seed": seed}), folder / f"loop-{seed}").status == "completed"
    reach = small(folder, "task: reach, reach_point: 2", name="reach.yaml")
    assert run(load_recipe(reach), folder / "reach").status == "completed"
    reuse = small(folder, "task: reach, reach_point_mm: [-140, 60]", trials=2, name="reuse.yaml",
                  optimiser=f", strategy: select-competent-three, ensemble: {{run: {folder / 'reach'}}}")
    assert run(load_recipe(reuse), folder / "reuse").status == "completed"
    report = soft_arm_report.extract([read_run(folder / name) for name in ("loop-1", "loop-2", "loop-3", "reach", "reuse")])
    return folder, report


def measured(run_dir):
    return [-r["score"] for r in read_log(run_dir / LOG_NAME).records if r["type"] == "trial"]


# -- tasks ----------------------------------------------------------------------------------------
def test_the_three_reach_targets_lie_beyond_their_static_points_by_beyond_mm():
    rest = arm.hold(ARM, np.zeros(6))[2:]
    statics = [tasks.static_reach(ARM, p) for p in (1, 2, 3)]
    for point, static in zip((1, 2, 3), statics):
        target = np.array(tasks.beyond_static(ARM, 25.0, point))
        assert np.linalg.norm(target - static) == pytest.approx(25.0)
        assert np.linalg.norm(target - rest) == pytest.approx(np.linalg.norm(static - rest) + 25.0)  # outward
        soft_arm = SoftArm(SoftArm.Config(task="reach", reach_point=point, beyond_mm=25.0), space=None)
        soft_arm.connect()
        assert np.allclose(soft_arm.target[1, 2:], target) and np.isnan(soft_arm.target[[0, *range(2, 8)]]).all()
        assert tasks.static_reference_error(ARM, soft_arm.target, point) == pytest.approx(25.0 ** 2)
    # each point is the one before turned by 120 deg about the rest position: exactly on the
    # linear arm; the nonlinear plant's gravity pulls every bend down a little
    linear = arm.Arm()
    rest = arm.hold(linear, np.zeros(6))[2:]
    statics = [tasks.static_reach(linear, p) for p in (1, 2, 3)]
    turn = np.exp(2j * np.pi / 3)
    for before, after in zip(statics, statics[1:]):
        assert complex(*(after - rest)) == pytest.approx(complex(*(before - rest)) * turn, abs=0.5)


def test_the_figure_eight_has_two_lobes_and_the_off_centre_loops_are_off_centre():
    eight = tasks.figure_eight(ARM)
    assert np.isnan(eight[:, :2]).all()  # the proximal tip is free
    centred = eight[:, 2:] - arm.hold(ARM, np.zeros(6))[2:]

    def sign_changes(values):
        return int(np.sum(np.sign(values) != np.sign(np.roll(values, 1))))

    assert sign_changes(centred[:, 0]) == 2 and sign_changes(centred[:, 1]) == 4  # y at twice the cycle frequency
    assert np.all(np.abs(centred) > 1.0)  # no sample on the crossing
    loop, rest, static = tasks.off_centre_loop(ARM), arm.hold(ARM, np.zeros(6)), arm.hold(ARM, tasks.static_pressures(1))
    centres = loop.mean(axis=0)
    assert np.allclose(centres, rest + 0.5 * (static - rest))
    assert np.allclose(np.hypot(*(loop[:, :2] - centres[:2]).T), 20.0)  # the proximal loop
    assert np.allclose(np.hypot(*(loop[:, 2:] - centres[2:]).T), 35.0)  # the distal loop
    assert np.linalg.norm(centres[2:] - rest[2:]) > 50
    for task, expected in (("figure_eight", eight), ("off_centre_loop", loop)):
        soft_arm = SoftArm(SoftArm.Config(task=task), space=None)
        soft_arm.connect()
        assert np.allclose(soft_arm.target, expected, equal_nan=True)


@pytest.mark.parametrize("robot, field, message", [
    ("task: double_loop, reach_point: 3", "reach_point", "reach_point is the reach task's; task double_loop has none"),
    ("task: figure_eight, beyond_mm: 10", "beyond_mm", "beyond_mm is the reach task's; task figure_eight has none"),
    ("task: figure_eight, reach_phase: 3", "reach_phase", "reach_phase is the reach task's; task figure_eight has none"),
    ("task: off_centre_loop, reach_point_mm: [1, 2]", "reach_point_mm", "reach_point_mm is the reach task's"),
    ("task: reach, reach_point: 2, reach_point_mm: [120, 150]", "reach_point", "reach_point_mm gives the target itself"),
    ("task: reach, beyond_mm: 30, reach_point_mm: [120, 150]", "beyond_mm", "reach_point_mm gives the target itself"),
    ("task: double_loop, profile: hardware_profiles/soft_arm_rig.yaml, plant_effects: {noise: false}", "plant_effects",
     "plant_effects are the simulator's; with a profile the real rig plays the commands; found {'noise': False}"),
    ("task: double_loop, profile: hardware_profiles/soft_arm_rig.yaml, plant: linear", "plant", "plant is the simulator's"),
    ("task: double_loop, plant: linear, plant_effects: {noise: false}", "plant_effects",
     "plant_effects are the nonlinear plant's; the linear plant has none"),
])
def test_an_option_given_where_it_has_no_effect_exits_2_at_the_option(tmp_path, monkeypatch, robot, field, message):
    from typer.testing import CliRunner

    from gaitctl.apps.cli import app

    monkeypatch.chdir(ROOT)  # the profile's path is relative to the repository
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text(TRAJECTORY.read_text().replace("task: double_loop", robot))
    result = CliRunner().invoke(app, ["validate", str(recipe)])
    assert result.exit_code == 2, result.output
    (line,) = [line for line in result.output.splitlines() if f"robot.{field}:" in line]  # at the option's line
    assert line.startswith(f"error: {recipe}:6:") and message in line, result.output


# -- variants -------------------------------------------------------------------------------------
def test_variant_names_and_an_old_log_reads_as_the_paper_s_ensemble():
    assert results.variant({"kind": "cpg_bootstrap", "strategy": "select-last-three"}) == "ensemble (mlp)"
    assert results.variant({"pooling": "pooled", "model": "ridge"}) == "pooled (ridge)"
    assert results.variant({"model": "ridge"}) == "ensemble (ridge)"
    assert results.variant({"bootstrap": False}) == "one-shot (mlp)"
    assert results.variant({"model": "rnn"}) == "ensemble (rnn)"
    assert results.variant({"support": "disagreement", "support_weight": 1.0}) == "ensemble (mlp) + disagreement support"


def test_the_table_is_what_numpy_computes_from_the_logs_and_the_variants_stand_side_by_side(runs, tmp_path):
    folder, report = runs
    loops = [r for r in report.runs if r.task == "double_loop"]
    assert [r.seed for r in loops] == [1, 2, 3] and {r.variant for r in loops} == {"ensemble (mlp)"}
    errors = [measured(folder / f"loop-{seed}") for seed in (1, 2, 3)]
    pooled = [dataclasses.replace(r, variant="pooled (ridge)", iterations=r.iterations[::-1]) for r in loops]
    side_by_side = results.SoftArmReport(loops + pooled)
    rows = results.summary(side_by_side)["double_loop (select-last-three)"]
    assert list(rows) == ["ensemble (mlp)", "pooled (ridge)"]
    ensemble = rows["ensemble (mlp)"]
    for key, column in (("second", 1), ("last", 2)):
        q1, median, q3 = np.percentile([e[column] for e in errors], [25, 50, 75])
        assert ensemble[key] == pytest.approx((median, q1, q3))
    assert ensemble["best"] == pytest.approx(tuple(np.percentile([min(e) for e in errors], [50, 25, 75])))
    assert ensemble["improved_from_2"] == sum(e[2] < e[1] for e in errors)
    assert ensemble["improved_from_1"] == sum(e[2] < e[0] for e in errors)
    test = mannwhitneyu([e[0] for e in errors], [e[2] for e in errors], alternative="two-sided")
    against = rows["pooled (ridge)"]["against_ensemble"]
    assert against["iteration"] == 3 and against["mann_whitney"]["p"] == pytest.approx(test.pvalue)  # its 3rd is 1st
    assert against["mann_whitney"]["U"] == test.statistic and ensemble["against_ensemble"] is None
    paired = wilcoxon([e[0] - e[2] for e in errors])  # seed by seed, the variant minus the ensemble
    assert against["wilcoxon"]["seeds"] == [1, 2, 3] and against["wilcoxon"]["p"] == pytest.approx(paired.pvalue)
    text = soft_arm_report.markdown(side_by_side)
    median, q1, q3 = ensemble["last"]
    assert f"| ensemble (mlp) | 3 | " in text and f"{median:.0f} [{q1:.0f}-{q3:.0f}]" in text
    assert f"U = {test.statistic:g}, p = {test.pvalue:.3g}" in text
    made = {p.name for p in soft_arm_figures.draw(side_by_side, tmp_path)}
    assert {"soft_arm_variants_double_loop_select-last-three.png",
            "soft_arm_fig3_double_loop_select-last-three.png",
            "soft_arm_fig3_double_loop_select-last-three_pooled-ridge.png"} <= made


def _as(run, seed, variant, errors, task=None):
    """`run` as seed `seed` of `variant` measuring `errors` at its first len(errors) iterations."""
    iterations = [dataclasses.replace(it, measured=float(e)) for it, e in zip(run.iterations, errors)]
    return dataclasses.replace(run, seed=seed, variant=variant, iterations=iterations, path=f"{variant}/seed-{seed}",
                               task=task or run.task)


def test_each_variant_is_tested_against_the_ensemble_at_the_last_iteration_both_reached_paired_by_seed(runs):
    _, report = runs
    loop = next(r for r in report.runs if r.task == "double_loop")
    seeds = range(1, 7)
    ensemble = [_as(loop, s, "ensemble (mlp)", [3000, 1000, 100 * s]) for s in seeds]
    worse = [_as(loop, s, "pooled (ridge)", [3000, 1000, 100 * s + 1000]) for s in seeds]
    lower = [_as(loop, s, "one-shot (mlp)", [3000, 1000, 100 * s - 50]) for s in seeds]  # lower by 50 on every seed
    shorter = [_as(loop, s, "ensemble (ridge)", [3000, 1000 + s]) for s in (1, 2, 3, 4, 7)]  # seed 7: no pair
    rows = results.summary(results.SoftArmReport(ensemble + worse + lower + shorter))["double_loop (select-last-three)"]
    last = [100.0 * s for s in seeds]

    against = rows["pooled (ridge)"]["against_ensemble"]
    u = mannwhitneyu([v + 1000 for v in last], last, alternative="two-sided")
    assert against["iteration"] == 3 and against["mann_whitney"]["U"] == u.statistic == 36  # the variant's U
    assert against["mann_whitney"]["p"] == pytest.approx(u.pvalue) and against["mann_whitney"]["verdict"] == "worse"
    assert against["wilcoxon"]["p"] == pytest.approx(wilcoxon([1000.0] * 6).pvalue) and against["wilcoxon"]["p"] < 0.05
    assert against["wilcoxon"]["verdict"] == "worse" and against["wilcoxon"]["median_difference"] == 1000

    against = rows["one-shot (mlp)"]["against_ensemble"]  # lower median, but unpaired p = 0.70
    assert against["median"] < against["baseline_median"] and against["mann_whitney"]["p"] > 0.05
    assert against["mann_whitney"]["verdict"] == "not distinguishable at p = 0.05"
    assert against["wilcoxon"]["verdict"] == "better" and against["wilcoxon"]["W_plus"] == 0

    against = rows["ensemble (ridge)"]["against_ensemble"]  # two iterations: both compared at iteration 2
    assert rows["ensemble (ridge)"]["last_iteration"] == against["iteration"] == 2
    assert rows["ensemble (mlp)"]["last_iteration"] == 3
    assert against["mann_whitney"]["p"] == pytest.approx(
        mannwhitneyu([1001, 1002, 1003, 1004, 1007], [1000] * 6, alternative="two-sided").pvalue)
    assert against["wilcoxon"]["seeds"] == [1, 2, 3, 4]  # only the seeds both ran
    assert against["wilcoxon"]["p"] == pytest.approx(wilcoxon([1, 2, 3, 4]).pvalue)
    assert against["wilcoxon"]["verdict"] == "not distinguishable at p = 0.05"  # p = 0.125 with four seeds

    text = soft_arm_report.markdown(results.SoftArmReport(ensemble + worse + lower + shorter))
    row = next(line for line in text.splitlines() if line.startswith("| ensemble (ridge) |"))
    assert "| 5 | 1003 [1002-1004] | 2 | 1003 [1002-1004] |" in row and "| 2: U = " in row and "| 4 seeds: +2 mm²" in row
    assert next(line for line in text.splitlines() if line.startswith("| ensemble (mlp) |")).count("| 3 |") == 1
    assert ("double_loop (select-last-three), pooled (ridge): at iteration 3, median 1350 mm² against the "
            "ensemble's 350; unpaired: worse (two-sided Mann-Whitney, the variant's U = 36, p = ") in text
    assert "; paired by seed: worse (two-sided Wilcoxon signed-rank of the variant's error minus the ensemble's" in text
    assert ("one-shot (mlp): at iteration 3, median 300 mm² against the ensemble's 350; unpaired: not "
            "distinguishable at p = 0.05") in text
    assert "; paired by seed: better (" in text


def test_targets_not_in_the_paper_are_reported_as_measured_not_against_a_paper_number(runs):
    _, report = runs
    loops = [r for r in report.runs if r.task == "double_loop"]
    others = [dataclasses.replace(r, task=task) for r in loops for task in ("off_centre_loop", "figure_eight")]
    text = soft_arm_report.markdown(results.SoftArmReport(loops + others))
    paper, measured = text.split("Against the paper:")[1].split("Measured where the paper gives no number:")
    for task in ("off_centre_loop", "figure_eight"):
        (line,) = [line for line in measured.splitlines() if line.startswith(f"- {task} (select-last-three)")]
        assert "paper" not in line and "criterion" not in line and "improves from iteration 2 to 3 in" in line
        assert task not in paper
    assert "(the paper: every run improved; criterion: 5 of 6 from iteration 2)" in paper  # the double loop's
    assert ("measured on the tips' true positions (the plant's process noise included, the tracker's noise not)"
            in text) and "rig" not in text
    rig = soft_arm_report.markdown(results.SoftArmReport([dataclasses.replace(loops[0], tracked=True)]))
    assert "crossings of Φ_k; a rig's runs on the tips its tracker recorded." in rig


def test_the_acceptance_wording_compares_r_with_the_paper_s(runs):
    _, report = runs
    loops = [r for r in report.runs if r.task == "double_loop"]
    correlations = [r.correlation() for r in loops]
    text = soft_arm_report.markdown(results.SoftArmReport(loops))
    mean = np.mean(correlations)
    verdict = "within" if 0.7 <= mean <= 0.9 else "not within"
    assert f"double_loop (select-last-three): error-context r {mean:.2f} (95 % interval " in text
    assert f"{verdict} 0.80 ± 0.10 (the paper's 0.80 ± 0.04)" in text


# -- Fig. 2, reach, reuse ---------------------------------------------------------------------------
def test_fig2_draws_the_estimates_of_the_models_that_synthesised_each_gait(runs, tmp_path, monkeypatch):
    _, report = runs
    loop = next(r for r in report.runs if r.task == "double_loop")
    last = loop.iterations[-1]
    assert last.selected == ["trial 0", "trial 1"]
    assert [id(m) for m in loop.synthesising_models(last)] == [id(loop.iterations[0].model), id(loop.iterations[1].model)]
    called = []
    original = forward_model.PhaseModels.predict_gaits
    monkeypatch.setattr(forward_model.PhaseModels, "predict_gaits",
                        lambda self, gaits: called.append(self) or original(self, gaits))
    soft_arm_figures.fig2(results.Group("double_loop", "select-last-three", "ensemble (mlp)"), loop, tmp_path)
    chosen = [loop.iterations[1], min(loop.iterations, key=lambda i: i.measured), last]
    expected = [m for it in chosen for m in loop.synthesising_models(it)]
    assert [id(m) for m in called] == [id(m) for m in expected]  # each once, its estimate drawn for both tips
    assert id(last.model) not in {id(m) for m in called}  # the model trained after the last execution chose nothing
    # the tips at the phases (numbered in the figure) are those the measured error was scored on
    for it in loop.iterations:  # the tracker's tips (cycles, K, 4): its 0.3 mm noise moves the error < 1 %
        at = np.stack([loop.phase_points(it, k) for k in range(1, 9)], axis=1)
        assert np.mean(np.sum((at - loop.target) ** 2, axis=2)) == pytest.approx(it.measured, rel=0.01)


def test_a_reach_run_has_its_static_reference_and_fig5_and_fig7_are_drawn(runs, tmp_path):
    folder, report = runs
    reach = next(r for r in report.runs if r.task == "reach-2")
    assert reach.reference_error == pytest.approx(25.0 ** 2)
    assert np.allclose(reach.reference_point, tasks.static_reach(ARM, 2))
    row = results.summary(results.SoftArmReport([reach]))["reach-2 (select-last-three)"]["ensemble (mlp)"]
    errors = measured(folder / "reach")
    assert row["below_static"] == {"last": int(errors[-1] < 625), "best": int(min(errors) < 625)}
    assert (f"below the static reach error (625 mm²) at iteration 3 in {int(errors[-1] < 625)} of 1 runs"
            in soft_arm_report.markdown(results.SoftArmReport([reach])))
    phase2 = reach.phase_points(reach.iterations[0])
    tips = reach.iterations[0].recording["tips"]
    assert phase2.shape == (2, 4) and np.linalg.norm(phase2[:, 2:] - tips[0, 3:], axis=1).max() < 5.0  # beta = 0: at rest
    made = {p.name for p in soft_arm_figures.draw(report, tmp_path)}
    assert {"soft_arm_fig5_reach.png", "soft_arm_fig7_reuse.png", "soft_arm_fig3_reach-2_select-last-three.png"} <= made


def test_the_static_reference_is_read_from_a_logged_robot_of_every_option_whatever_its_plant():
    # the log holds every option, defaults included (plant_effects beside plant: linear too)
    for plant in ("linear", "nonlinear"):
        logged = {"kind": "soft_arm", **SoftArm.Config(task="reach", reach_point=3, plant=plant).model_dump(mode="json")}
        soft_arm = SoftArm(SoftArm.Config(task="reach", reach_point=3, plant=plant), space=None)
        soft_arm.connect()
        point, error = results._static_reference(logged, soft_arm.target)
        assert np.allclose(point, tasks.static_reach(soft_arm.arm, 3)) and error == pytest.approx(25.0 ** 2)


def test_a_reuse_run_s_r_is_over_the_whole_reused_ensemble(runs):
    _, report = runs
    reach = next(r for r in report.runs if r.task == "reach-2")
    reuse = next(r for r in report.runs if r.strategy == "select-competent-three")
    assert reuse.task == "reach (-140, 60)" and len(reuse.reused) == 3 and len(reuse.iterations) == 2
    error, difference = reuse.matrix()
    assert error.shape == (5, 5)
    members = reach.iterations + reuse.iterations
    data = [forward_model.dataset(i.recording["gaits"], i.recording["commands"], i.recording["tips"]) for i in members]
    assert error[0, 4] == pytest.approx(forward_model.estimation_error(members[0].model, data[4]))
    assert reuse.correlation() == pytest.approx(np.corrcoef(error.ravel(), difference.ravel())[0, 1])
    assert reuse.correlation() != pytest.approx(dataclasses.replace(reuse, reused=[]).correlation())
    assert all(name.startswith(str(reach.path)) or name == "trial 0" for name in reuse.iterations[1].selected)
    assert len(reuse.synthesising_models(reuse.iterations[1])) == 3


def test_a_reuse_whose_reused_run_cannot_be_read_says_so_in_the_table_and_the_figures(runs, tmp_path, monkeypatch):
    import shutil

    folder, report = runs
    shutil.copytree(folder / "reach", tmp_path / "reach")
    reuse = small(tmp_path, "task: reach, reach_point_mm: [-140, 60]", trials=2, name="reuse.yaml",
                  optimiser=f", strategy: select-competent-three, ensemble: {{run: {tmp_path / 'reach'}}}")
    assert run(load_recipe(reuse), tmp_path / "reuse").status == "completed"
    (tmp_path / "reach" / LOG_NAME).unlink()
    (lost,) = soft_arm_report.extract([read_run(tmp_path / "reuse")]).runs
    assert lost.reused == [] and lost.reused_problem == f"{tmp_path / 'reach'}: not a run directory (no {LOG_NAME})"
    text = soft_arm_report.markdown(results.SoftArmReport([lost]))
    table, rest = text.split("### reach (-140, 60) (select-competent-three)")[1].split("Medians with", 1)
    assert (f"Note: {tmp_path / 'reuse'}: the run whose ensemble it reuses, {tmp_path / 'reach'}, cannot be read "
            f"({tmp_path / 'reach'}: not a run directory (no {LOG_NAME})); its ensemble, r and figures hold its own "
            "models only.") in table
    figures = []
    original = soft_arm_figures._figure
    monkeypatch.setattr(soft_arm_figures, "_figure", lambda *a: figures.append(original(*a)) or figures[-1])
    soft_arm_figures.draw(results.SoftArmReport([lost]), tmp_path / "figures")
    def words(text: str) -> str:  # a title as read: a title wider than its figure is broken at spaces
        return " ".join(text.split())

    titles = {words(f._suptitle.get_text() if f._suptitle else ""): [words(a.get_title()) for a in f.axes]
              for f in figures}
    caveat = f"(reused run {tmp_path / 'reach'} unreadable: own models only)"
    fig7 = next(axes for title, axes in titles.items() if title.startswith("Fig. 7"))
    assert fig7[0].endswith(caveat) and f"reusing {tmp_path / 'reach'}" in fig7[0]
    assert next(title for title in titles if title.startswith("Fig. 2")).endswith(caveat)
    # a reused run read, but without some of the models a gait's record names: only its first
    full = next(r for r in report.runs if r.strategy == "select-competent-three")
    short = dataclasses.replace(full, reused=full.reused[:1])
    kept = f"{full.reused_path} trial {full.reused[0].trial}"
    lacking = [(n, it, [name for name in it.selected if name.startswith(full.reused_path) and name != kept])
               for n, it in enumerate(full.iterations, start=1)]
    assert any(names for _, _, names in lacking)  # the synthesised gaits used more than the reused run's first model
    for _, it, names in lacking:
        assert short.unresolved(it) == names and len(short.synthesising_models(it)) == len(it.selected) - len(names)
    assert short.notes() == [f"{full.path}, iteration {n}: {len(names)} of the {len(it.selected)} models that "
                             f"synthesised its gait are not in the ensemble read ({', '.join(names)}); Fig. 2 draws "
                             "the others' estimates only" for n, it, names in lacking if names]
    text = soft_arm_report.markdown(results.SoftArmReport([short]))
    assert all(f"Note: {note}." in text for note in short.notes())
    assert short.caveat() == f"{sum(len(names) for _, _, names in lacking)} synthesising model(s) not found"
    assert full.caveat() == "" and full.notes() == []


def test_the_docs_show_the_reach_figures_of_reach_yaml_s_variant_as_draw_names_them(runs, tmp_path):
    update_docs = recipe_script("soft_arm", "update_docs")
    _, report = runs
    support = "ensemble (mlp) + trust_region support"
    reach = next(r for r in report.runs if r.task == "reach-2")
    reuse = next(r for r in report.runs if r.strategy == "select-competent-three")
    both = [dataclasses.replace(r, task="reach-1", variant=v) for r in (reach,) for v in (results.BASELINE, support)]
    both += [dataclasses.replace(reuse, variant=v) for v in (results.BASELINE, support)]
    made = {p.name for p in soft_arm_figures.draw(results.SoftArmReport(both), tmp_path)}
    shown = update_docs.shown_figures()
    support_part = "ensemble-mlp-trust_region-support"
    for page in ("soft_arm_fig3_reach.png", "soft_arm_fig5_reach.png"):
        (name,) = shown[page]
        assert name in made and name.endswith(f"_{support_part}.png"), (page, name)
    (reused,) = shown["soft_arm_fig7_reuse.png"]  # reuse.yaml's variant: the support term, as reach.yaml's
    assert reused == f"soft_arm_fig7_reuse_{support_part}.png" and reused in made
    loop = next(r for r in report.runs if r.task == "double_loop")
    made = {p.name for p in soft_arm_figures.draw(results.SoftArmReport([loop, dataclasses.replace(loop, variant="x")]),
                                                  tmp_path)}
    assert {name for page, names in shown.items() if "double_loop" in page for name in names} <= made


# -- the shipped campaigns --------------------------------------------------------------------------
def test_the_soft_arm_campaigns_expand_to_six_seeds_of_every_task(monkeypatch):
    monkeypatch.chdir(ROOT)
    counts = {}
    for path in sorted((ROOT / "recipes" / "campaigns").glob("soft_arm_*.yaml")):
        doc = yaml.safe_load(path.read_text())
        for entry in doc["optimisers"]:
            assert set(entry) - {"kind", "name"} <= set(CPGBootstrapConfig.model_fields), entry
        campaign = load_campaign(path)
        assert {r.seed for r in campaign.runs} == set(range(1, 7)), path
        counts[path.stem] = {(r.problem, r.optimiser) for r in campaign.runs}
        for r in campaign.runs:  # a run named for its support term has it, and eq9 has none
            support = r.experiment.recipe.optimiser.options.get("support", "none")
            assert (support == "trust_region") if r.optimiser == "support" else (support == "none"), (path, r.optimiser)
    assert {p for p, _ in counts["soft_arm_reach"]} == {"reach-1", "reach-2", "reach-3"}
    assert {o for _, o in counts["soft_arm_reach"]} == {"support"}
    assert {p for p, _ in counts["soft_arm_reach_eq9"]} == {"reach-1", "reach-2", "reach-3"}
    assert {o for _, o in counts["soft_arm_reach_eq9"]} == {"eq9"}
    assert len({o for _, o in counts["soft_arm_trajectory"]}) == 6
    assert {p for p, _ in counts["soft_arm_reuse"]} == {"reuse-1", "reuse-2", "reuse-3"}
    assert {o for _, o in counts["soft_arm_reuse"]} == {"support", "eq9"}
    assert {p for p, _ in counts["soft_arm_tasks"]} == {"off_centre_loop", "figure_eight"}
