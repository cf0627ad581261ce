"""The biped's real rig end to end: the real drivers against an emulated Maestro and BNO055 on
ptys, with the emulated Toddler (the walker's physics in real time) between them."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from bipedrig import (AX12_HIGH, AX12_IDS, AX12_LOW, AX12_ZERO, SHIPPED, ZERO, ax12_profile_text, make_maestro,
                      profile_text, recipe_text)
from conftest import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.profiles import load_profile
from gaitctl.core.recipe import load_recipe
from gaitctl.rigs.bno055_emulator import BNO055Emulator
from gaitctl.rigs.maestro import SET_TARGET, MaestroBus
from gaitctl.rigs.maestro_emulator import MaestroEmulator
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.operator import Decision, Operator
from gaitctl.runs.rawdata import load_raw
from gaitctl.runs.runner import run
from gaitctl.rigs.ax12_emulator import CCW_LIMIT, CW_LIMIT, AX12Emulator
from gaitctl.systems.biped.emulated import AX12Ankles, EmulatedToddler, MaestroAnkles
from gaitctl.systems.biped.model import Terrain
from gaitctl.systems.biped.rigloop import walk_step
from gaitctl.systems.biped.rigprofile import ANKLES, BipedProfile
from gaitctl.systems.biped.rigsafety import AnkleChokePoint
from gaitctl.systems.biped.tiles import Axis, TilePolicy

TESTS = Path(__file__).resolve().parent
DEADLINE_S = 30.0  # waits on what the devices report, generous for a loaded machine


def eventually(condition, timeout: float = DEADLINE_S) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.01)
    return False


def sent_targets(maestro: MaestroEmulator, since: float = 0.0) -> list[tuple[float, int, int]]:
    """Every Set Target the emulated Maestro received: (time, channel, target)."""
    return [(t, data[0], data[1] | data[2] << 7) for t, command, data in list(maestro.commands)
            if command == SET_TARGET and t >= since]


class Bench:
    def __init__(self, tmp_path: Path, maestro, imu, toddler, profile_path: Path):
        self.tmp_path, self.maestro, self.imu, self.toddler = tmp_path, maestro, imu, toddler
        self.profile_path = profile_path
        self.profile = load_profile(profile_path, BipedProfile)

    def recipe(self, trials: int, robot: str = "", **extra: str) -> Path:
        path = self.tmp_path / "rig_recipe.yaml"
        path.write_text(recipe_text(self.profile_path, trials, robot, **extra))
        return path

    def outputs(self) -> list[int]:
        return [self.maestro.output(c) for c in range(4)]


class SlowImu(BNO055Emulator):
    """The emulated BNO055 answering each request `delay_s` late (a starved bus or host)."""

    delay_s = 0.0

    def _reply(self, data: bytes) -> None:
        if self.delay_s:
            time.sleep(self.delay_s)
        super()._reply(data)


@pytest.fixture
def bench_factory(tmp_path):
    """bench(**profile changes): the emulated rig running, its profile written."""
    stack = []

    def make(walking: bool = True, **changes: str) -> Bench:
        maestro, imu = make_maestro(), SlowImu()
        maestro.__enter__()
        stack.append(maestro)
        imu.__enter__()
        stack.append(imu)
        path = tmp_path / "biped_bench.yaml"
        path.write_text(profile_text(maestro.port, imu.port, **changes))
        profile = load_profile(path, BipedProfile)
        toddler = None
        if walking:
            toddler = EmulatedToddler(profile, MaestroAnkles(maestro, profile), imu, terrain=Terrain(ramp=0.03))
            toddler.__enter__()
            stack.append(toddler)
        return Bench(tmp_path, maestro, imu, toddler, path)

    yield make
    for device in reversed(stack):
        device.__exit__(None, None, None)


class StandsItUp(Operator):
    """The person at the rig: stands the robot up and retries; records what it was asked and
    whether every ankle was limp (no pulses) or at home when it was asked."""

    def __init__(self, bench: Bench, action: str = "retry"):
        self.bench, self.action = bench, action
        self.reasons: list[str] = []
        self.parked: list[bool] = []

    def decide(self, reason, context):
        self.reasons.append(reason)
        self.parked.append(all(o in (0, ZERO) for o in self.bench.outputs()))
        if self.action == "retry":
            self.bench.toddler.operator_stands_it_up()
        return Decision(self.action)


def trials_of(run_dir: Path) -> list[dict]:
    return [r for r in read_log(run_dir / LOG_NAME).records if r["type"] == "trial"]


def ends_parked(maestro: MaestroEmulator, since: float) -> bool:
    """The last targets each ankle channel received were its zero, then 0 (limp)."""
    for channel in range(4):
        mine = [target for _, c, target in sent_targets(maestro, since) if c == channel]
        nonzero = [t for t in mine if t]
        if not mine or mine[-1] != 0 or not nonzero or nonzero[-1] != ZERO:
            return False
    return True


# -- the profile -----------------------------------------------------------------------------

@pytest.mark.parametrize("old, new, field", [
    ("roll_rad: 0.15 ", "roll_rad: 0 ", "limits.roll_rad"),
    ("rate_rad_s: 10.0 ", "rate_rad_s: -1 ", "limits.rate_rad_s"),
    ("{channel: 1, zero: 6000, units_per_rad: 2546, sign: 1, min: 5200, max: 6800}",
     "{channel: 1, zero: 6000, units_per_rad: 2546, sign: 1, min: 6800, max: 5200}", "servos.left_pitch"),
    ("{channel: 2,", "{channel: 0,", "servos.right_roll"),
])
def test_a_bad_profile_value_is_a_located_error_in_validate_and_run(tmp_path, old, new, field):
    text = profile_text("/dev/null-servos", "/dev/null-imu")
    assert old in text
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace(old, new))
    line = next(i for i, (a, b) in enumerate(zip(text.splitlines(), bad.read_text().splitlines()), 1) if a != b)
    recipe = tmp_path / "recipe.yaml"
    recipe.write_text((ROOT / "recipes" / "biped" / "rig.yaml").read_text().replace(
        "hardware_profiles/biped_rig.yaml", str(bad)))
    for command in (["validate", str(recipe)], ["run", str(recipe), "--output", str(tmp_path / "run")],
                    ["rig", "check", str(bad)]):
        result = CliRunner().invoke(app, command)
        assert result.exit_code == 2, (command, result.output)
        assert f"bad.yaml:{line}" in result.output and field in result.output, result.output
        assert "Traceback" not in result.output
    assert not (tmp_path / "run" / LOG_NAME).exists()


def test_the_shipped_profile_and_recipe_validate():
    result = CliRunner().invoke(app, ["validate", str(ROOT / "recipes" / "biped" / "rig.yaml")])
    assert result.exit_code == 0, result.output
    assert load_profile(SHIPPED, BipedProfile).limits.roll_rad == 0.15


# -- the choke point ---------------------------------------------------------------------------

def shipped() -> BipedProfile:
    return load_profile(SHIPPED, BipedProfile)


def test_the_choke_point_clamps_limits_the_rate_maps_and_holds_non_numbers():
    profile = shipped()
    choke = AnkleChokePoint(profile)
    step = profile.limits.rate_rad_s / profile.limits.control_hz
    first = choke.targets([1.0, -1.0, math.nan, "x"])
    assert choke.current == pytest.approx([step, -step, 0.0, 0.0])
    right = profile.servos.right_roll
    assert first[2] == right.zero and first[0] == round(ZERO + 2546 * step)
    for _ in range(100):
        last = choke.targets([1.0, -1.0, -1.0, math.inf])
    assert choke.current == pytest.approx([0.15, -0.2, -0.15, 0.0])  # inf is no number: held
    assert last[2] == round(ZERO - (-1) * 2546 * 0.15) and last[1] == round(ZERO - 2546 * 0.2)
    ticks = choke.to_zero()
    assert ticks[-1] == [ZERO] * 4 and len(ticks) == math.ceil(0.2 / step)


commands = st.floats(allow_nan=True, allow_infinity=True) | st.floats(-1e6, 1e6) | st.sampled_from([None, "nan"])


@settings(max_examples=200, deadline=None)
@given(st.lists(st.lists(commands, min_size=4, max_size=4), min_size=1, max_size=60))
def test_no_command_sequence_gets_past_the_choke_point(sequence):
    profile = shipped()
    choke = AnkleChokePoint(profile)
    step_units = profile.limits.rate_rad_s / profile.limits.control_hz * 2546
    previous = [ZERO] * 4
    for rad in sequence:
        targets = choke.targets(rad)
        for target, servo, before in zip(targets, profile.servos.ankles, previous):
            assert servo.min <= target <= servo.max
            assert abs(target - before) <= step_units + 1  # + 1: rounding to whole units
        previous = targets


class ScriptedImu:
    """An IMU whose roll swings as a walking robot's does, one step in `period_s`: the loop's
    input, not what is under test."""

    def __init__(self, period_s: float = 0.25, amplitude: float = 0.1):
        self.start, self.period, self.amplitude = time.monotonic(), period_s, amplitude

    def read(self):
        t = time.monotonic() - self.start
        w = 2 * math.pi / self.period
        return time.monotonic(), self.amplitude * math.sin(w * t + 0.2), self.amplitude * w * math.cos(w * t + 0.2)


weights = st.floats(allow_nan=True, allow_infinity=True) | st.floats(-100, 100) | st.sampled_from([-0.15, 0.15])


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                HealthCheck.too_slow])
@given(st.lists(weights, min_size=35, max_size=35), st.floats(-0.2, 0.2))
def test_out_of_limit_policies_never_put_an_out_of_range_target_on_the_wire(tmp_path_factory, ws, lean):
    from gaitctl.systems.biped.rigloop import ImuReading

    folder = tmp_path_factory.mktemp("wire")
    with make_maestro() as maestro:
        path = folder / "p.yaml"
        path.write_text(profile_text(maestro.port, "/dev/unused-imu", **{"pitch_lean_rad: 0.05": f"pitch_lean_rad: {lean}"}))
        profile = load_profile(path, BipedProfile)
        s = profile.servos
        bus = MaestroBus(s.port, [a.channel for a in s.ankles], read_timeout_s=0.5)
        bus.open()
        try:
            policy = TilePolicy(Axis(-0.3, 0.3, 5), Axis(-2.0, 2.0, 7), ws)
            imu = ImuReading(ScriptedImu(), profile)
            step = walk_step(imu, bus, AnkleChokePoint(profile), policy, profile)
            assert step.outcome == "crossed" and step.ticks > 5
            assert eventually(lambda: len(sent_targets(maestro)) >= 4 * len(step.targets))
        finally:
            bus.close()
        received = sent_targets(maestro)
    step_units = profile.limits.rate_rad_s / profile.limits.control_hz * 2546
    for channel, servo in enumerate(profile.servos.ankles):
        mine = [target for _, c, target in received if c == channel]
        assert mine and all(servo.min <= t <= servo.max for t in mine)
        assert np.max(np.abs(np.diff([ZERO, *mine]))) <= step_units + 1


# -- the rig end to end ------------------------------------------------------------------------

def test_the_recipe_walks_the_rig_and_resets_are_the_operators(bench_factory):
    bench = bench_factory()
    recipe = bench.recipe(6, robot=", reset: {every_s: 3}")
    began = time.monotonic()
    operator = StandsItUp(bench)
    result = run(load_recipe(recipe), bench.tmp_path / "run", operator=operator)
    assert result.status == "completed"
    trials = trials_of(bench.tmp_path / "run")
    done = [t for t in trials if t["status"] == "completed"]
    assert len(done) == 6
    for trial in done:
        seen = trial["repeats"][0]["observations"]
        assert seen["outcome"] == "crossed" and seen["roll_velocity"] > 0
        assert {"late_ticks", "max_late_ms", "tick_lateness_ms"} <= seen.keys()
        assert set(seen["tick_lateness_ms"]) == {"p50", "p90", "p99"}
        assert seen["duration_s"] > 0.3 and seen["ticks"] > 30
        assert trial["score"] == pytest.approx(-seen["cost"])
    raw = load_raw(bench.tmp_path / "run", done[0]["repeats"][0])
    assert raw["ankle_targets"].columns == ("tick", *ANKLES, "late_ms")
    assert raw["imu"].columns == ("t_s", "roll_rad", "roll_rate_rad_s")
    # every 3 s of walking the operator stood the robot up, with the ankles parked
    assert operator.reasons and all("3 s of walking" in r for r in operator.reasons)
    assert all(operator.parked)
    events = [r for r in read_log(bench.tmp_path / "run" / LOG_NAME).records if r["type"] == "event"]
    assert any(e.get("event") == "reset" and e.get("by") == "operator" for e in events)
    assert any(e.get("event") == "intervention" for e in events)
    assert ends_parked(bench.maestro, began)


def test_a_fall_parks_the_ankles_and_asks_the_operator(bench_factory):
    bench = bench_factory(**{"fall_roll_rad: 0.3 ": "fall_roll_rad: 0.04 "})  # the first swing is a fall
    operator = StandsItUp(bench, action="pause")
    began = time.monotonic()
    result = run(load_recipe(bench.recipe(3)), bench.tmp_path / "run", operator=operator)
    assert result.status == "paused"
    assert len(operator.reasons) == 1 and "the robot fell" in operator.reasons[0]
    assert operator.parked == [True]
    assert ends_parked(bench.maestro, began)
    # the walk had driven the ankles (not only the way to zero) before the fall
    assert len(sent_targets(bench.maestro, began)) > 4 * 3


def test_late_ticks_end_the_step_as_a_fault_in_the_safe_state(bench_factory):
    bench = bench_factory(**{"late_tick_ms: 60 ": "late_tick_ms: 30 ", "late_ticks_allowed: 400 ":
                             "late_ticks_allowed: 3 "})
    bench.imu.delay_s = 0.05  # every IMU reading 50 ms late: each tick misses its deadline
    began = time.monotonic()
    # a first step begins wherever the robot is in its swing: one that begins just before a
    # crossing ends within the ticks allowed, so three steps are walked
    result = run(load_recipe(bench.recipe(3, measure="{max_retry: 0}")), bench.tmp_path / "run",
                 operator=StandsItUp(bench))
    trials = trials_of(bench.tmp_path / "run")
    faults = [t for t in trials if t["status"] != "completed"]
    assert faults, trials
    for trial in faults:
        assert re.search(r"the 100 Hz loop was late on \d+ ticks, worst \d+\.\d ms", trial["reason"]), trial["reason"]
    for trial in trials:
        if trial["status"] == "completed":
            assert trial["repeats"][0]["observations"]["late_ticks"] <= 3, trial
    assert result.status in ("completed", "failed", "abandoned")
    assert ends_parked(bench.maestro, began)


def test_a_missing_or_wrong_device_names_its_port(bench_factory, tmp_path):
    bench = bench_factory()
    missing = tmp_path / "missing.yaml"
    missing.write_text(profile_text("/dev/no-such-maestro", bench.imu.port))
    result = CliRunner().invoke(app, ["rig", "check", str(missing)])
    assert result.exit_code == 1 and "FAIL servos" in result.output and "/dev/no-such-maestro" in result.output
    wrong = tmp_path / "wrong.yaml"  # the IMU's port named as the Maestro's, and the other way round
    wrong.write_text(profile_text(bench.imu.port, bench.maestro.port))
    result = CliRunner().invoke(app, ["rig", "check", str(wrong)])
    assert result.exit_code == 1
    assert re.search(rf"FAIL servos .*no Pololu Maestro on {re.escape(bench.imu.port)}", result.output), result.output
    assert re.search(rf"FAIL imu .*{re.escape(bench.maestro.port)}", result.output), result.output
    recipe = bench.recipe(1)
    recipe.write_text(recipe.read_text().replace(str(bench.profile_path), str(missing)))
    result = CliRunner().invoke(app, ["run", str(recipe), "--output", str(tmp_path / "run")])
    assert result.exit_code == 2 and "/dev/no-such-maestro" in result.output, result.output


def test_rig_check_identifies_the_devices_and_actuate_sees_the_serial_timeout(bench_factory):
    bench = bench_factory()
    result = CliRunner().invoke(app, ["rig", "check", str(bench.profile_path)])
    assert result.exit_code == 0, result.output
    assert re.search(r"^ok +servos +Pololu Maestro on ", result.output, re.MULTILINE), result.output
    assert re.search(r"^ok +imu +BNO055 \(chip id 0xA0\)", result.output, re.MULTILINE)
    assert re.search(r"^ok +imu self-test +passed", result.output, re.MULTILINE)
    assert sum(bool(re.match(r"ok +ankle ", line)) for line in result.output.splitlines()) == 4
    assert not sent_targets(bench.maestro)  # nothing moved
    # but the Maestro's own speed limit is the run's, before anything may move
    profile = load_profile(bench.profile_path, BipedProfile)
    fastest = max(profile.limits.rate_rad_s * a.units_per_rad for a in profile.servos.ankles)
    assert bench.maestro.speed[:4] == [max(1, int(fastest / 100.0))] * 4
    result = CliRunner().invoke(app, ["rig", "check", str(bench.profile_path), "--actuate"])
    assert result.exit_code == 0, result.output
    assert re.search(r"^ok +serial timeout", result.output, re.MULTILINE) and bench.maestro.timed_out_at is not None
    assert [t for _, c, t in sent_targets(bench.maestro) if c == 0][-1] == 0  # limp after


def test_rig_calibrate_writes_the_jogged_zeros_and_the_imu_bias_keeping_the_comments(bench_factory):
    bench = bench_factory(walking=False)
    bench.imu.set_motion(0.02, -0.01)  # the robot held still, the chip a little off level
    before = bench.profile_path.read_text()
    answers = "+\n+\n\n" "-5\n\n" "\n" "sideways\n+30\n\n" "\n"
    result = CliRunner().invoke(app, ["rig", "calibrate", str(bench.profile_path), "--samples", "20"], input=answers)
    assert result.exit_code == 0, result.output
    assert "answer +, -, +N or -N" in result.output  # "sideways" was asked again
    profile = load_profile(bench.profile_path, BipedProfile)
    assert [a.zero for a in profile.servos.ankles] == [6020, 5995, 6000, 6030]
    assert (profile.imu.bias.roll_rad, profile.imu.bias.roll_rate_rad_s) == pytest.approx((0.02, -0.01), abs=0.0012)
    jogged = [t for _, c, t in sent_targets(bench.maestro) if c == 0 and t]
    assert jogged[:3] == [ZERO, ZERO + 10, ZERO + 20]
    assert all(t == 0 for _, c, t in sent_targets(bench.maestro)[-4:])  # limp when done
    after = bench.profile_path.read_text()
    changed = [(a, b) for a, b in zip(before.splitlines(), after.splitlines()) if a != b]
    assert len(before.splitlines()) == len(after.splitlines()) and len(changed) == 5  # 3 zeros, 2 bias lines
    assert all(a.split("#")[1:] == b.split("#")[1:] for a, b in changed)  # every comment kept


def test_rig_calibrate_only_imu_moves_no_servo_and_options_the_biped_does_not_take_are_refused(bench_factory):
    bench = bench_factory(walking=False)
    bench.imu.set_motion(-0.03, 0.02)
    zeros = [a.zero for a in bench.profile.servos.ankles]
    result = CliRunner().invoke(app, ["rig", "calibrate", str(bench.profile_path), "--only", "imu", "--samples",
                                      "20"], input="\n")
    assert result.exit_code == 0, result.output
    profile = load_profile(bench.profile_path, BipedProfile)
    assert (profile.imu.bias.roll_rad, profile.imu.bias.roll_rate_rad_s) == pytest.approx((-0.03, 0.02), abs=0.0012)
    assert [a.zero for a in profile.servos.ankles] == zeros and not sent_targets(bench.maestro)
    before = bench.profile_path.read_text()
    for options, message in ((["--current", "1"], "--current: means nothing for a biped rig; it takes --samples"),
                             (["--only", "coils"], "--only: a biped rig calibrates servos, imu, not coils"),
                             (["--samples", "5"], "--samples: a biped rig's IMU bias needs at least 10 readings")):
        result = CliRunner().invoke(app, ["rig", "calibrate", str(bench.profile_path), *options])
        assert result.exit_code == 2 and message in result.stderr, (options, result.output)
    assert bench.profile_path.read_text() == before and not sent_targets(bench.maestro)


# -- killed mid-run ----------------------------------------------------------------------------

def gaitctl(*args: str) -> list[str]:
    return [sys.executable, "-m", "gaitctl", *args]


def env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(ROOT)])}


def test_sigkill_mid_step_sends_the_ankles_home_and_resume_loses_nothing(bench_factory):
    bench = bench_factory()
    run_dir = bench.tmp_path / "run"
    recipe = bench.recipe(5)
    process = subprocess.Popen(gaitctl("run", str(recipe), "--output", str(run_dir), "--quiet"), env=env(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
    try:
        assert eventually(lambda: (run_dir / LOG_NAME).exists() and len(trials_of(run_dir)) >= 2, 120), \
            process.stderr.read() if process.poll() is not None else "no trials"
        assert eventually(lambda: any(bench.outputs()), 10)  # mid-step: the ankles are driven
    finally:
        process.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        process.wait()
    # the Maestro's own serial timeout brings every ankle home with no host
    assert eventually(lambda: bench.maestro.timed_out_at is not None and bench.maestro.timed_out_at > killed, 10)
    assert eventually(lambda: bench.outputs() == [ZERO] * 4, 10)
    before = [(t["trial"], t["params"], t["score"]) for t in trials_of(run_dir) if t["status"] == "completed"]
    # as the person at the rig does after a crash, and after a fall pauses the resumed run (with
    # no terminal a fall pauses; the emulated robot rolls on past the profile's 0.3 rad until 0.35)
    for _ in range(3):
        bench.toddler.operator_stands_it_up()
        resumed = subprocess.run(gaitctl("resume", str(run_dir), "-q"), env=env(), capture_output=True, text=True,
                                 stdin=subprocess.DEVNULL, timeout=300)
        if resumed.returncode == 0 or "paused: the robot fell" not in resumed.stderr:
            break
    assert resumed.returncode == 0, resumed.stderr
    done = [t for t in trials_of(run_dir) if t["status"] == "completed"]
    assert sorted(t["trial"] for t in done) == list(range(5))
    assert [(t["trial"], t["params"], t["score"]) for t in done][:len(before)] == before


# -- the AX-12 option --------------------------------------------------------------------------

@pytest.fixture
def ax12_bench(tmp_path):
    with AX12Emulator(AX12_IDS, speed=3000, start=AX12_ZERO) as servos, SlowImu() as imu:
        path = tmp_path / "biped_ax12.yaml"
        path.write_text(ax12_profile_text(servos.port, imu.port))
        profile = load_profile(path, BipedProfile)
        with EmulatedToddler(profile, AX12Ankles(servos, profile), imu, terrain=Terrain(ramp=0.03)) as toddler:
            yield Bench(tmp_path, servos, imu, toddler, path)


def test_on_ax12s_the_angle_limits_hold_the_range_and_the_guardian_turns_torque_off_when_killed(ax12_bench):
    bench, servos = ax12_bench, ax12_bench.maestro
    run_dir = bench.tmp_path / "run"
    process = subprocess.Popen(gaitctl("run", str(bench.recipe(20)), "--output", str(run_dir), "--quiet"), env=env(),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)
    try:
        assert eventually(lambda: (run_dir / LOG_NAME).exists() and len(trials_of(run_dir)) >= 1, 120), \
            process.stderr.read() if process.poll() is not None else "no trials"
        assert all(servos.torque(i) for i in AX12_IDS)  # walking: torque on
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    # the servos' own angle limits, written from the profile on opening
    assert [(servos.word(i, CW_LIMIT), servos.word(i, CCW_LIMIT)) for i in AX12_IDS] == [(AX12_LOW, AX12_HIGH)] * 4
    goals = [g for _, tick in servos.goals for g in tick.values()]
    assert goals and all(AX12_LOW <= g <= AX12_HIGH for g in goals) and len(set(goals)) > 4
    assert eventually(lambda: not any(servos.torque(i) for i in AX12_IDS), 10)  # the guardian's torque off
    trials = trials_of(run_dir)
    assert trials[0]["status"] == "completed" and "late_ticks" in trials[0]["repeats"][0]["observations"]


# -- the safe paths' order and where a ramp starts ---------------------------------------------

class FakeMaestro:
    """The rig's servo link as RigWalk sees it: positions read back, targets recorded."""

    def __init__(self, present: list[int]):
        self.present, self.written, self.limped = list(present), [], 0

    def read(self):
        return list(self.present)

    def write(self, targets):
        self.written.append(list(targets))
        self.present = list(targets)

    def limp(self):
        self.limped += 1


def rig_walk(present: list[int]):
    from types import SimpleNamespace

    from gaitctl.systems.biped.robot import ResetConfig
    from gaitctl.systems.biped.rigrobot import RigWalk

    profile = shipped()
    biped = SimpleNamespace(config=SimpleNamespace(reset=ResetConfig(), target_roll_velocity=1.0), since_reset=0.0,
                            steps=0, crossing_cost=lambda roll, rate: 0.0)
    walk = RigWalk(profile, biped)
    walk.servos.bus = FakeMaestro(present)
    return walk


def late_step(outcome: str):
    from gaitctl.systems.biped.rigloop import RigStep

    return RigStep(outcome, 0.4 if outcome == "fell" else 0.0, 0.9, 0.0, 0.9, 1.0, [], 100,
                   lateness_ms=[500.0] * 100)


@pytest.mark.parametrize("outcome", ["fell", "halted"])
def test_a_fall_or_halt_on_a_late_loop_is_the_operators_not_a_fault_retried_at_once(outcome):
    from gaitctl.core.errors import RobotLost

    walk = rig_walk([ZERO] * 4)
    walk.parked = False
    with pytest.raises(RobotLost, match=f"the robot {outcome}.*loop was late on 100 ticks.*stand the robot up"):
        walk._finish(late_step(outcome))
    assert walk.parked and walk.servos.bus.limped == 1


def test_a_late_crossing_is_a_fault_and_its_retry_begins_with_the_operators_reset():
    from gaitctl.core.errors import RobotFault, RobotLost

    walk = rig_walk([ZERO] * 4)
    walk.parked = False
    with pytest.raises(RobotFault, match="loop was late on 100 ticks"):
        walk._finish(late_step("crossed"))
    assert walk.parked
    moves = len(walk.servos.bus.written)
    policy = TilePolicy(Axis(-0.3, 0.3, 5), Axis(-2.0, 2.0, 7), [0.0] * 35).as_params()
    with pytest.raises(RobotLost, match="reset \\(the loop was late\\): stand the robot up"):
        walk.execute({"policy": policy})  # the runner's retry
    assert len(walk.servos.bus.written) == moves  # parked already: nothing drives a limp ankle


def test_unparking_ramps_from_where_the_operator_left_the_ankles():
    profile = shipped()
    step_units = profile.limits.rate_rad_s / profile.limits.control_hz * 2546
    moved = [ZERO + 600, ZERO - 500, ZERO + 300, ZERO]  # the feet turned by hand while limp
    walk = rig_walk(moved)
    walk._unpark()
    path = np.array([moved, *walk.servos.bus.written])
    assert np.max(np.abs(np.diff(path, axis=0))) <= step_units + 1  # no jump from an assumed zero
    lean = [int(round(a.units(r))) for a, r in zip(profile.servos.ankles, [0.0, profile.limits.pitch_lean_rad] * 2)]
    assert path[-1].tolist() == lean and not walk.parked


class BlindImu(ScriptedImu):
    """Rolls as a walking robot does, then gives nothing but NaN from `after_s` on."""

    after_s = 0.1

    def read(self):
        t, roll, rate = super().read()
        return (t, math.nan, math.nan) if time.monotonic() - self.start > self.after_s else (t, roll, rate)


def test_an_imu_that_stops_giving_numbers_ends_the_step_as_a_fault_not_a_blind_walk():
    from gaitctl.core.errors import RobotFault
    from gaitctl.systems.biped.rigloop import MAX_BLIND_S, ImuReading

    profile = shipped()
    sent = []
    servos = type("Servos", (), {"write": lambda self, targets: sent.append(targets)})()
    policy = TilePolicy(Axis(-0.3, 0.3, 5), Axis(-2.0, 2.0, 7), [0.05] * 35)
    imu = BlindImu(period_s=4.0)  # no crossing before it goes blind
    with pytest.raises(RobotFault, match=f"no roll that is a number for {MAX_BLIND_S * 1000:g} ms"):
        walk_step(ImuReading(imu, profile), servos, AnkleChokePoint(profile), policy, profile)
    assert sent  # it walked while it could see
    # a single reading that is not a number is held, and the step goes on
    class OneGlitch(ScriptedImu):
        reads = 0

        def read(self):
            self.reads += 1
            t, roll, rate = super().read()
            return (t, math.nan, math.nan) if self.reads == 5 else (t, roll, rate)

    imu = OneGlitch(period_s=0.25)
    step = walk_step(ImuReading(imu, profile), servos, AnkleChokePoint(profile), policy, profile)
    assert step.outcome == "crossed" and imu.reads > 5


def test_calibration_jogs_move_at_the_rate_limit():
    profile = shipped()
    choke = AnkleChokePoint(profile)
    with pytest.raises(RuntimeError):
        choke.jog(0, ZERO + 10)
    choke.to_zero()
    step_units = profile.limits.rate_rad_s / profile.limits.control_hz * 2546
    ticks = np.array(choke.jog(2, ZERO + 900))
    assert ticks[-1, 2] == min(ZERO + 900, profile.servos.ankles[2].max)
    assert np.max(np.abs(np.diff(ticks[:, 2]))) <= step_units + 1 and len(ticks) > 1
    assert np.all(ticks[:, [0, 1, 3]] == ticks[0, [0, 1, 3]])  # the others held
