"""The soft arm on its valve board, end to end: `gaitctl run recipes/soft_arm/rig.yaml` in a
process of its own, with the profile's `driver: valve_board`, driving the real valve controller
firmware in simavr (tests/valveboard.py) through gaitctl.rigs.valve_board, while the harness's
modelled chamber pressures drive the emulated arm that streams both tips to the run's mocap
tracker; the board kept armed between trials; rig check and calibrate on the same board, and
on a missing or silent one; the profile's `driver` choosing the driver."""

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
from helpers import LOADED_MARKER_AGE_S
from valveboard import ValveRig, build

from gaitctl.core.profiles import load_profile
from gaitctl.rigs.valve_board import STATE_ACTIVE, ValveBoard
from gaitctl.runs.log import load_artifact, read_log
from gaitctl.systems.soft_arm.emulated import streaming_arm
from gaitctl.systems.soft_arm.rigplay import ArmRig
from gaitctl.systems.soft_arm.rigprofile import SoftArmProfile

ROOT = Path(__file__).resolve().parents[1]
TEMPLATE = ROOT / "hardware_profiles" / "soft_arm_rig.yaml"
MAX_KPA = 80.0
REPLY_TIMEOUT_S = 2.0  # a simulation on a shared machine may stall; 0.1 s on the real board
# Late commands are counted, never a fault: each tick waits for the board's telemetry (4.4 ms of
# the UART alone at 115,200 baud), and on a shared machine the simulation stalls, pausing the
# board's clock (absorbed lag), so the replies and the ticks after them come late in wall time.
# The Modbus tests hold the fault (tests/test_soft_arm_rig.py).
# The niced simulation runs at about a tenth of real time beside two CPU hogs: rig check's
# 10 kPa steps get wall time enough for the board's 0.4 s of venting; a marker's loss: helpers.LOADED_MARKER_AGE_S.
LOADED = dict(settle_s=60.0,
              limits={"max_kpa": MAX_KPA, "slew_kpa_per_s": 400, "rate_hz": 100, "late_ms": 25, "max_late": 100_000},
              tracker={"kind": "mocap", "marker": "tip2", "record": ["tip1", "tip2"], "max_age_s": LOADED_MARKER_AGE_S})
SHORT = ["--set", "robot.babbling_cycles=2", "--set", "robot.settle_cycles=3", "--set", "robot.measure_cycles=1",
         "--set", "optimiser.particles=4", "--set", "optimiser.iterations=3", "--set", "optimiser.hidden=6",
         "--set", "optimiser.epochs=10"]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


class Chambers:
    """The harness's modelled pressures as the emulated arm reads a regulator bank's: the
    newest 10 ms sample of each chamber (firmware channel order, the driver's)."""

    def __init__(self, rig: ValveRig):
        self.rig = rig

    def pressures(self) -> np.ndarray:
        return np.array(self.rig.pressures[-1][1]) if self.rig.pressures else np.zeros(6)


class Vented:
    """Chambers that stay at 0 kPa, for a board that never answers."""

    def pressures(self) -> np.ndarray:
        return np.zeros(6)


def valve_profile(port: str, **options) -> dict:
    data = yaml.safe_load(TEMPLATE.read_text())
    data.pop("modbus")
    data.update(LOADED, driver="valve_board", valve_board={"port": port, "read_timeout_s": REPLY_TIMEOUT_S, **options})
    return data


@pytest.fixture(scope="module")
def firmware(tmp_path_factory):
    return build(tmp_path_factory.mktemp("valve-firmware"))


@pytest.fixture
def board(firmware, tmp_path):
    """The firmware in simavr and the arm it drives; yields (rig, arm, the profile's path)."""
    rig = ValveRig(*firmware, tmp_path / "ttyACM0")
    data = valve_profile(rig.port)
    try:
        with streaming_arm(data, tmp_path / "rig.yaml", Chambers(rig)) as (arm, profile):
            yield rig, arm, profile
    finally:
        rig.stop()


def gaitctl(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "gaitctl", *args], capture_output=True, text=True, timeout=600,
                          cwd=ROOT, env=ENV)


def trials(run: Path) -> list[dict]:
    return [r for r in read_log(run / "log.jsonl").records if r["type"] == "trial"]


def test_the_rig_recipe_runs_end_to_end_on_the_valve_firmware(board, tmp_path):
    rig, arm, profile = board
    run = tmp_path / "run"
    done = gaitctl("run", "recipes/soft_arm/rig.yaml", "--set", f"robot.profile={profile}", *SHORT,
                   "--set", "budget.trials=2", "--output", str(run))
    assert done.returncode == 0, done.stdout + done.stderr
    assert rig.until(lambda: rig.now().vented, board_s=0.2)  # the host's close vented every chamber
    assert rig.ever_filled()
    records = trials(run)
    assert [r["status"] for r in records] == ["completed", "completed"], [r.get("reason") for r in records]
    for record in records:
        repeat = record["repeats"][0]
        found = {a["name"]: load_artifact(run, a) for a in repeat["artifacts"]}
        commands, pressures, tips = found["commands"], found["pressures"], found["tips"]
        assert commands.shape[1] == 2 + 6 + 1 and pressures.shape == (len(commands), 7)
        delays = commands[:, -1]  # each tick's SET frame and its telemetry reply, through the pty
        # ~6 ms quiet; a starved simulation (niced, two CPU hogs) answers in ~55 ms; a driver
        # that waited out its reply timeout, or slept a tick, would be far past 0.2 s
        assert np.all(delays > 0) and np.median(delays) < 0.2
        # one command per 10 ms tick, none before its time (a late one is followed by the next at once)
        assert np.all(commands[:, 0] - commands[0, 0] >= np.arange(len(commands)) * 0.01 - 0.002)
        assert commands[:, 2:8].max() <= MAX_KPA
        # the firmware's measured pressures follow what was sent, the valves' bang-bang behind
        sent, measured = commands[:, 2:8], pressures[:, 1:]
        if sent.max() > 10:
            assert np.corrcoef(sent.ravel(), measured.ravel())[0, 1] > 0.8
        # both tips, on the commands' clock, over the whole execution
        assert tips.shape[1] == 5 and tips[0, 0] <= commands[0, 0] + 0.1 and tips[-1, 0] >= commands[-1, 0] - 0.1
        observations = repeat["observations"]
        assert observations["driver"]["firmware"] == "1.0" and observations["driver"]["where"] == rig.port
        assert observations["delay_ms_median"] == pytest.approx(np.median(delays) * 1000)
    assert read_log(run / "log.jsonl").records[-1]["type"] == "end"


def wait_for(condition, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.02)
    raise AssertionError(f"{what} did not come within {timeout} s")


def test_a_run_killed_mid_trial_is_vented_by_the_firmware_and_resumes_with_nothing_lost(board, tmp_path):
    rig, arm, profile = board
    run = tmp_path / "run"
    args = ["--set", f"robot.profile={profile}", *SHORT, "--set", "budget.trials=2", "--output", str(run)]
    host = subprocess.Popen([sys.executable, "-m", "gaitctl", "run", "recipes/soft_arm/rig.yaml", *args], cwd=ROOT,
                            env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: run.joinpath("log.jsonl").exists() and len(trials(run)) == 1, 300, "trial 0's record")
        since = len(rig.valves)
        wait_for(lambda: rig.ever_filled(since), 120, "trial 1's chambers filling")  # trial 1 under way
        host.send_signal(signal.SIGKILL)
        host.wait(10)
    finally:
        host.kill()
    # the firmware's host deadline (100 ms) vents every chamber, the board's clock says how soon
    assert rig.until(lambda: rig.now().vented, board_s=0.5)
    kept = (run / "log.jsonl").read_bytes()
    first = trials(run)
    done = gaitctl("resume", str(run))
    assert done.returncode == 0, done.stdout + done.stderr
    assert (run / "log.jsonl").read_bytes().startswith(kept)  # every record before the kill, byte for byte
    records = [r for r in trials(run) if r["status"] == "completed"]
    assert [r["trial"] for r in records] == [0, 1] and records[0] == first[0]
    assert read_log(run / "log.jsonl").records[-1]["type"] == "end"
    assert rig.until(lambda: rig.now().vented, board_s=0.2)  # and the resumed host's close vented it again


def test_rig_check_and_calibrate_on_the_valve_firmware(board):
    rig, arm, profile = board
    checked = gaitctl("rig", "check", str(profile), "--actuate")
    assert checked.returncode == 0, checked.stdout + checked.stderr
    for line in ("link", "vented", "tip markers", *(f"chamber {n}" for n in range(1, 7))):
        assert f"ok  {line}" in checked.stdout
    assert f"valve board at {rig.port}: firmware 1.0" in checked.stdout
    # the rest pose is the still arm's: every chamber vented over the arm model's whole window
    assert rig.until(lambda: np.array(arm.history).max() < 0.5, board_s=10.0)
    calibrated = gaitctl("rig", "calibrate", str(profile), "--samples", "20")
    assert calibrated.returncode == 0, calibrated.stdout + calibrated.stderr
    loaded = load_profile(profile, SoftArmProfile)
    assert np.allclose(loaded.calibration.offsets_kpa, 0, atol=0.5)  # the model's sensors read 0 kPa vented
    assert loaded.calibration.rest_mm is not None and np.allclose(loaded.calibration.rest_mm, 0, atol=1.0)
    assert rig.until(lambda: rig.now().vented, board_s=0.2)  # calibrate's close vented every chamber


def test_the_board_stays_armed_between_trials(board):
    """Nothing is commanded between two executions; the keep-alive's READs, three to the
    firmware's host deadline, keep it from venting and latching."""
    rig, arm, profile = board
    played = ArmRig(load_profile(profile, SoftArmProfile))
    played.open()
    try:
        n = 50
        execution = (np.zeros((2, 6, 8)), np.linspace(0, 4 * np.pi, n), np.full((n, 6), 20.0), np.zeros((8, 4)), 1, 1)
        played.execute(*execution)
        assert played.driver.silence_s == 0.1 and played.keepalive.period_s == pytest.approx(0.1 / 3)
        rig.until(lambda: False, board_s=0.5)  # five host deadlines of the board's time, nothing commanded
        telemetry = played.driver.refresh()
        assert telemetry.state == STATE_ACTIVE, telemetry.why
        played.execute(*execution)
    finally:
        played.close()


def test_rig_check_and_calibrate_name_the_port_of_a_missing_or_silent_board(tmp_path):
    missing = str(tmp_path / "ttyACM9")
    master, slave = os.openpty()  # a serial device on which nothing answers
    silent = os.ttyname(slave)
    try:
        for port, message in ((missing, f"cannot open the valve board at {missing}"),
                              (silent, f"no valve board banner from {silent} within 0.5 s; what answered: nothing")):
            data = valve_profile(port, boot_timeout_s=0.5)
            with streaming_arm(data, tmp_path / "rig.yaml", Vented()) as (_, profile):
                checked = gaitctl("rig", "check", str(profile))
                assert checked.returncode == 1 and "FAIL link" in checked.stdout, checked.stdout + checked.stderr
                assert message in checked.stdout
                text = profile.read_text()
                calibrated = gaitctl("rig", "calibrate", str(profile), "--samples", "5")
                assert calibrated.returncode == 1 and message in calibrated.stderr, calibrated.stderr
                assert profile.read_text() == text  # nothing written
    finally:
        os.close(master)
        os.close(slave)


def test_the_profile_driver_chooses_the_driver(tmp_path):
    text = TEMPLATE.read_text()
    assert "driver: modbus" in text
    path = tmp_path / "default.yaml"
    path.write_text(text.replace("driver: modbus", "# no driver named"))
    profile = load_profile(path, SoftArmProfile)
    assert profile.driver == "modbus" and type(profile.driver_instance()).__name__ == "ModbusRegulators"
    data = {**valve_profile("/dev/ttyACM0", max_kpa=85), "tracker": yaml.safe_load(text)["tracker"]}
    path.write_text(yaml.safe_dump(data))
    board = load_profile(path, SoftArmProfile).driver_instance()
    assert isinstance(board, ValveBoard) and board.options.port == "/dev/ttyACM0" and board.options.max_kpa == 85
    data.pop("valve_board")
    path.write_text(yaml.safe_dump(data))
    checked = gaitctl("rig", "check", str(path))
    assert checked.returncode == 2 and "driver valve_board needs its options under valve_board:" in checked.stderr
    # a host limit above the firmware's would be refused by the board mid-trial: refused first
    data = {**valve_profile("/dev/ttyACM0", max_kpa=MAX_KPA - 10), "tracker": yaml.safe_load(text)["tracker"]}
    path.write_text(yaml.safe_dump(data))
    checked = gaitctl("rig", "check", str(path))
    assert checked.returncode == 2, checked.stdout + checked.stderr
    assert f"limits.max_kpa {MAX_KPA:g} is above the valve board firmware's valve_board.max_kpa {MAX_KPA - 10:g}" \
        in checked.stderr and "Traceback" not in checked.stderr
