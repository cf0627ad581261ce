"""A run log's recipe is the record of what ran: an option in it that did not apply to the run
(a soft arm reach run's `optimiser.rnn_hidden` beside `model: mlp`, at a value that is no longer
its default) is dropped when the log is read, and said once, so the run resumes, is complete
to a session or campaign, and its resume still refuses a changed option that does apply; a
recipe file giving the same option is refused at it. So with every such rule
(`Component.inapplicable`): `bayesian`'s options of the other mode, the soft arm robot's
options of another task, target or plant, and the `mocap` tracker's TCP admission options over
udp (which a recipe file is warned of, not refused)."""

import json
import shutil

import pytest
from conftest import ROOT
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.recipe import experiment_from, load_recipe, logged_dropped, recipe_hash
from gaitctl.core.yamlsource import Document
from gaitctl.runs.identity import is_complete, run_status
from gaitctl.runs.log import LOG_NAME, encode_record, read_log
from gaitctl.runs.state import read_state

REACH = ROOT / "recipes" / "soft_arm" / "reach.yaml"
SMALL = {"budget.trials": 3, "optimiser.epochs": 10, "optimiser.iterations": 4, "optimiser.particles": 6,
         "robot.babbling_cycles": 4}
SETS = [a for key, value in SMALL.items() for a in ("--set", f"{key}={value}")]


def _invoke(*args):
    return CliRunner().invoke(app, [*map(str, args)])


def _resumed_saying_once(run_dir, note: str) -> list[dict]:
    """`gaitctl resume` of `run_dir`, which completes and says `note` once; the log's records."""
    result = _invoke("resume", run_dir, "--quiet")
    assert result.exit_code == 0, result.output + result.stderr
    assert result.stderr.count(note) == 1, result.stderr
    records = read_log(run_dir / LOG_NAME).records
    assert records[-1]["type"] == "end" and records[-1]["status"] == "completed"
    return records


def _rewrite_header(run_dir, keep=None, **optimiser):
    """The run's header with these optimiser options and their hash, as an older version wrote
    it; with `keep`, its records up to the `keep`-th learnt one."""
    records = read_log(run_dir / LOG_NAME).records
    header = records[0]
    header["recipe"]["optimiser"].update(optimiser)
    header["recipe_hash"] = recipe_hash(header["recipe"], load_recipe(REACH, SMALL).identity())
    if keep is not None:
        records = records[:[i for i, r in enumerate(records) if r["type"] == "learnt"][keep - 1] + 1]
    (run_dir / LOG_NAME).write_bytes(b"".join(encode_record({k: v for k, v in r.items() if k != "crc"})
                                              for r in records))


@pytest.fixture(scope="module")
def stopped(tmp_path_factory):
    """A reach run stopped after its first trial whose header holds rnn_hidden: 64 (a value
    other than today's default) beside model: mlp."""
    run_dir = tmp_path_factory.mktemp("logged") / "run"
    result = _invoke("run", REACH, "--output", run_dir, "--quiet", *SETS)
    assert result.exit_code == 0, result.output + result.stderr
    _rewrite_header(run_dir, keep=1, rnn_hidden=64)
    return run_dir


@pytest.fixture
def logged(stopped, tmp_path):
    shutil.copytree(stopped, tmp_path / "run")
    return tmp_path / "run"


NOTE = "optimiser.rnn_hidden (64) did not apply to model: mlp; dropped"


def test_resume_drops_the_option_that_did_not_apply_says_so_once_and_completes(logged):
    records = _resumed_saying_once(logged, f"{logged}: {NOTE}")
    assert len([r for r in records if r["type"] == "learnt"]) == 3
    assert not [r for r in records if r.get("event") == "force"]  # the run is the one it began as


def test_run_resume_with_the_recipe_file_needs_no_force_and_the_run_is_then_complete(logged):
    result = _invoke("run", REACH, "--output", logged, "--resume", "--quiet", *SETS)
    assert result.exit_code == 0, result.output + result.stderr
    assert NOTE in result.stderr, result.stderr
    experiment = load_recipe(REACH, SMALL)
    assert is_complete(read_state(logged).state, experiment) and run_status(logged, experiment) == "complete"


def test_an_unfinished_run_is_unfinished_to_a_session_or_campaign_not_changed(logged):
    assert run_status(logged, load_recipe(REACH, SMALL)) == "unfinished"
    assert run_status(logged, load_recipe(REACH, {**SMALL, "optimiser.l2": 0.5})) == "changed"


def test_a_changed_option_that_applies_still_needs_force_and_the_dropped_one_is_not_listed(logged):
    result = _invoke("run", REACH, "--output", logged, "--resume", "--quiet", *SETS, "--set", "optimiser.l2=0.5")
    assert result.exit_code == 2, result.output + result.stderr
    assert "recipe optimiser.l2: 1.0 -> 0.5" in result.stderr and "rnn_hidden: 64" not in result.stderr, result.stderr
    result = _invoke("run", REACH, "--output", logged, "--resume", "--force", "--quiet", *SETS,
                     "--set", "optimiser.l2=0.5")
    assert result.exit_code == 0, result.output + result.stderr
    forced = [r for r in read_log(logged / LOG_NAME).records if r.get("event") == "force"]
    assert len(forced) == 1 and "optimiser.l2" in forced[0]["reason"] and "rnn_hidden" not in forced[0]["reason"]


def test_a_recipe_file_giving_the_option_is_refused_at_its_file_line_and_field(tmp_path):
    text = REACH.read_text().replace("support_weight: 1.0}", "support_weight: 1.0, rnn_hidden: 64}")
    path = tmp_path / "reach.yaml"
    path.write_text(text)
    line = next(i for i, row in enumerate(text.splitlines(), 1) if "rnn_hidden: 64" in row)
    result = _invoke("run", path, "--output", tmp_path / "run", "--quiet", *SETS)
    assert result.exit_code == 2, result.output + result.stderr
    assert f"{path}:{line}" in result.stderr and "optimiser.rnn_hidden: applies to model: rnn, not mlp" in \
        result.stderr, result.stderr
    assert not (tmp_path / "run").exists()


def test_report_compare_labels_a_run_by_the_options_that_applied_to_it(stopped, tmp_path):
    from gaitctl.report.comparison import members_of_runs

    runs = {name: shutil.copytree(stopped, tmp_path / name) for name in ("idle_64", "idle_16", "l2")}
    _rewrite_header(runs["idle_16"], rnn_hidden=16)
    _rewrite_header(runs["l2"], l2=0.5)
    labels = [m.optimiser for m in members_of_runs([runs["idle_64"], runs["idle_16"]])]
    assert labels == ["cpg_bootstrap", "cpg_bootstrap"], labels
    labels = [m.optimiser for m in members_of_runs([runs["idle_64"], runs["l2"]])]
    assert labels == ["cpg_bootstrap(l2=1.0)", "cpg_bootstrap(l2=0.5)"], labels


# -- the other components' rules ----------------------------------------------------------------
BAYESIAN = """\
name: bo
seed: 2
robot: {{kind: function, target: "helpers:bump"}}
space: {{dimensions: {{x: {{low: 0, high: 1, step: 0.25}}, y: {{low: 0, high: 1, step: 0.25}}}}}}
optimiser:
  kind: bayesian
  mode: {mode}
  initial_repeats: 1{idle}
budget: {{trials: 3}}
"""
#: mode, an option of the other mode at a value other than its default, and its refusal
OTHER_MODE = [("paper", "kernel", "rbf", "`kernel` belongs to the fitted mode; mode: paper keeps the paper's model"),
              ("fitted", "body_length", 5.0, "`body_length` belongs to mode: paper; in fitted mode the "
                                             "hyperparameters are fitted")]


def _stopped_after_one_trial(run_dir, recipe, part, option, value, overrides=None, through="trial"):
    """The run's log cut after its first trial (its first `through` record), its header holding
    `part.option: value`, as an older version wrote it."""
    records = read_log(run_dir / LOG_NAME).records
    header = records[0]
    header["recipe"][part][option] = value
    header["recipe_hash"] = recipe_hash(header["recipe"], load_recipe(recipe, overrides).identity())
    records = records[:[i for i, r in enumerate(records) if r["type"] == through][0] + 1]
    (run_dir / LOG_NAME).write_bytes(b"".join(encode_record({k: v for k, v in r.items() if k != "crc"})
                                              for r in records))


@pytest.mark.parametrize("mode, option, value, refusal", OTHER_MODE)
def test_bayesian_resumes_a_run_logged_with_an_option_of_the_other_mode(tmp_path, mode, option, value, refusal):
    recipe = tmp_path / "bo.yaml"
    recipe.write_text(BAYESIAN.format(mode=mode, idle=""))
    run_dir = tmp_path / "run"
    result = _invoke("run", recipe, "--output", run_dir, "--quiet")
    assert result.exit_code == 0, result.output + result.stderr
    _stopped_after_one_trial(run_dir, recipe, "optimiser", option, value)
    records = _resumed_saying_once(
        run_dir, f"{run_dir}: optimiser.{option} ({json.dumps(value)}) did not apply to mode: {mode}; dropped")
    assert len([r for r in records if r["type"] == "trial"]) == 3
    assert run_status(run_dir, load_recipe(recipe)) == "complete"


@pytest.mark.parametrize("mode, option, value, refusal", OTHER_MODE)
def test_bayesian_refuses_a_recipe_file_giving_an_option_of_the_other_mode(tmp_path, mode, option, value, refusal):
    recipe = tmp_path / "bo.yaml"
    recipe.write_text(BAYESIAN.format(mode=mode, idle=f"\n  {option}: {value}"))
    result = _invoke("run", recipe, "--output", tmp_path / "run", "--quiet")
    assert result.exit_code == 2, result.output + result.stderr
    assert f"{recipe}:9:" in result.stderr and f"optimiser.{option}: {refusal}" in result.stderr, result.stderr
    assert not (tmp_path / "run").exists()


TRAJECTORY = ROOT / "recipes" / "soft_arm" / "trajectory.yaml"


def test_the_soft_arm_resumes_a_run_logged_with_an_option_of_another_task(tmp_path):
    run_dir = tmp_path / "run"
    result = _invoke("run", TRAJECTORY, "--output", run_dir, "--quiet", *SETS)
    assert result.exit_code == 0, result.output + result.stderr
    _stopped_after_one_trial(run_dir, TRAJECTORY, "robot", "beyond_mm", 30.0, SMALL, through="learnt")
    _resumed_saying_once(run_dir, f"{run_dir}: robot.beyond_mm (30.0) did not apply to task: double_loop; dropped")
    assert run_status(run_dir, load_recipe(TRAJECTORY, SMALL)) == "complete"


def test_the_soft_arm_still_refuses_a_recipe_file_giving_an_option_of_another_task(tmp_path):
    text = TRAJECTORY.read_text().replace("task: double_loop", "task: double_loop, beyond_mm: 30")
    path = tmp_path / "trajectory.yaml"
    path.write_text(text)
    line = next(i for i, row in enumerate(text.splitlines(), 1) if "beyond_mm: 30" in row)
    result = _invoke("validate", path)
    assert result.exit_code == 2, result.output + result.stderr
    assert f"{path}:{line}:" in result.stderr and \
        "robot.beyond_mm: beyond_mm is the reach task's; task double_loop has none; found 30.0" in result.stderr, \
        result.stderr


MOCAP = """\
name: mocap
robot: {kind: function, target: "helpers:bump"}
tracker: {kind: mocap, marker: tip, port: 5000, token_file: token, handshake_s: 3}
space: {dimensions: {x: {low: 0, high: 1}}}
optimiser: {kind: random}
budget: {trials: 1}
"""
MOCAP_WARNING = "tracker.handshake_s: handshake_s applies to transport tcp only; over udp only allow filters"


def test_the_mocap_tracker_reads_a_log_with_a_tcp_option_over_udp_dropping_it_and_saying_so(tmp_path):
    """A run on a rig with motion capture is not resumed here; the log is read as resume reads it."""
    recipe = tmp_path / "mocap.yaml"
    recipe.write_text(MOCAP)
    recipe_of_log = load_recipe(recipe).resolved()  # what the header of a run of it holds
    assert recipe_of_log["tracker"]["handshake_s"] == 3
    log = str(tmp_path / "run" / LOG_NAME)
    assert [d.note("results/x") for d in logged_dropped(recipe_of_log)] == [
        "results/x: tracker.handshake_s (3.0) did not apply to transport: udp; dropped"]
    experiment = experiment_from(Document(log, recipe_of_log), logged=True)
    assert experiment.warnings == () and "handshake_s" not in experiment.tracker.config.model_fields_set
    without = tmp_path / "without.yaml"
    without.write_text(MOCAP.replace(", handshake_s: 3", ""))
    assert experiment.resolved() == load_recipe(without).resolved()  # the run as a recipe without it


def test_the_mocap_tracker_still_warns_of_a_recipe_file_giving_a_tcp_option_over_udp(tmp_path):
    recipe = tmp_path / "mocap.yaml"
    recipe.write_text(MOCAP)
    result = _invoke("validate", recipe)
    assert result.exit_code == 0, result.output + result.stderr
    assert result.stderr.count("warning:") == 1 and f"{recipe}:3:" in result.stderr and MOCAP_WARNING in \
        result.stderr, result.stderr
