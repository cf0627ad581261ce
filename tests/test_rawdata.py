"""Raw data per repeat: kept as checksummed artifacts by the simulated rigs, bounded or turned
off by the recipe, never read on resume, refused when damaged, plotted by `report --raw`."""

import re

import numpy as np
import pytest
from conftest import ROOT
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.errors import RunStateError
from gaitctl.core.profiles import load_profile
from gaitctl.core.recipe import RawCapture, load_recipe
from gaitctl.rigs.servo_profile import ServoProfile
from gaitctl.runs.log import LOG_NAME, _artifact_path, read_log
from gaitctl.runs.rawdata import load_raw, thinned
from gaitctl.runs.runner import run

MILLIROBOT = """
name: raw-millirobot
seed: 3
robot: {{kind: millirobot, steps: 3}}
space:
  dimensions:
    B_max: {{low: 8, high: 12, step: 1, unit: mT}}
    f: {{choices: [4, 8], unit: Hz}}
    alpha1: {{low: 20, high: 40, step: 5, unit: deg}}
    alpha2: {{low: 50, high: 70, step: 5, unit: deg}}
optimiser: {{kind: random}}
budget: {{trials: {trials}}}
{extra}
"""


def trials(run_dir):
    return [r for r in read_log(run_dir / LOG_NAME).records if r["type"] == "trial"]


def millirobot(write, tmp_path, trials=2, extra="", name="run", **kwargs):
    recipe = write(MILLIROBOT.format(trials=trials, extra=extra), f"{name}.yaml")
    experiment = load_recipe(recipe)
    return experiment, run(experiment, tmp_path / name, **kwargs)


def test_thinning_keeps_the_ends_and_the_bound():
    values = np.arange(10_001.0)[:, None]
    kept, stride = thinned(values, 1000)
    assert len(kept) <= 1000 and stride == 11
    assert kept[0, 0] == 0 and kept[-1, 0] == 10_000 and np.all(np.diff(kept[:-1, 0]) == stride)
    assert thinned(values[:5], 5)[1] == 1 and len(thinned(values[:5], 5)[0]) == 5


def test_the_simulated_coil_rig_keeps_its_duties_and_camera_track(write, tmp_path):
    _, result = millirobot(write, tmp_path)
    assert result.status == "completed"
    profile = load_profile(ROOT / "hardware_profiles" / "millirobot_sim.yaml")
    for trial in trials(tmp_path / "run"):
        repeat = trial["repeats"][0]
        raw = load_raw(tmp_path / "run", repeat)
        duty = raw["coil_duty"]
        assert duty.columns == ("t_s", *(f"duty_{n}" for n in profile.calibration.coil_names))
        assert len(duty.values) == 3 * round(1200 / trial["params"]["f"])  # every sample of every period
        bound = profile.limits.coil_current_a / profile.calibration.full_scale_current_a
        assert np.abs(duty.values[:, 1:]).max() <= bound + 1e-12
        com = raw["camera_com"].values
        assert com[-1, 0] == pytest.approx(3 / trial["params"]["f"])
        assert (com[-1, 1] - com[0, 1]) / 3 == pytest.approx(trial["score"])  # the stride it was scored by
        assert all(ref["sha256"] and ref["name"].startswith("raw:") for ref in repeat["raw"])
        assert repeat["artifacts"] == []  # not told to the optimiser


def test_the_simulated_servo_rig_keeps_goals_present_positions_and_the_led(tmp_path):
    experiment = load_recipe(ROOT / "recipes" / "quadratot" / "sim_random.yaml",
                             {"robot.duration_s": 1.0, "budget.trials": 1, "raw.max_rows": 100})
    assert run(experiment, tmp_path / "run").status == "completed"
    profile = load_profile(ROOT / "hardware_profiles" / "quadratot_sim.yaml", ServoProfile)
    (trial,) = trials(tmp_path / "run")
    repeat = trial["repeats"][0]
    raw = load_raw(tmp_path / "run", repeat)
    goals, present = raw["servo_goals"].values, raw["servo_present"].values
    refs = {ref["name"]: ref for ref in repeat["raw"]}
    ticks = refs["raw:servo_goals"]["rows"]  # the run and its ramps, one row a control tick
    assert len(goals) <= 100 and refs["raw:servo_goals"]["stride"] == -(-(ticks - 1) // 99)
    reads = ticks / profile.limits.control_hz * profile.limits.read_hz
    assert refs["raw:servo_present"]["rows"] == reads and len(present) <= 100
    assert np.all(np.sum(np.isfinite(present[:, 1:]), axis=1) == 1)  # one servo a read, in turn
    low, high = [s.min for s in profile.servos], [s.max for s in profile.servos]
    assert np.all((np.nanmax(present[:, 1:], axis=0) <= np.add(high, 30)) & (np.nanmin(present[:, 1:], axis=0)
                                                                          >= np.subtract(low, 30)))
    assert raw["led"].columns == ("t_s", "x_m", "y_m")


def test_capture_off_keeps_nothing_and_raw_settings_do_not_change_the_recipe(write, tmp_path):
    on, _ = millirobot(write, tmp_path, name="on")
    off, _ = millirobot(write, tmp_path, name="off", extra="raw: {capture: false, max_rows: 100}")
    assert on.hash() == off.hash()  # what is kept does not change what is measured
    assert all("raw" not in r for t in trials(tmp_path / "off") for r in t["repeats"])


def test_raw_data_survives_resume_and_a_damaged_artifact_is_refused(write, tmp_path):
    millirobot(write, tmp_path, trials=1)
    first = trials(tmp_path / "run")[0]["repeats"][0]
    before = load_raw(tmp_path / "run", first)
    _, resumed = millirobot(write, tmp_path, trials=2, resume=True, force=True)
    assert resumed.status == "completed" and len(trials(tmp_path / "run")) == 2
    after = load_raw(tmp_path / "run", trials(tmp_path / "run")[0]["repeats"][0])
    assert all(np.array_equal(before[n].values, after[n].values) for n in before)

    damaged = _artifact_path(tmp_path / "run", first["raw"][0])
    data = bytearray(damaged.read_bytes())
    data[-1] ^= 0xFF
    damaged.write_bytes(bytes(data))
    with pytest.raises(RunStateError, match="does not match its checksum"):
        load_raw(tmp_path / "run", first)
    result = CliRunner().invoke(app, ["report", str(tmp_path / "run"), "--raw", "0", "--out", str(tmp_path / "r")])
    assert result.exit_code == 2 and "raw:coil_duty" in result.output and "checksum" in result.output
    assert not (tmp_path / "r").exists()


def test_report_raw_summarises_and_plots_one_trial(write, tmp_path):
    millirobot(write, tmp_path, extra="raw: {max_rows: 100}")
    out = tmp_path / "figures"
    result = CliRunner().invoke(app, ["report", str(tmp_path / "run"), "--raw", "1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "trial 1, attempt 1, completed" in result.output and "camera_com: " in result.output
    assert re.search(r"coil_duty: \d\d of \d+ rows \(every \d+\) over", result.output)
    png = out / "trial-1-repeat-0-raw.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    missing = CliRunner().invoke(app, ["report", str(tmp_path / "run"), "--raw", "7"])
    assert missing.exit_code == 2 and "no trial 7 (trials logged: 0-1)" in missing.output


def test_report_raw_of_a_trial_that_kept_nothing_writes_nothing(write, tmp_path):
    millirobot(write, tmp_path, trials=1, extra="raw: {capture: false}")
    result = CliRunner().invoke(app, ["report", str(tmp_path / "run"), "--raw", "0"])
    assert result.exit_code == 0, result.output
    assert "repeat 0: score" in result.output and "no raw data kept" in result.output
    assert "no figure written" in result.output and "figures:" not in result.output
    assert not (tmp_path / "run" / "report").exists()


def test_raw_section_is_validated_like_the_recipe(write, tmp_path):
    recipe = write(MILLIROBOT.format(trials=1, extra="raw: {max_rows: 1}"))
    result = CliRunner().invoke(app, ["validate", str(recipe)])
    assert result.exit_code == 2 and "raw.max_rows" in result.output
    assert RawCapture().capture and RawCapture().max_rows == 20_000
