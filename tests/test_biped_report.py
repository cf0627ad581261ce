"""The biped report on a short learning run: acceptance table, eigenvalue table, Fig. 2-5."""

import json

import numpy as np
import pytest
from helpers import recipe_script
from test_biped_runs import write

from gaitctl.core.recipe import load_recipe
from gaitctl.runs.runner import run
from gaitctl.runs.sources import read_run
from gaitctl.systems.biped import report as biped
from gaitctl.systems.biped.actor_critic import learned


def test_report_of_a_short_learning_run(tmp_path):
    recipe = write(tmp_path, trials=30)
    run(load_recipe(recipe), tmp_path / "run")
    report = biped.extract([read_run(tmp_path / "run")], trials=3, crossings=8, start_trials=2, seeds=(0, 1))
    assert len(report.learning) == 1 and len(report.learning[0].costs) == 30
    weights, _, _ = learned(str(tmp_path / "run"), load_recipe(recipe).space)
    assert list(report.policy.weights) == list(weights)
    assert [e.controller for e in report.eigenvalues] == list(biped.PAPER)
    assert all(f.low <= f.value <= f.high for e in report.eigenvalues for f in e.fits)
    assert report.eigenvalues[0].fits[0].crossings.shape == (3, 9)
    # each controller's fit at both evaluation seeds, their own starts and noise: a spread
    assert all(len(e.values) == 2 and e.values[0] != e.values[1] for e in report.eigenvalues)
    passive_walk = report.eigenvalues[0]
    assert passive_walk.fixed_point == pytest.approx(0.96, abs=0.02) and passive_walk.slope == pytest.approx(0.88, abs=0.02)
    text = biped.markdown(report)
    assert "| passive walking | 0.027 rad ramp | 3 |" in text and "0.88 |" in text and "seed" in text
    assert "biases it towards 0" in text and "learned < hand-designed < passive" in text
    assert f"{passive_walk.median:.2f} ({min(passive_walk.values):.2f} - {max(passive_walk.values):.2f})" in text
    paths = biped.figures(report, tmp_path / "figures")
    assert [p.name for p in paths] == ["biped_fig2_learning_curve.png", "biped_fig3_roll_from_standstill.png",
                                       "biped_fig4_policy.png", "biped_fig5_return_maps.png"]
    assert all(p.stat().st_size > 5000 for p in paths)
    assert np.isfinite(report.before).any()
    # Fig. 3 from standing still on both feet: w = 0 stands
    standing = {s.controller: s for s in report.standing}
    assert list(standing) == ["learned, seed 5", "w = 0", "hand-designed feedback"]
    assert standing["w = 0"].first_walking is None and len(standing["w = 0"].walks) == 20
    assert "| w = 0 | no | - | 0 | no |" in text and "| hand-designed feedback | " in text
    # the law's own gain gives the table's hand-designed eigenvalue; a weaker gain walks slower
    assert [r.gain for r in report.gains][-1] == 0.1 and report.gains[-1].eigenvalue.value == report.eigenvalues[1].fits[0].value
    assert report.gains[0].fixed_point < report.gains[-1].fixed_point and "| 0.01 | 0.78 rad/s |" in text
    # 30 steps reach neither step 100 nor step 1,000: the run is not judged, not failed
    assert f"| {tmp_path / 'run'} | 5 | 30 | n/a | n/a | n/a | n/a |" in text
    assert ("| walking steps on >= 90 % of steps 51-100, in >= 8 of 10 seeds (from w = 0) | 0 of 0 (1 run shorter "
            "than 100 steps) | not judged |") in text
    assert "by step 1,000, in >= 8 of 10 seeds | 0 of 0 (1 run shorter than 1,000 steps) | not judged |" in text
    assert biped.as_json(report)["runs"][0]["clears_by_100"] is None
    assert biped.as_json(report)["runs"][0]["walking_share_51_100"] is None
    assert biped.as_json(report)["runs"][0]["eigenvalue"]["trials"] == report.per_run[str(tmp_path / "run")].fits[0].trials
    assert biped.as_json(report)["walking_step"] == {"airtime_share": 0.75, "lift_mm": 2.0,
                                                     "passive_swing_s": report.swing_s}
    import json

    assert json.loads(json.dumps(biped.as_json(report)))["standing"][1] == {
        "controller": "w = 0", "first_walking_step": None, "walking_steps": 0, "steps": 20, "fell_at_s": None}
    assert biped.as_json(report)["contact"]["learned"] == {"friction_demand": None, "slips": None, "min_normal_n": None,
                                                           "max_ankle_torque_nm": None}
    assert biped.as_json(report)["tile_usage"]["steps"] == 30 and isinstance(biped.as_json(report)["tile_usage"]["steps"], int)
    starts = dict(report.start_ups)
    assert list(starts) == ["w = 0", "hand-designed feedback", "hand-designed feedback on 161 x 161 tiles", "learned, seed 5"]
    assert starts["w = 0"] == [0.0] * 6 and starts["hand-designed feedback"][-1] == 1.0
    row = "| hand-designed feedback | " + " | ".join(f"{share:.1f}" for share in starts["hand-designed feedback"]) + " |"
    assert row in text and "before the next reset" in text
    assert report.usage["steps"] == 30 and 0 < report.usage["policy_tiles"] <= 35 and "of the 35 policy tiles" in text


def test_runs_that_do_not_learn_are_reported_without_a_learning_run(tmp_path):
    """An evaluation of a frozen policy (and w = 0 beside it) gets its tables on its own; the
    acceptance, the eigenvalues and Fig. 2-5 need a learning run."""
    from test_biped_runs import RECIPE

    learning = write(tmp_path, trials=8)
    run(load_recipe(learning), tmp_path / "learning")
    for name, options in {"frozen": f", learn: false, start_from: {{run: {tmp_path / 'learning'}}}",
                          "passive": ", learn: false"}.items():
        (tmp_path / f"{name}.yaml").write_text(RECIPE % (options, 10))
        run(load_recipe(tmp_path / f"{name}.yaml"), tmp_path / name)
    report = biped.extract([read_run(tmp_path / "frozen")])
    text = biped.markdown(report)
    assert text.startswith("## A learned policy frozen\n") and f"| {tmp_path / 'frozen'} | {tmp_path / 'learning'} | 10 |" in text
    assert "Acceptance" not in text and "eigenvalue" not in text and "w = 0" not in text
    assert biped.figures(report, tmp_path / "figures") == [] and biped.csv_files(report) == {}
    assert biped.as_json(report)["policy"] is None and biped.as_json(report)["others"][0]["kind"] == "frozen"
    both = biped.markdown(biped.extract([read_run(tmp_path / name) for name in ("frozen", "passive")]))
    assert "| w = 0 | 1 |" in both and "learned (actor_critic" not in both and "## A learned policy frozen" in both
    assert biped.extract([]) is None  # no biped run at all: no biped report


def test_runs_that_do_not_learn_from_w_0_get_their_own_tables(tmp_path):
    from test_biped_runs import RECIPE

    learning = write(tmp_path, trials=12)
    run(load_recipe(learning), tmp_path / "learning")
    other = {"feedback": RECIPE.replace("{kind: actor_critic%s}", "{kind: biped_feedback}") % 12,
             "passive": RECIPE % (", learn: false", 12),
             "frozen": RECIPE % (f", learn: false, start_from: {{run: {tmp_path / 'learning'}, recipe: {learning}}}", 12),
             "terrain": RECIPE.replace("start_roll_velocity: 0.5}", "start_roll_velocity: 0.5, terrain_changes: "
                                       "[{from_step: 6, lateral_slope: 0.02}]}") % ("", 12)}
    for name, text in other.items():
        (tmp_path / f"{name}.yaml").write_text(text)
        run(load_recipe(tmp_path / f"{name}.yaml"), tmp_path / name)
    runs = [read_run(tmp_path / name) for name in ["learning", *other]]
    report = biped.extract(runs, trials=2, crossings=6, seeds=(0,))
    assert len(report.learning) == 1  # only the learner from w = 0 on flat ground is the acceptance's
    assert {o.kind for o in report.others} == {"hand-designed feedback", "w = 0", "frozen", "terrain change"}
    text = biped.markdown(report)
    for row in ("| learned (actor_critic from w = 0) | 1 |", "| hand-designed feedback | 1 |", "| w = 0 | 1 |",
                f"| {tmp_path / 'terrain'} | 1-6 (before the change) |", f"| {tmp_path / 'terrain'} | 7-12 |", f"| {tmp_path / 'frozen'} | {tmp_path / 'learning'} | 12 |"):
        assert row in text, text
    assert "that did not walk (of them started below 0.3 rad/s) |" in text
    assert "| w = 0 | 1 | 0.75 | 2 (the walking step) |" in text and "steps the last 100 |" in text
    assert "| stance normal force above 20 % of the weight (28.4 N) | not measured by this model | not judged |" in text
    frozen = next(o for o in report.others if o.kind == "frozen")
    cost, _, _ = frozen.window(0, 12)
    assert cost == np.mean(frozen.learning.costs) and frozen.learning.costs.shape == (12,)


def test_the_walk_from_standing_still_ends_where_it_falls():
    from gaitctl.systems.biped.analysis import fine_axes, from_standing
    from gaitctl.systems.biped.feedback import BipedFeedbackConfig, law
    from gaitctl.systems.biped.model import Body
    from gaitctl.systems.biped.tiles import TilePolicy
    from gaitctl.systems.biped.walker import Walker

    overpumped = TilePolicy.of(law(BipedFeedbackConfig(gain=1.0, limit=0.15, target_roll_velocity=4.0)), *fine_axes())
    walk = from_standing("over", overpumped, Walker(Body()), steps=30)
    assert walk.fell_at is not None and max(t for t, _ in walk.trajectory) <= walk.fell_at + 1e-9
    walk = from_standing("law", TilePolicy.of(law(BipedFeedbackConfig()), *fine_axes()), Walker(Body()), steps=8)
    assert walk.fell_at is None and len(walk.walks) == 8


def test_the_reference_controllers_are_computed_once_per_noise_and_kept(tmp_path, monkeypatch):
    # they do not depend on the runs: a second report reads them back (here: with the code that
    # computes them broken, which a cached result never calls), another noise computes afresh
    from gaitctl.systems.biped.robot import BipedConfig

    monkeypatch.setenv("GAITCTL_CACHE_DIR", str(tmp_path / "cache"))
    size = {"trials": 2, "crossings": 4}
    first = biped.references(BipedConfig(), size, 1, seeds=(0,))
    assert [e.controller for e in (first.passive, first.feedback)] == ["passive walking", "hand-designed feedback"]

    def broken(*args, **kwargs):
        raise AssertionError("computed again")

    monkeypatch.setattr(biped, "_gains", broken)
    again = biped.references(BipedConfig(), size, 1, seeds=(0,))
    assert again.feedback.median == first.feedback.median and again.start_ups == first.start_ups
    with pytest.raises(AssertionError, match="computed again"):
        biped.references(BipedConfig(noise={"torque_nm": 0.04}), size, 1, seeds=(0,))
    monkeypatch.setenv("GAITCTL_CACHE_DIR", str(tmp_path / "file"))
    (tmp_path / "file").write_text("")  # a cache folder that cannot be made: computed, not kept
    with pytest.raises(AssertionError, match="computed again"):
        biped.references(BipedConfig(), size, 1, seeds=(0,))


def test_fig_5_labels_both_axes_of_each_return_map_with_their_unit(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from gaitctl.systems.biped.figures import return_maps

    saved = []
    original = Figure.savefig
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: (saved.append(self), original(self, *a, **k))[1])
    crossings = np.array([[0.2, 0.5, 0.8, 1.0], [0.3, 0.6, np.nan, 0.9]])
    return_maps(crossings, crossings, tmp_path / "fig5.png")
    (figure,) = saved
    assert len(figure.axes) == 2
    for axes in figure.axes:  # x(n) against x(n + 1): one quantity, one unit, on both axes
        assert axes.get_xlabel().endswith("(rad/s)") and axes.get_ylabel().endswith("(rad/s)")


def test_a_log_written_before_the_airtime_was_observed_is_read_and_says_neither(tmp_path):
    from test_biped_runs import RECIPE

    from gaitctl.runs.log import LOG_NAME, decode_record, encode_record
    from test_biped import SPACE

    from gaitctl.core.trial import FinishedTrial, Measurement, TrialStatus
    from gaitctl.systems.biped.robot import Biped, BipedConfig

    (tmp_path / "passive.yaml").write_text(RECIPE % (", learn: false", 6))
    run(load_recipe(tmp_path / "passive.yaml"), tmp_path / "passive")
    log = tmp_path / "passive" / LOG_NAME
    records = [decode_record(line) for line in log.read_bytes().splitlines()]
    new = ("airtime_s", "advance_mm", "friction_demand", "min_normal_n", "max_ankle_torque_nm", "slips")
    for record in records:
        for repeat in record.get("repeats", []):
            observations = repeat["observations"]
            assert set(new) <= observations.keys()
            for key in new:
                del observations[key]
            observations["state"] = observations["state"][:10]  # before State.air
    log.write_bytes(b"".join(encode_record(r) for r in records))
    old = read_run(tmp_path / "passive")
    learning = biped.learning_of(old)
    assert learning.walks() == [None] * 6 and np.isnan(learning.walking_share(0, 6))
    assert biped._contact([learning]) == biped.Contact(None, None, None, None)
    last = old.completed[-1]
    robot = Biped(BipedConfig(start_roll_velocity=0.5), space=SPACE)
    seen = last["repeats"][-1]["observations"]
    robot.replay(FinishedTrial(5, last["params"], TrialStatus.COMPLETED, last["score"], (Measurement(last["score"], seen),)))
    assert robot.state.air == 0.0 and robot.steps == 6


def test_update_docs_writes_the_reports_tables_into_the_page_with_their_witness(tmp_path):
    from conftest import ROOT

    from gaitctl.apps import witness

    update_docs = recipe_script("biped", "update_docs")
    (tmp_path / "recipes" / "biped").mkdir(parents=True)
    for name in ("flat", "feedback", "passive"):  # the reproduction's recipes, three steps long, on either model
        recipe = tmp_path / "recipes" / "biped" / f"{name}.yaml"
        recipe.write_text((ROOT / "recipes" / "biped" / f"{name}.yaml").read_text().replace("trials: 1000", "trials: 3"))
        run(load_recipe(recipe, {"seed": 1}), tmp_path / "results" / "biped" / name / "seed-1")
        run(load_recipe(recipe, {"seed": 1, "robot.model": "frontal"}),
            tmp_path / "results" / "biped" / "frontal" / name / "seed-1")
    for folder, table in (("biped", "| 1 |"), ("biped/frontal", "| f |")):
        (tmp_path / "results" / folder / "report").mkdir()
        (tmp_path / "results" / folder / "report" / "biped.md").write_text(f"## The paper's acceptance\n\n| a |\n|---|\n{table}\n")
    (tmp_path / "docs").mkdir()
    page = tmp_path / "docs" / "biped.md"
    page.write_text(f"# Biped\n\n<!-- reproduction: generated by {update_docs.SCRIPT} -->\nNot run.\n"
                    f"<!-- end of reproduction -->\n\n<!-- frontal: generated by {update_docs.SCRIPT} -->\nNot run.\n"
                    f"<!-- end of frontal -->\n\nProse.\n")
    update_docs.main(tmp_path)
    text = page.read_text()
    assert "Not run." not in text and "#### The paper's acceptance\n\n| a |\n|---|\n| 1 |" in text and "; 3 runs." in text
    assert "| a |\n|---|\n| f |\n<!-- end of frontal -->" in text
    assert text.endswith("<!-- end of frontal -->\n\nProse.\n")
    for name in ("witness.json", "witness_frontal.json"):
        assert witness.stale(tmp_path / "recipes" / "biped" / name, tmp_path) == [], name
    page.write_text(text.replace("| 1 |", "| 2 |"))  # a table edited by hand no longer matches its witness
    assert len(witness.stale(tmp_path / "recipes" / "biped" / "witness.json", tmp_path)) == 1
    assert witness.stale(tmp_path / "recipes" / "biped" / "witness_frontal.json", tmp_path) == []
    frontal = json.loads((tmp_path / "recipes" / "biped" / "witness_frontal.json").read_text())["runs"]
    assert {r["recipe"]["robot"]["model"] for r in frontal} == {"frontal"}  # each section witnesses its own runs


def test_an_eigenvalue_no_walk_could_fit_is_said_so_not_printed_as_nan():
    from gaitctl.systems.biped.analysis import Eigenvalue, Spread
    from gaitctl.systems.biped.report import _fmt, _spread

    fitted = Eigenvalue("learned feedback", "flat", 0.31, 0.2, 0.4, 40, np.zeros(0))
    unfitted = Eigenvalue("learned feedback", "flat", float("nan"), float("nan"), float("nan"), 0, np.zeros(0))
    assert _fmt(fitted) == "0.31 [0.20, 0.40]" and _fmt(unfitted) == "- (no fit: 0 walks crossed)"
    spread = Spread("learned feedback", "flat", (unfitted, fitted, fitted), None, None, None)
    assert _spread(spread) == "0.31 (0.31 - 0.31, fitted at 2 of 3 seeds)"
    assert "nan" not in _spread(Spread("learned feedback", "flat", (unfitted,), None, None, None))
