"""When the tracker loses the robot: the rig is parked, then the operator retries, overrides,
skips or pauses; with nobody there the run pauses and resumes later without losing data."""

import io

import pytest

from gaitctl.core.recipe import load_recipe
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.operator import ConsoleOperator
from gaitctl.runs.runner import run

RECIPE = """
name: lost
seed: 2
robot: {kind: function, target: "helpers:LosesSight"}
space:
  dimensions:
    x: {low: 0, high: 1}
optimiser: {kind: random}
budget: {trials: 5}
"""


@pytest.fixture(autouse=True)
def marker(tmp_path, monkeypatch):
    path = tmp_path / "lost"
    monkeypatch.setenv("GAITCTL_TEST_LOST", str(path))
    return path


def records(run_dir, kind):
    return [r for r in read_log(run_dir / LOG_NAME).records if r["type"] == kind]


def run_with(write, tmp_path, answers=None, resume=False):
    operator = ConsoleOperator(io.StringIO(answers), io.StringIO()) if answers is not None else None
    return run(load_recipe(write(RECIPE)), tmp_path / "run", operator=operator, resume=resume)


def test_unattended_the_run_pauses_and_resumes_without_losing_data(write, tmp_path):
    result = run_with(write, tmp_path)
    assert result.status == "paused" and "lost the robot" in result.reason and "resume" in result.reason
    (event,) = [e for e in records(tmp_path / "run", "event") if e["event"] == "intervention"]
    assert event["action"] == "pause" and event["trial"] == 2
    paused = records(tmp_path / "run", "trial")[-1]
    assert paused["status"] == "failed" and paused["cause"] == "paused"
    result = run_with(write, tmp_path, resume=True)
    assert result.status == "completed"
    trials = [t for t in records(tmp_path / "run", "trial") if t["status"] == "completed"]
    assert [t["trial"] for t in trials] == [0, 1, 2, 3, 4]
    assert trials[2]["params"] == paused["params"]  # the paused trial was measured first, as it was


def test_retry_measures_the_repeat_again_once_repositioned(write, tmp_path):
    result = run_with(write, tmp_path, "r\n")
    assert result.status == "completed"
    trials = records(tmp_path / "run", "trial")
    assert [t["status"] for t in trials] == ["completed"] * 5  # no failed attempt: nothing was wrong with the gait
    (event,) = [e for e in records(tmp_path / "run", "event") if e["event"] == "intervention"]
    assert event["action"] == "retry" and event["reason"].startswith("the camera lost")


def test_override_records_the_operators_measurement(write, tmp_path):
    result = run_with(write, tmp_path, "what\no\nfar\no\n0.42\n")
    assert result.status == "completed"
    trial = records(tmp_path / "run", "trial")[2]
    assert trial["score"] == 0.42 and trial["repeats"][0]["observations"]["override"] is True
    (event,) = [e for e in records(tmp_path / "run", "event") if e["event"] == "intervention"]
    assert event["action"] == "override" and event["score"] == 0.42


@pytest.mark.parametrize("answers, status", [("s\n", "failed"), ("", None)])
def test_skip_counts_a_failed_attempt_and_a_closed_terminal_pauses(write, tmp_path, answers, status):
    result = run_with(write, tmp_path, answers)
    trials = records(tmp_path / "run", "trial")
    if status == "failed":
        assert result.status == "completed"
        assert trials[2]["status"] == "failed" and trials[2]["cause"] == "fault" and trials[3]["trial"] == 2
    else:
        assert result.status == "paused"


def test_the_rig_is_parked_before_the_operator_is_asked(write, tmp_path, marker):
    class Watching(ConsoleOperator):
        def decide(self, reason, context):
            seen.append(marker.read_text())
            return super().decide(reason, context)

    seen = []
    result = run(load_recipe(write(RECIPE)), tmp_path / "run", operator=Watching(io.StringIO("r\n"), io.StringIO()))
    assert result.status == "completed" and seen == ["lost\nparked\n"]
