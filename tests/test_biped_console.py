"""What a biped run says on the console: each step's crossing velocity or outcome and its
clearance on the trial's line, and each reset after the step it follows (or before the first),
with units; other robots' events keep the order they are logged in."""

import io
import re

import pytest
from conftest import BASIC
from test_biped_runs import RECIPE

from gaitctl.core.recipe import load_recipe
from gaitctl.core.robot import Robot
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.progress import PlainObserver, describe
from gaitctl.runs.runner import Progress, run
from gaitctl.systems.biped.robot import Biped

BIPED = RECIPE % (", sigma: 0.02, eta_w: 1.0", 12)  # from 0.5 rad/s; resets after 10 s of walking


def console(recipe, run_dir):
    stream = io.StringIO()
    run(load_recipe(recipe), run_dir, observer=PlainObserver(stream))
    return stream.getvalue().splitlines(), read_log(run_dir / LOG_NAME).records


def trial_line(lines, trial):
    return next(i for i, line in enumerate(lines) if line.startswith(f"trial {trial} ["))


def test_a_steps_line_says_how_fast_it_crossed_and_its_clearance(tmp_path, write):
    lines, records = console(write(BIPED), tmp_path / "run")
    for record in (r for r in records if r["type"] == "trial"):
        seen = record["repeats"][0]["observations"]
        assert seen["outcome"] == "crossed"
        assert (f" | crossed at {seen['true_roll_velocity']:.2f} rad/s, clearance {seen['clearance_mm']:.1f} mm | "
                in lines[trial_line(lines, record["trial"])])


def test_each_reset_is_shown_after_the_step_it_follows_and_the_log_keeps_its_order(tmp_path, write):
    lines, records = console(write(BIPED), tmp_path / "run")
    start, *after = [r for r in records if r["type"] == "event" and r["event"] == "reset"]
    assert (start["trial"], start["when"]) == (0, "before") and after and {r["when"] for r in after} == {"after"}
    assert lines.index("event reset before trial 0: reason=start, roll_velocity=0.5 rad/s") == trial_line(lines, 0) - 1
    logged = {r["trial"]: r["seq"] for r in records if r["type"] == "trial"}
    for reset in after:
        step = trial_line(lines, reset["trial"])
        assert lines[step + 1] == (f"event reset after trial {reset['trial']}: reason={reset['reason']}, "
                                   f"roll_velocity={reset['roll_velocity']:.4g} rad/s")
        assert reset["trial"] == 11 or trial_line(lines, reset["trial"] + 1) == step + 2
    assert not re.search(r"\d\.\d{6}", "\n".join(line for line in lines if line.startswith("event")))
    assert all(r["seq"] < logged[r["trial"]] for r in (start, *after))  # raised during the step: logged before it
    assert {r["attempt"] for r in (start, *after)} == {1}  # the attempt each belongs to, said on the console only
    retried = {**after[0], "attempt": 2}                    # when it is not the first
    assert describe(retried, Progress(1, 1, None, 0.0), None, robot=Biped).startswith(
        f"event reset after trial {retried['trial']} (attempt 2): reason=")


@pytest.mark.parametrize("observations, said", [
    ({"outcome": "halted", "true_roll_velocity": 0.0, "clearance_mm": 0.42}, "halted, clearance 0.4 mm"),
    ({"outcome": "fell", "true_roll_velocity": 0.0, "clearance_mm": 3.0}, "fell, clearance 3.0 mm"),
    ({"outcome": "crossed", "true_roll_velocity": 0.98765, "clearance_mm": 3.14}, "crossed at 0.99 rad/s, clearance 3.1 mm"),
    ({"score": 1.0}, ""),  # a tracker that passes none of the robot's observations on
])
def test_a_step_that_did_not_cross_says_how_it_ended(observations, said):
    assert Biped.summary(observations) == said
    record = {"type": "trial", "trial": 3, "status": "completed", "score": -0.5, "params": {"gain": 0.5},
              "repeats": [{"observations": observations}]}
    line = describe(record, Progress(4, 10, None, 1.0), None, robot=Biped)
    assert line == "trial 3 [4/10] completed: score -0.5 | " + (f"{said} | " if said else "") + "gain=0.5"
    assert describe(record, Progress(4, 10, None, 1.0), None, robot=Robot).endswith("score -0.5 | gain=0.5")


def test_other_robots_events_and_faults_come_before_their_trial_line_as_logged(tmp_path, write):
    walker = write(BASIC.replace("helpers:bump", "helpers:Walker").replace(
        "x: {low: 0, high: 1, unit: mm}\n    y: {low: 0, high: 1, step: 0.1}", "gain: {low: 0, high: 1}")
        .replace('constraints: ["x + y >= 0.3"]', "constraints: []"), "walker.yaml")
    lines, _ = console(walker, tmp_path / "walker")
    reset = next(i for i, line in enumerate(lines) if line.startswith("event reset"))
    assert re.fullmatch(r"event reset in trial (\d+): reason=(halted|every 10 steps)", lines[reset])
    assert lines[reset + 1].startswith(f"trial {lines[reset].split()[4][:-1]} [")
    faulty = write(BASIC.replace("helpers:bump", "helpers:faulty_on_high_x"), "faulty.yaml")
    lines, _ = console(faulty, tmp_path / "faulty")
    fault = next(i for i, line in enumerate(lines) if line.startswith("event fault"))
    assert re.fullmatch(r"event fault in trial \d+: reason=robot fell over", lines[fault])
    assert re.match(r"trial \d+ \[\d+/12\] failed: robot fell over", lines[fault + 1])
