"""The bootstrapping optimiser on the simulated soft arm, through the runner: models kept as
artifacts, the predicted error beside the measured one, reuse of an ensemble, and SIGKILL
during training and during a recording."""

import dataclasses
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import ROOT

from gaitctl.core.errors import InputError
from gaitctl.core.recipe import load_recipe
from gaitctl.runs.log import LOG_NAME, load_artifact, read_log
from gaitctl.runs.runner import run
from gaitctl.runs.sources import read_run
from gaitctl.systems.soft_arm import forward_model, tasks
from gaitctl.systems.soft_arm import report as soft_arm_report
from gaitctl.systems.soft_arm import results as soft_arm_results
from gaitctl.systems.soft_arm.cpg_bootstrap import CPGBootstrap
from gaitctl.testing import RobotContract

TRAJECTORY = ROOT / "recipes" / "soft_arm" / "trajectory.yaml"


def small_recipe(write, *, trials=3, epochs=20, babbling=10, extra_robot="", optimiser="", name="recipe.yaml"):
    """The trajectory recipe at test size: fewer cycles, epochs, particles and swarm steps."""
    text = TRAJECTORY.read_text()
    text = text.replace("babbling_cycles: 80", f"babbling_cycles: {babbling}")
    if extra_robot:
        text = text.replace("task: double_loop", extra_robot)
    if "strategy" in optimiser:
        text = text.replace("strategy: select-last-three, ", "")
    text = text.replace("epochs: 1000", f"epochs: {epochs}").replace("particles: 50", "particles: 8")
    text = text.replace("iterations: 500", "iterations: 5" + optimiser).replace("trials: 10", f"trials: {trials}")
    return write(text, name)


class TestSoftArmContract(RobotContract):
    kind = "soft_arm"
    options = {"babbling_cycles": 4}
    space_spec = {"dimensions": {n: {"low": 0, "high": 90, "unit": "kPa"} for n in tasks.dimension_names()}}


def records(run_dir, kind):
    return [r for r in read_log(run_dir / LOG_NAME).records if r["type"] == kind]


def test_each_iteration_logs_its_model_and_the_predicted_error_beside_the_measured(tmp_path, write):
    result = run(load_recipe(small_recipe(write)), tmp_path / "run")
    assert result.status == "completed"
    trials, learnt = records(tmp_path / "run", "trial"), records(tmp_path / "run", "learnt")
    assert [r["trial"] for r in learnt] == [0, 1, 2]
    assert all(v == 0.0 for v in trials[0]["params"].values())  # iteration 1 starts from beta = 0
    assert any(v > 0 for v in trials[1]["params"].values())
    assert learnt[0]["predicted_error"] is None and learnt[1]["predicted_error"] > 0
    assert learnt[2]["selected"] == ["trial 0", "trial 1"]
    for trial, note in zip(trials, learnt):
        assert note["measured_error"] == pytest.approx(-trial["score"])
        names = {a["name"] for a in trial["repeats"][0]["artifacts"]}
        assert names == {"gaits", "commands", "tips"}
        assert any(a.get("encoding") == "gzip" for a in trial["repeats"][0]["artifacts"])  # recordings compressed
    model = forward_model.PhaseModels.from_arrays({a["name"]: load_artifact(tmp_path / "run", a)
                                                   for a in learnt[1]["artifacts"]})
    gait = tasks.gait_from_params(trials[1]["params"])
    assert model.predict_gaits(gait[None]).shape == (1, 8, 4)
    # the report: errors per iteration as logged, the model x dataset matrix, the figures
    paper = soft_arm_report.extract([read_run(tmp_path / "run")])
    (arm_run,) = paper.runs
    assert [i.measured for i in arm_run.iterations] == [-t["score"] for t in trials]
    error, difference = arm_run.matrix()
    assert error.shape == (3, 3) and np.all(np.diag(difference) == 0) and np.all(error > 0)
    assert np.isfinite(arm_run.correlation())
    improved = int(trials[-1]["score"] > trials[0]["score"])
    assert f"| {improved} of 1 |" in soft_arm_report.markdown(paper)
    reused = dataclasses.replace(arm_run, strategy="select-competent-three")  # a task's reuse is a group of its own
    made = soft_arm_report.figures(soft_arm_results.SoftArmReport([arm_run, reused]), tmp_path / "figures")
    assert sorted(p.name for p in made) == sorted(f"soft_arm_fig{n}_double_loop_{strategy}.png" for n in (2, 3, 4, 6)
                                                  for strategy in ("select-last-three", "select-competent-three"))
    assert len(list((tmp_path / "figures").iterdir())) == 8  # none overwrites another
    response = soft_arm_results.predicted_response(arm_run.iterations[0].model, arm_run.iterations[0].gait,
                                                  np.random.default_rng(0), repeats=2)
    assert response.shape == (8,) and np.all(response >= 0)


def test_reuse_reads_the_ensemble_and_selects_the_competent_models(tmp_path, write):
    source = small_recipe(write, trials=3, name="source.yaml")
    run(load_recipe(source), tmp_path / "source")
    reuse = small_recipe(write, trials=2, extra_robot="task: reach, reach_point_mm: [60, -40]",
                         optimiser=f", strategy: select-competent-three, selected: 2, "
                                   f"ensemble: {{run: {tmp_path / 'source'}, recipe: {source}}}", name="reuse.yaml")
    result = run(load_recipe(reuse), tmp_path / "reuse")
    assert result.status == "completed"
    header = records(tmp_path / "reuse", "header")[0]
    assert header["optimiser"]["ensemble"]["models"] == 3
    second = records(tmp_path / "reuse", "learnt")[1]
    assert len(second["selected"]) == 2 and all("source" in s or s == "trial 0" for s in second["selected"])
    assert second["measured_error"] == pytest.approx(-records(tmp_path / "reuse", "trial")[1]["score"])


def test_reuse_refuses_models_trained_on_the_embedding_values(tmp_path, write, monkeypatch):
    source = small_recipe(write, trials=1, name="source.yaml")
    described = CPGBootstrap.describe
    monkeypatch.setattr(CPGBootstrap, "describe", lambda self: {k: v for k, v in described(self).items() if k != "inputs"})
    run(load_recipe(source), tmp_path / "source")  # a run as logged before the inputs were the commands
    monkeypatch.undo()
    reuse = small_recipe(write, trials=1, optimiser=f", ensemble: {{run: {tmp_path / 'source'}}}", name="reuse.yaml")
    with pytest.raises(InputError, match="trained on the gait embedding's values"):
        run(load_recipe(reuse), tmp_path / "reuse")
    assert not (tmp_path / "reuse").exists()


def test_a_resume_that_learns_a_trials_model_again_says_it_is_resuming_first(tmp_path, write):
    from typer.testing import CliRunner

    from gaitctl.apps.cli import app

    recipe = small_recipe(write, trials=2, babbling=4)
    run(load_recipe(recipe), tmp_path / "run")
    log = tmp_path / "run" / LOG_NAME
    lines = log.read_text().splitlines(keepends=True)
    last_learnt = max(i for i, line in enumerate(lines) if '"type":"learnt"' in line)
    log.write_text("".join(lines[:last_learnt]))  # as a kill while trial 1's model was trained leaves it
    result = CliRunner().invoke(app, ["resume", str(tmp_path / "run")])
    assert result.exit_code == 0, result.output + result.stderr
    shown = [line.split(":")[0] for line in result.stdout.splitlines() if line.startswith(("resuming", "trial 1 learnt"))]
    assert len(shown) == 2 and shown[0].startswith("resuming ") and shown[1] == "trial 1 learnt", result.stdout


def _env():
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def _wait(run_dir, ready, process, timeout=120):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if (run_dir / LOG_NAME).exists() and ready(read_log(run_dir / LOG_NAME).records):
            return
        if process.poll() is not None:
            raise AssertionError("the run ended before the moment to kill it")
        time.sleep(0.005)
    raise AssertionError("the run never reached the moment to kill it")


def _kill_when(recipe, run_dir, ready):
    process = subprocess.Popen([sys.executable, "-m", "gaitctl", "run", str(recipe), "--output", str(run_dir),
                                "--resume", "--quiet"], env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        _wait(run_dir, ready, process)
        process.send_signal(signal.SIGKILL)
    finally:
        process.wait(timeout=60)
    return read_log(run_dir / LOG_NAME).records


def test_sigkill_while_training_and_while_recording_resumes_with_the_same_ensemble_and_gaits(tmp_path, write):
    recipe = small_recipe(write, trials=2, epochs=60, babbling=40)
    run(load_recipe(recipe), tmp_path / "reference")
    killed = tmp_path / "killed"

    def training(rs):  # trial 0 is recorded and its model is being trained
        return any(r["type"] == "trial" and r["trial"] == 0 for r in rs)

    def recording(rs):  # trial 1 has started: the arm is playing and recording
        return any(r["type"] == "trial_start" and r["trial"] == 1 for r in rs)

    at_kill = _kill_when(recipe, killed, training)
    assert not any(r["type"] == "learnt" for r in at_kill), "the kill came after training ended"
    at_kill = _kill_when(recipe, killed, recording)
    assert not any(r["type"] == "trial" and r["trial"] == 1 for r in at_kill), "the kill came after the recording"
    finish = subprocess.run([sys.executable, "-m", "gaitctl", "run", str(recipe), "--output", str(killed),
                             "--resume", "--quiet"], env=_env(), capture_output=True, text=True, timeout=300)
    assert finish.returncode == 0, finish.stderr

    def outcome(run_dir):
        done = [r for r in records(run_dir, "trial") if r["status"] == "completed"]
        models = [[a["sha256"] for a in r["artifacts"]] for r in records(run_dir, "learnt")]
        return [(r["trial"], r["params"], r["score"]) for r in done], models

    assert outcome(killed) == outcome(tmp_path / "reference")
    crashed = [r for r in records(killed, "trial") if r.get("cause") == "crash"]
    assert [r["trial"] for r in crashed] == [1]
