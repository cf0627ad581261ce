"""The soft arm on its pressure rig, end to end: `gaitctl run` in a process of its own driving the
emulated regulators through pymodbus (TCP and RTU on a pty) while the emulated arm streams its
tips to the run's mocap tracker; a run killed and resumed; rig check and calibrate; the profile's
located errors; late commands."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from helpers import LOADED_MARKER_AGE_S, needs

needs("pymodbus", "modbus")

from gaitctl.core.errors import RobotFault  # noqa: E402
from gaitctl.core.profiles import load_profile  # noqa: E402
from gaitctl.runs.log import load_artifact, read_log  # noqa: E402
from gaitctl.systems.soft_arm.emulated import emulated_rig  # noqa: E402
from gaitctl.systems.soft_arm.rigplay import ArmRig  # noqa: E402
from gaitctl.systems.soft_arm.rigprofile import SoftArmProfile  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TEMPLATE = ROOT / "hardware_profiles" / "soft_arm_rig.yaml"
MAX_KPA = 80.0
# generous for a loaded machine: a reply may wait 80 ms, a command 25 ms late is counted but
# never fails the execution (test_too_many_late_commands_fail... exercises that limit: on a
# machine at a load of 10, 400 of a trial's commands came late), a marker's loss:
# helpers.LOADED_MARKER_AGE_S
LOADED = dict(limits={"max_kpa": MAX_KPA, "slew_kpa_per_s": 400, "rate_hz": 100, "late_ms": 25, "max_late": 100_000},
              tracker={"kind": "mocap", "marker": "tip2", "record": ["tip1", "tip2"], "max_age_s": LOADED_MARKER_AGE_S})
SHORT = ["--set", "robot.babbling_cycles=2", "--set", "robot.settle_cycles=3", "--set", "robot.measure_cycles=1",
         "--set", "optimiser.particles=4", "--set", "optimiser.iterations=3", "--set", "optimiser.hidden=6",
         "--set", "optimiser.epochs=10"]


def rig(tmp_path: Path, transport: str, **changes):
    template = yaml.safe_load(TEMPLATE.read_text())
    template["modbus"].update(watchdog_ms=300, timeout_s=0.08, retries=2)
    source = tmp_path / "template.yaml"
    source.write_text(yaml.safe_dump(template))
    return emulated_rig(source, tmp_path / "rig.yaml", transport, **{**LOADED, **changes})


def gaitctl(*args: str, **kwargs) -> list[str]:
    return [sys.executable, "-m", "gaitctl", *args]


ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def wait_for(condition, timeout: float = 60.0, what: str = "the condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"{what} did not come within {timeout} s")


def trials(run: Path) -> list[dict]:
    return [r for r in read_log(run / "log.jsonl").records if r["type"] == "trial"]


def artifacts(run: Path, record: dict) -> dict[str, np.ndarray]:
    return {a["name"]: load_artifact(run, a) for a in record["repeats"][0]["artifacts"]}


def setpoints_written(emulator) -> np.ndarray:
    return np.array([values for _, _, address, values in list(emulator.bank.writes)
                     if address == emulator.options.registers.setpoint and len(values) == 6])


@pytest.mark.parametrize("transport", ["tcp", "rtu"])
def test_the_rig_recipe_runs_end_to_end_through_pymodbus(tmp_path, transport):
    run = tmp_path / "run"
    budget = 2 if transport == "tcp" else 1  # the keep-alive between trials once; RTU's framing on the babbling
    with rig(tmp_path, transport) as (emulator, arm, profile):
        done = subprocess.run(gaitctl("run", "recipes/soft_arm/rig.yaml", "--set", f"robot.profile={profile}",
                                      *SHORT, "--set", f"budget.trials={budget}", "--output", str(run)),
                              capture_output=True, text=True, timeout=600, cwd=ROOT, env=ENV)
        assert done.returncode == 0, done.stdout + done.stderr
        wait_for(lambda: emulator.bank.snapshot()["trips"], what="the watchdog once the run let go")
        # the keep-alive held the watchdog off between trials: its one trip is after the last trial
        # was logged (the log's wall clock; the emulator's is monotonic), whenever the process exited
        (tripped,) = emulator.bank.snapshot()["trips"]
        assert tripped + (time.time() - time.monotonic()) > trials(run)[-1]["t"]
        written = setpoints_written(emulator)
    assert len(written) > 500 * budget and written.max() <= MAX_KPA / 0.1  # what went out on the wire
    records = trials(run)
    assert [r["status"] for r in records] == ["completed"] * budget, [r.get("reason") for r in records]
    for record in records:
        found = artifacts(run, record)
        commands, pressures, tips = found["commands"], found["pressures"], found["tips"]
        assert commands.shape[1] == 2 + 6 + 1 and pressures.shape == (len(commands), 7)
        delays = commands[:, -1]
        assert np.all(delays > 0) and np.median(delays) < 0.05
        assert np.all(np.diff(commands[:, 0]) > 0)  # send times, one per 10 ms tick
        assert abs(np.median(np.diff(commands[:, 0])) - 0.01) < 0.002
        assert commands[:, 2:8].max() <= MAX_KPA
        # the measured pressures follow what was sent, a regulator's lag behind
        sent, measured = commands[:, 2:8], pressures[:, 1:]
        if sent.max() > 10:
            assert np.corrcoef(sent.ravel(), measured.ravel())[0, 1] > 0.8
        # the tracker's recording is on the commands' clock and covers the execution
        assert tips.shape[1] == 5 and tips[0, 0] <= commands[0, 0] + 0.1 and tips[-1, 0] >= commands[-1, 0] - 0.1
        observations = record["repeats"][0]["observations"]
        assert 0 <= observations["late_commands"] <= len(commands)
        assert observations["driver"]["transport"] == transport


def test_a_run_killed_mid_trial_is_vented_by_the_watchdog_and_resumes_with_nothing_lost(tmp_path):
    run = tmp_path / "run"
    with rig(tmp_path, "tcp") as (emulator, arm, profile):
        args = ["--set", f"robot.profile={profile}", *SHORT, "--set", "budget.trials=2", "--output", str(run)]
        host = subprocess.Popen(gaitctl("run", "recipes/soft_arm/rig.yaml", *args), cwd=ROOT, env=ENV,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            wait_for(lambda: run.joinpath("log.jsonl").exists() and len(trials(run)) == 1, 300, "trial 0's record")
            # trial 1 under way: its setpoints rise
            wait_for(lambda: max(emulator.bank.snapshot()["setpoints"]) > 0, 120, "trial 1's commands")
            host.send_signal(signal.SIGKILL)
            killed = time.monotonic()
            host.wait(10)
        finally:
            host.kill()
        wait_for(lambda: emulator.bank.snapshot()["trips"], 10, "the watchdog")
        snapshot = emulator.bank.snapshot()
        assert snapshot["trips"][0] - killed < 1.0 and snapshot["setpoints"] == [0] * 6
        assert snapshot["exhaust"] == {1: 1}
        kept = (run / "log.jsonl").read_bytes()
        first = trials(run)
        done = subprocess.run(gaitctl("resume", str(run)), capture_output=True, text=True, timeout=600, cwd=ROOT,
                              env=ENV)
        assert done.returncode == 0, done.stdout + done.stderr
    log = (run / "log.jsonl").read_bytes()
    assert log.startswith(kept)  # every record written before the kill is there, byte for byte
    records = [r for r in trials(run) if r["status"] == "completed"]
    assert [r["trial"] for r in records] == [0, 1] and records[0] == first[0]
    assert read_log(run / "log.jsonl").records[-1]["type"] == "end"


def test_rig_check_and_calibrate_on_the_emulated_rig(tmp_path):
    with rig(tmp_path, "rtu") as (emulator, arm, profile):
        checked = subprocess.run(gaitctl("rig", "check", str(profile), "--actuate"), capture_output=True, text=True,
                                 timeout=120, cwd=ROOT, env=ENV)
        assert checked.returncode == 0, checked.stdout + checked.stderr
        for line in ("link", "vented", "tip markers", *(f"chamber {n}" for n in range(1, 7))):
            assert f"ok  {line}" in checked.stdout
        emulator.bank.sensor_offsets = [0.0, 3.0, 0.0, 0.0, 0.0, 5.0]  # two sensors drifted
        drifted = subprocess.run(gaitctl("rig", "check", str(profile)), capture_output=True, text=True,
                                 timeout=120, cwd=ROOT, env=ENV)
        assert drifted.returncode == 1 and "FAIL vented" in drifted.stdout
        text = Path(profile).read_text()
        Path(profile).write_text("# the bench's arm\n" + text)
        refused = subprocess.run(gaitctl("rig", "calibrate", str(profile), "--current", "1"), capture_output=True,
                                 text=True, timeout=120, cwd=ROOT, env=ENV)
        assert refused.returncode == 2 and "--current: means nothing for a soft arm rig" in refused.stderr
        assert Path(profile).read_text().startswith("# the bench's arm\n" + text)  # nothing written
        calibrated = subprocess.run(gaitctl("rig", "calibrate", str(profile), "--samples", "50", "--only", "offsets"),
                                    capture_output=True, text=True, timeout=120, cwd=ROOT, env=ENV)
        assert calibrated.returncode == 0, calibrated.stdout + calibrated.stderr
        loaded = load_profile(profile, SoftArmProfile)
        assert np.allclose(loaded.calibration.offsets_kpa, [0, 3, 0, 0, 0, 5], atol=0.15)
        assert loaded.calibration.rest_mm is None  # the part not asked for
        posed = subprocess.run(gaitctl("rig", "calibrate", str(profile), "--samples", "50", "--only", "rest"),
                               capture_output=True, text=True, timeout=120, cwd=ROOT, env=ENV)
        assert posed.returncode == 0, posed.stdout + posed.stderr
        loaded = load_profile(profile, SoftArmProfile)
        assert np.allclose(loaded.calibration.offsets_kpa, [0, 3, 0, 0, 0, 5], atol=0.15)  # kept
        assert loaded.calibration.rest_mm is not None
        assert np.allclose(loaded.calibration.rest_mm, [0, 0, 0, 0], atol=1.0)  # the vented arm hangs straight
        assert Path(profile).read_text().startswith("# the bench's arm\n")  # the rest of the text kept
        again = subprocess.run(gaitctl("rig", "check", str(profile)), capture_output=True, text=True,
                               timeout=120, cwd=ROOT, env=ENV)
        assert again.returncode == 0 and "ok  vented" in again.stdout


def test_rig_check_names_the_port_of_a_wrong_device(tmp_path):
    with rig(tmp_path, "tcp") as (emulator, arm, profile):
        data = yaml.safe_load(Path(profile).read_text())
        data["modbus"]["identity"] = 1
        Path(profile).write_text(yaml.safe_dump(data, default_flow_style=None))
        checked = subprocess.run(gaitctl("rig", "check", str(profile)), capture_output=True, text=True, timeout=120,
                                 cwd=ROOT, env=ENV)
    host, port = emulator.address
    assert checked.returncode == 1
    assert f"FAIL link" in checked.stdout and f"{host}:{port} identifies as 20562" in checked.stdout


@pytest.mark.parametrize("change,field,message", [
    ("  max_kpa: 80 ", "max_kpa", "less than or equal to 90"),
    ("channels: [1, 2, 3, 4, 5, 6]", "channels", "each chamber 1-6 once"),
    ("  record: [tip1, tip2]", "tracker", "must record [tip1, tip2]"),
    ("  timeout_s: 0.02 ", "modbus", "shorter than watchdog_ms"),
    ("  units: [1] ", "modbus", "1-247 (0 is broadcast)"),
    ("  rate_hz: 100 ", "rate_hz", "greater than or equal to 100"),
])
def test_a_bad_profile_value_is_a_located_error(tmp_path, change, field, message):
    bad = {"  max_kpa: 80 ": "  max_kpa: 95 ", "channels: [1, 2, 3, 4, 5, 6]": "channels: [1, 2, 3, 4, 5, 5]",
           "  record: [tip1, tip2]": "  record: [tip2, tip1]", "  timeout_s: 0.02 ": "  timeout_s: 0.05 ",
           "  units: [1] ": "  units: [0] ", "  rate_hz: 100 ": "  rate_hz: 50 "}[change]
    text = TEMPLATE.read_text()
    assert change in text
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace(change, bad, 1))
    line = next(n for n, row in enumerate(path.read_text().splitlines(), 1) if row.startswith(bad.rstrip()))
    checked = subprocess.run(gaitctl("rig", "check", str(path)), capture_output=True, text=True, timeout=120,
                             cwd=ROOT, env=ENV)
    assert checked.returncode == 2
    assert str(path) in checked.stderr and message in checked.stderr and field in checked.stderr
    if field in ("max_kpa", "channels"):
        assert f":{line}" in checked.stderr


def test_too_many_late_commands_fail_the_execution_with_the_chambers_vented(tmp_path):
    limits = {**LOADED["limits"], "late_ms": 0.001, "max_late": 3}
    with rig(tmp_path, "tcp", limits=limits) as (emulator, arm, profile):
        played = ArmRig(load_profile(profile, SoftArmProfile))
        played.open()
        try:
            u = np.full((200, 6), 40.0)
            with pytest.raises(RobotFault, match="4 commands more than 0.001 ms late"):
                played.execute(np.zeros((2, 6, 8)), np.linspace(0, 4 * np.pi, 200), u, np.zeros((8, 4)), 1, 1)
            snapshot = emulator.bank.snapshot()
            assert snapshot["setpoints"] == [0] * 6 and snapshot["exhaust"] == {1: 1}
        finally:
            played.close()
