"""A run's identity includes the simulator it ran on: a run whose simulator changed is
"changed" in every plan, its resume is refused naming the simulator, and --force continues it."""

import datetime as dt
import json
import sys
import textwrap
from pathlib import Path

import pytest
from conftest import BASIC, ROOT
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.apps.session.execute import run_session
from gaitctl.apps.session.model import load_session
from gaitctl.apps.session.plan import describe
from gaitctl.core import registry
from gaitctl.core import robot as base
from gaitctl.core.recipe import load_recipe
from gaitctl.core import sourcehash
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.runner import run
from gaitctl.runs.identity import run_status

MILLIROBOT = f"""
name: milli
seed: 1
robot: {{kind: millirobot, replica: 1, steps: 2, profile: {ROOT / "hardware_profiles" / "millirobot_sim.yaml"}}}
space:
  dimensions:
    B_max: {{low: 5, high: 12, step: 1, unit: mT}}
    f: {{low: 1, high: 20, step: 1, unit: Hz}}
    alpha1: {{low: 10, high: 50, step: 1, unit: deg}}
    alpha2: {{low: 40, high: 80, step: 1, unit: deg}}
  constraints: ["alpha2 - alpha1 >= 3"]
optimiser: {{kind: random}}
budget: {{trials: 3}}
"""
OTHER_SIMULATOR = "0" * 64


def invoke(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def records(run_dir, kind=None):
    found = read_log(Path(run_dir) / LOG_NAME).records
    return [r for r in found if kind is None or r["type"] == kind]


def cut_after_first_trial(run_dir):
    """The run as a kill after its first trial leaves it."""
    log = Path(run_dir) / LOG_NAME
    lines = log.read_bytes().splitlines(keepends=True)
    first = next(i for i, line in enumerate(lines) if json.loads(line)["type"] == "trial")
    log.write_bytes(b"".join(lines[:first + 1]))


def change_the_simulator(monkeypatch):
    monkeypatch.setattr(base, "simulator_sha256", lambda package, paths: OTHER_SIMULATOR)


def test_the_source_hash_names_each_file_by_its_place_and_not_by_where_it_is_installed(tmp_path):
    for folder in ("a", "b"):
        (tmp_path / folder / "pkg").mkdir(parents=True)
        (tmp_path / folder / "pkg" / "model.py").write_text("x = 1\n")
        (tmp_path / folder / "pkg" / "calibration.json").write_text("{}\n")

    def sha(folder, names=("model.py", "calibration.json")):
        return sourcehash.source_sha256([tmp_path / folder / "pkg" / n for n in names], tmp_path / folder)

    assert sha("a") == sha("b") == sha("a", ("calibration.json", "model.py"))
    (tmp_path / "a" / "pkg" / "model.py").rename(tmp_path / "a" / "pkg" / "walker.py")
    assert sha("a", ("walker.py", "calibration.json")) != sha("b")  # the same bytes under another name
    (tmp_path / "b" / "pkg" / "calibration.json").write_text("{\"friction\": 0.8}\n")
    assert sha("b") != sourcehash.source_sha256([tmp_path / "b" / "pkg" / "model.py"], tmp_path / "b")
    assert sha("b") != sha("a", ("walker.py", "calibration.json"))


def test_a_comment_or_docstring_edited_leaves_the_source_hash_and_a_code_edit_changes_it(tmp_path):
    (tmp_path / "pkg").mkdir()
    model = tmp_path / "pkg" / "model.py"

    def sha(text):
        model.write_text(text)
        return sourcehash.source_sha256([model], tmp_path)

    code = '"""The model."""\n\nGAIN = 2.0  # fitted\n\n\ndef step(x):\n    """One step."""\n    return GAIN * x\n'
    reference = sha(code)
    assert sha(code.replace("# fitted", "# fitted to Table I").replace("One step.", "One step\n    of the model.")) \
        == reference
    assert sha(code.replace("\n\n\ndef", "\n\n\n\n# a note\ndef")) == reference  # blank lines and comments added
    assert sha(code.replace("GAIN = 2.0", "GAIN = 2.5")) != reference
    assert sha(code.replace('return GAIN * x', 'return "GAIN" and GAIN * x')) != reference  # a string in code counts
    calibration = tmp_path / "pkg" / "calibration.json"  # data files are hashed as bytes
    calibration.write_text('{"gain": 2.0}')
    first = sourcehash.source_sha256([calibration], tmp_path)
    calibration.write_text('{"gain": 2.0} ')
    assert sourcehash.source_sha256([calibration], tmp_path) != first


@pytest.mark.parametrize("kind, reads", [("quadratot", ["systems/quadratot/simulator.py",
                                                       "systems/quadratot/calibration.json"]),
                                         ("millirobot", ["systems/millirobot/model.py",
                                                         "systems/millirobot/calibration.json"]),
                                         ("biped", ["systems/biped/walker.py"]),
                                         ("soft_arm", ["systems/soft_arm/arm.py", "rigs/trackers/targets.py"])])
def test_every_simulated_robot_is_identified_by_its_simulators_code_and_data(kind, reads, monkeypatch):
    monkeypatch.chdir(ROOT)  # where the default hardware profiles are
    cls = registry.resolve("robots", kind)
    named = {f.relative_to(ROOT / "gaitctl").as_posix() for f in base.simulator_files("gaitctl", cls.simulator)}
    module = Path(sys.modules[cls.__module__].__file__).relative_to(ROOT / "gaitctl").as_posix()
    assert {*reads, module} <= named
    identity = cls.identity(cls.Config())
    assert identity["simulator_sha256"] == base.simulator_sha256("gaitctl", cls.simulator)
    change_the_simulator(monkeypatch)
    assert cls.identity(cls.Config())["simulator_sha256"] == OTHER_SIMULATOR


def test_a_robot_on_a_real_rig_has_no_simulator_identity(monkeypatch):
    monkeypatch.chdir(ROOT)
    millirobot = registry.resolve("robots", "millirobot")
    assert millirobot.identity(millirobot.Config(profile="hardware_profiles/millirobot_rig.yaml")) == {}
    assert set(millirobot.identity(millirobot.Config())) == {"simulator_sha256", "profile_sha256"}


def test_a_changed_simulator_refuses_the_resume_naming_it_and_force_continues(write, tmp_path, monkeypatch):
    recipe, run_dir = write(MILLIROBOT), tmp_path / "run"
    run(load_recipe(recipe), run_dir)
    cut_after_first_trial(run_dir)
    assert run_status(run_dir, load_recipe(recipe)) == "unfinished"
    began = records(run_dir)[0]["components"]["robot"]["simulator_sha256"]

    change_the_simulator(monkeypatch)
    assert run_status(run_dir, load_recipe(recipe)) == "changed"
    before = (run_dir / LOG_NAME).read_bytes()
    refused = invoke("run", recipe, "--output", run_dir, "--resume")
    assert refused.exit_code == 2 and "Traceback" not in refused.output
    assert (f"the simulator's code changed since the run began (millirobot {began[:12]} then, "
            f"{OTHER_SIMULATOR[:12]} now)") in refused.stderr
    assert "--force" in refused.stderr and (run_dir / LOG_NAME).read_bytes() == before  # nothing written

    forced = invoke("run", recipe, "--output", run_dir, "--resume", "--force")
    assert forced.exit_code == 0, forced.output
    force = [r for r in records(run_dir, "event") if r["event"] == "force"]
    assert len(force) == 1 and "the simulator's code changed" in force[0]["reason"]
    assert force[0]["components"]["robot"]["simulator_sha256"] == OTHER_SIMULATOR
    assert len([r for r in records(run_dir, "trial") if r["status"] == "completed"]) == 3
    assert run_status(run_dir, load_recipe(recipe)) == "complete"  # the forced simulator is the run's own now


CAMPAIGN = """
name: sims
root: camp
problems:
  - recipe: milli.yaml
optimisers:
  - {kind: random}
seeds: [1]
evaluations: 2
"""


def test_a_campaign_lists_a_run_of_a_changed_simulator_as_changed_and_runs_it_only_with_force(
        write, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write(MILLIROBOT, "milli.yaml")
    campaign = write(CAMPAIGN, "sims.yaml")
    assert invoke("campaign", "run", campaign).exit_code == 0
    run_dir = "camp/milli/random/seed-1"
    assert invoke("campaign", "run", campaign, "--dry-run").stdout.startswith(f"complete   {run_dir}")

    change_the_simulator(monkeypatch)
    listed = invoke("campaign", "run", campaign, "--dry-run").stdout
    assert listed.startswith(f"changed    {run_dir}  (random, 2 trials): the simulator's code changed since the "
                             "run began (millirobot ")
    assert "refused without --force" in listed
    assert "--force continues it" in invoke("campaign", "run", campaign, "--dry-run", "--force").stdout

    refused = invoke("campaign", "run", campaign)
    assert refused.exit_code == 1 and "1 changed since they began: refused without --force" in refused.stdout
    assert "the simulator's code changed" in refused.stdout  # the run's own refusal, as its outcome
    forced = invoke("campaign", "run", campaign, "--force")
    assert forced.exit_code == 0, forced.stdout
    assert [r["event"] for r in records(run_dir, "event") if r["event"] == "force"] == ["force"]
    assert invoke("campaign", "run", campaign, "--dry-run").stdout.startswith(f"complete   {run_dir}")


SESSION_RECIPE = BASIC.replace("trials: 12", "trials: 4") + 'output: "runs/a"\n'


def test_a_session_plan_says_what_changed_and_the_session_resumes_it_only_with_force(write, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write("rig: bench\nkind: sim\nsimulated: true\n", "bench.yaml")
    recipe = write(SESSION_RECIPE, "a.yaml")
    path = write("name: night\nrig: bench.yaml\nresults: summaries\nqueue:\n  - {recipe: a.yaml}\n", "night.yaml")
    run(load_recipe(recipe), Path("runs/a"))
    cut_after_first_trial("runs/a")
    write(SESSION_RECIPE.replace("trials: 4", "trials: 5"), "a.yaml")

    plan = describe(load_session(path), dt.datetime.now())
    assert "1. a.yaml (seed 4) -> runs/a: changed since it began (recipe budget.trials: 4 -> 5): " \
           "refused without --force" in plan
    forced_plan = describe(load_session(path), dt.datetime.now(), force=True)
    assert "1. a.yaml (seed 4) -> runs/a: resume at 1/5 trials under --force, changed since it began " \
           "(recipe budget.trials: 4 -> 5), " in "\n".join(forced_plan)

    refused = run_session(load_session(path), quiet=True).outcomes[0]
    assert refused["outcome"] == "failed" and len(refused["errors"]) == 1  # not retried: it would be refused again
    assert "budget.trials: 4 -> 5" in refused["reason"] and "--force" in refused["reason"]
    forced = run_session(load_session(path), quiet=True, force=True).outcomes[0]
    assert forced["outcome"] == "completed" and forced["trials"] == 5
