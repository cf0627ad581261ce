"""Real processes: SIGKILL at random moments, Ctrl-C, SIGTERM, no terminal."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import ROOT
from helpers import kill_repeatedly

from gaitctl.core.recipe import load_recipe
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.runner import run

TESTS = Path(__file__).resolve().parent

RECIPE = """
name: killme
seed: 21
robot: {kind: function, target: "helpers:slow_bump", noise_std: 0.05}
tracker: {kind: sim, noise_std: 0.02}
space:
  dimensions:
    x: {low: 0, high: 1}
    y: {low: 0, high: 1, step: 0.05}
optimiser: {kind: random}
budget: {trials: 250}
measure: {max_retry: 1000}
"""


def env(**extra):
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(ROOT)]), **extra}


def gaitctl(*args):
    return [sys.executable, "-m", "gaitctl", *args]


def completed(run_dir):
    records = read_log(run_dir / LOG_NAME).records
    return [r for r in records if r["type"] == "trial" and r["status"] == "completed"]


def wait_for_trials(run_dir, n, timeout=20):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if (run_dir / LOG_NAME).exists() and len(completed(run_dir)) >= n:
            return
        time.sleep(0.01)
    raise AssertionError(f"fewer than {n} trials after {timeout} s")


@pytest.mark.parametrize("kills, trials", [(8, 400), pytest.param(20, 1000, marks=pytest.mark.slow)])
def test_sigkill_at_random_moments_loses_and_duplicates_nothing(tmp_path, write, kills, trials):
    recipe = write(RECIPE.replace("trials: 250", f"trials: {trials}"))
    run(load_recipe(recipe), tmp_path / "reference")
    want = [(r["trial"], r["params"], r["score"]) for r in completed(tmp_path / "reference")]
    run_dir = tmp_path / "killed"
    command = gaitctl("run", str(recipe), "--output", str(run_dir), "--resume", "--quiet")
    assert kill_repeatedly(command, env(), kills, run_dir, seed=2026) == kills, \
        f"the run finished before {kills} kills; make it longer"
    final = subprocess.run(gaitctl("run", str(recipe), "--output", str(run_dir), "--resume", "--quiet"),
                           env=env(), capture_output=True, text=True, timeout=60)
    assert final.returncode == 0, final.stderr
    contents = read_log(run_dir / LOG_NAME)
    assert contents.problem is None
    got = [(r["trial"], r["params"], r["score"]) for r in completed(run_dir)]
    assert len(got) == trials
    assert len({t for t, _, _ in got}) == trials
    assert got == want
    crashed = [r for r in contents.records if r["type"] == "trial" and r.get("cause") == "crash"]
    assert crashed, "no kill landed inside a trial"
    assert contents.records[-1]["type"] == "end" and contents.records[-1]["status"] == "completed"


def test_first_ctrl_c_finishes_the_trial_and_exits_130_then_resume_completes(tmp_path, write):
    recipe = write(RECIPE)
    run_dir = tmp_path / "run"
    process = subprocess.Popen(gaitctl("run", str(recipe), "--output", str(run_dir)), env=env(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_trials(run_dir, 5)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=30)
    assert process.returncode == 130, err
    assert "stopping after the current trial" in out
    assert err.splitlines()[-1] == f"resume with: gaitctl resume {run_dir}"
    records = read_log(run_dir / LOG_NAME).records
    assert records[-1]["type"] == "end" and records[-1]["status"] == "interrupted"
    trials = [r for r in records if r["type"] == "trial"]
    assert all(r["status"] == "completed" for r in trials)
    assert sum(r["type"] == "trial_start" for r in records) == len(trials)
    resumed = subprocess.run(gaitctl("resume", str(run_dir), "-q"), env=env(), capture_output=True, text=True,
                             timeout=60)
    assert resumed.returncode == 0, resumed.stderr
    assert len(completed(run_dir)) == 250


@pytest.mark.parametrize("how, code", [("sigterm", 143), ("double-ctrl-c", 130)])
def test_abort_records_the_trial_applies_safe_state_and_exits_nonzero(tmp_path, write, how, code):
    probe = tmp_path / "probe.txt"
    recipe = write(RECIPE.replace("helpers:slow_bump", "helpers:SafeStateProbe").replace(", noise_std: 0.05", ""))
    run_dir = tmp_path / "run"
    process = subprocess.Popen(gaitctl("run", str(recipe), "--output", str(run_dir)),
                               env=env(GAITCTL_TEST_PROBE=str(probe), GAITCTL_TEST_MODE="slow"),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_trials(run_dir, 2)
    time.sleep(0.02)  # inside a 50 ms trial
    if how == "sigterm":
        process.send_signal(signal.SIGTERM)
    else:
        process.send_signal(signal.SIGINT)
        time.sleep(0.005)
        process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=30)
    assert process.returncode == code
    assert f"resume with: gaitctl resume {run_dir}" in err
    records = read_log(run_dir / LOG_NAME).records
    assert records[-1]["type"] == "end" and records[-1]["status"] in ("aborted", "interrupted")
    starts = {(r["trial"], r["attempt"]) for r in records if r["type"] == "trial_start"}
    finished = {(r["trial"], r["attempt"]) for r in records if r["type"] == "trial"}
    assert starts == finished  # the interrupted trial, if any, is recorded; nothing is left open
    aborted = [r for r in records if r["type"] == "trial" and r.get("cause") == "aborted"]
    assert len(aborted) <= 1  # none when the signal fell between two trials
    calls = probe.read_text().split()
    assert calls[-2:] == ["safe_state", "close"]


def test_non_terminal_output_has_no_ansi_codes_and_manual_tracker_pauses(tmp_path, write):
    recipe = write(RECIPE.replace("budget: {trials: 250}", "budget: {trials: 5}"))
    result = subprocess.run(gaitctl("run", str(recipe), "--output", str(tmp_path / "plain")), env=env(),
                            capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=60)
    assert result.returncode == 0
    assert "\x1b[" not in result.stdout + result.stderr
    assert sum(line.startswith("trial ") for line in result.stdout.splitlines()) == 5
    manual = write(RECIPE.replace("tracker: {kind: sim, noise_std: 0.02}", "tracker: {kind: manual, unit: mm}"),
                   "manual.yaml")
    result = subprocess.run(gaitctl("run", str(manual), "--output", str(tmp_path / "manual")), env=env(),
                            capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=60)
    assert result.returncode == 1
    assert "standard input is not a terminal" in result.stderr and "gaitctl resume" in result.stderr
    end = read_log(tmp_path / "manual" / LOG_NAME).records[-1]
    assert end["type"] == "end" and end["status"] == "paused"
