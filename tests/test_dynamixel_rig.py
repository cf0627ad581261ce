"""The QuadraTot rig path against emulated AX-12 servos on a pty: the real wire protocol."""

import os
import textwrap
import time

import numpy as np
import pytest
from conftest import ROOT

from gaitctl.core.errors import GaitctlError, InputError, RobotLost
from gaitctl.core.profiles import load_profile
from gaitctl.core.recipe import load_recipe
from gaitctl.rigs.ax12_emulator import CW_LIMIT, GOAL_POSITION, AX12Emulator
from gaitctl.rigs.dynamixel import DynamixelBus
from gaitctl.rigs.servo_profile import ServoProfile
from gaitctl.rigs.trackers.wiitrack import WiiTrackServer
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.rawdata import load_raw
from gaitctl.runs.runner import run

SIM = load_profile(ROOT / "hardware_profiles" / "quadratot_sim.yaml", ServoProfile)
TOKEN = "rig-token-0123456789abcdef"


@pytest.fixture
def bus_emulator():
    with AX12Emulator([s.id for s in SIM.servos], speed=3000) as emulator:
        yield emulator


# The emulator is a Python thread on a shared, loaded machine: a status packet may take far
# longer than an AX-12's 0.5 ms. The profile's reply timeout says so (a missing servo costs
# ATTEMPTS of it); nothing in these tests waits a fixed time for the servos instead.
REPLY_TIMEOUT_S = 1.0


def rig_profile(tmp_path, port, timeout_s: float = REPLY_TIMEOUT_S, write_timeout_s: float = 0.1):
    text = (ROOT / "hardware_profiles" / "quadratot_sim.yaml").read_text()
    text = text.replace("rig: quadratot-sim", "rig: quadratot-bench").replace(
        "simulated: true", f"simulated: false\nport: {port}\nread_timeout_s: {timeout_s}\n"
                           f"write_timeout_s: {write_timeout_s}")
    path = tmp_path / "rig.yaml"
    path.write_text(text)
    return path


def settles(bus, expected, timeout: float = 20.0) -> bool:
    """Whether the servos report `expected` before `timeout` (their motion takes what load gives it)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if bus.read() == expected:
            return True
        time.sleep(0.02)
    return False


def test_opening_writes_the_limits_into_the_servos_and_turns_torque_on(bus_emulator, tmp_path):
    profile = load_profile(rig_profile(tmp_path, bus_emulator.port), ServoProfile)
    bus = DynamixelBus(profile)
    bus.open()
    try:
        for servo in profile.servos:
            assert bus_emulator.word(servo.id, CW_LIMIT) == servo.min and bus_emulator.torque(servo.id)
        bus.write([700] * 4 + [100] * 4 + [512])
        assert settles(bus, [700] * 4 + [100] * 4 + [512])
        bus.write([0] * 9)  # past every limit: the servos clamp it themselves
        assert settles(bus, [s.min for s in profile.servos])
        assert bus.torque_off() == []
        assert not any(bus_emulator.torque(s.id) for s in profile.servos)
    finally:
        bus.close()


def test_arming_holds_each_servo_where_a_hand_left_it_not_at_its_last_goal(bus_emulator, tmp_path):
    profile = load_profile(rig_profile(tmp_path, bus_emulator.port), ServoProfile)
    bus = DynamixelBus(profile)
    bus.open()
    try:
        bus.write([600] * 9)
        assert settles(bus, [600] * 9)
        assert bus.torque_off() == []
        moved = {s.id: 420 + i for i, s in enumerate(profile.servos)}
        for servo_id, position in moved.items():  # limp, each leg turned by hand
            bus_emulator._present[servo_id] = float(position)
        bus.arm()
        for servo in profile.servos:
            assert bus_emulator.torque(servo.id)
            assert bus_emulator.word(servo.id, GOAL_POSITION) == moved[servo.id]  # holds there, not at 600
        assert bus.torque_off() == []
        first = profile.servos[0]
        bus_emulator._present[first.id] = float(first.min - 20)  # pushed past its range while limp
        with pytest.raises(RobotLost, match=f"servo {first.name} \\(id {first.id}\\) is at {first.min - 20}, outside "
                                            f"its range {first.min}-{first.max}: move it inside by hand"):
            bus.arm()
        assert not any(bus_emulator.torque(s.id) for s in profile.servos)  # none was armed
    finally:
        bus.torque_off()
        bus.close()


def test_the_bus_is_opened_exclusively(bus_emulator, tmp_path):
    profile = load_profile(rig_profile(tmp_path, bus_emulator.port), ServoProfile)
    first = DynamixelBus(profile)
    first.open()
    try:
        with pytest.raises(GaitctlError, match="cannot open the servo bus"):
            DynamixelBus(profile).open()
    finally:
        first.close()


def test_a_missing_servo_is_a_clear_error(tmp_path):
    with AX12Emulator([1, 2, 3, 5, 6, 7, 8]) as emulator:
        bus = DynamixelBus(load_profile(rig_profile(tmp_path, emulator.port, timeout_s=0.2), ServoProfile))
        with pytest.raises(GaitctlError, match=r"no answer .* from servo inner_br \(id 4\), centre \(id 9\)$"):
            bus.open()
        bus.close()


def test_a_real_rig_needs_a_tracker_that_measures_it(bus_emulator, tmp_path, write):
    profile = rig_profile(tmp_path, bus_emulator.port)
    recipe = write(f"""
        name: rig
        robot: {{kind: quadratot, profile: {profile}}}
        space: {{dimensions: {{amplitude: 200, wavelength: 1.5, scale: -1, front_back: 1, left_right: -0.5}}}}
        optimiser: {{kind: random}}
        budget: {{trials: 1}}
        """)
    with pytest.raises(InputError, match="reads a simulator's ground truth"):
        load_recipe(recipe)


def test_trials_on_the_rig_stream_safe_goals_and_end_in_the_safe_state(bus_emulator, tmp_path, write):
    profile_path = rig_profile(tmp_path, bus_emulator.port)
    profile = load_profile(profile_path, ServoProfile)
    token = tmp_path / "token"
    token.write_text(TOKEN)
    os.chmod(token, 0o600)
    began = time.monotonic()
    led = lambda: (100.0 + 40.0 * (time.monotonic() - began), 300.0, True)  # noqa: E731 - the robot walks
    with WiiTrackServer(led, TOKEN) as tracker:
        recipe = write(textwrap.dedent(f"""
            name: rig
            robot: {{kind: quadratot, profile: {profile_path}, duration_s: 0.6}}
            tracker: {{kind: wiitrack, port: {tracker.address[1]}, token_file: {token}}}
            space:
              dimensions:
                amplitude: {{low: 100, high: 400}}
                wavelength: {{low: 0.5, high: 2}}
                scale: -1
                front_back: 1
                left_right: -0.5
            optimiser: {{kind: random}}
            budget: {{trials: 2}}
            """))
        result = run(load_recipe(recipe), tmp_path / "run")
    assert result.status == "completed"
    trials = [r for r in read_log(tmp_path / "run" / LOG_NAME).records if r["type"] == "trial"]
    assert len(trials) == 2 and all(t["score"] > 0 for t in trials)
    raw = load_raw(tmp_path / "run", trials[0]["repeats"][0])
    assert raw["servo_goals"].columns[1:] == tuple(s.name for s in profile.servos)
    present = raw["servo_present"].values
    ticks = len(raw["servo_goals"].values)  # the run and its ramps
    assert 0 < len(present) <= ticks / profile.limits.control_hz * profile.limits.read_hz  # in the slack, bounded
    assert np.all(np.sum(np.isfinite(present[:, 1:]), axis=1) == 1)  # one servo a read
    goals = np.array([[g[s.id] for s in profile.servos] for _, g in bus_emulator.goals])
    assert len(goals) >= 2 * 0.6 * profile.limits.control_hz  # every control tick went out
    assert np.all(goals >= [s.min for s in profile.servos]) and np.all(goals <= [s.max for s in profile.servos])
    step = profile.limits.slew_units_per_s / profile.limits.control_hz
    assert np.max(np.abs(np.diff(goals, axis=0))) <= step + 1  # + 1: rounding to whole units
    assert not any(bus_emulator.torque(s.id) for s in profile.servos)  # safe state after the run


def test_rig_check_reports_every_servo_and_moves_only_when_asked(bus_emulator, tmp_path):
    from typer.testing import CliRunner

    from gaitctl.apps.cli import app
    from gaitctl.rigs.ax12_emulator import PRESENT_POSITION

    path = rig_profile(tmp_path, bus_emulator.port)
    result = CliRunner().invoke(app, ["rig", "check", str(path)])
    assert result.exit_code == 0, result.output
    assert sum(line.startswith("ok  servo") for line in result.output.splitlines()) == 9
    assert not bus_emulator.goals and not any(bus_emulator.torque(s.id) for s in SIM.servos)
    result = CliRunner().invoke(app, ["rig", "check", str(path), "--actuate"])
    assert result.exit_code == 0, result.output
    assert "moved to the rest pose" in result.output
    assert all(abs(bus_emulator.word(s.id, PRESENT_POSITION) - s.home) <= 10 for s in SIM.servos)
    assert not any(bus_emulator.torque(s.id) for s in SIM.servos)  # torque off again


def test_rig_check_fails_a_missing_servo_and_a_bad_profile_exits_2(tmp_path):
    from typer.testing import CliRunner

    from gaitctl.apps.cli import app

    with AX12Emulator([1, 2, 3, 5, 6, 7, 8, 9]) as emulator:
        result = CliRunner().invoke(app, ["rig", "check", str(rig_profile(tmp_path, emulator.port, timeout_s=0.2))])
    assert result.exit_code == 1
    assert "FAIL servo inner_br" in result.output and "id 4 does not answer" in result.output
    bad = tmp_path / "bad.yaml"
    bad.write_text("rig: bench\nkind: coil\nport: /dev/null\nbaud: fast\n")
    result = CliRunner().invoke(app, ["rig", "check", str(bad)])
    assert result.exit_code == 2 and "bad.yaml:4" in result.stderr and "Traceback" not in result.output


def test_servo_offsets_apply_on_the_wire_and_come_off_the_readings(bus_emulator, tmp_path):
    text = rig_profile(tmp_path, bus_emulator.port).read_text()
    text = text.replace("{name: inner_fl, id: 1, min: 150, max: 770, home: 770}",
                        "{name: inner_fl, id: 1, min: 150, max: 770, home: 770, offset: -25}")
    (tmp_path / "rig.yaml").write_text(text)
    profile = load_profile(tmp_path / "rig.yaml", ServoProfile)
    bus = DynamixelBus(profile)
    bus.open()
    try:
        assert bus_emulator.word(1, CW_LIMIT) == 125 and bus_emulator.word(2, CW_LIMIT) == 150
        bus.write([600] * 9)
        assert settles(bus, [600] * 9)
        assert bus_emulator.goals[-1][1][1] == 575 and bus_emulator.goals[-1][1][2] == 600
    finally:
        bus.close()


def test_a_stuck_leg_fails_the_health_check_and_the_unattended_run_pauses(bus_emulator, tmp_path, write):
    profile_path = rig_profile(tmp_path, bus_emulator.port)
    token = tmp_path / "token"
    token.write_text(TOKEN)
    os.chmod(token, 0o600)
    with WiiTrackServer(lambda: (100.0, 300.0, True), TOKEN) as tracker:
        recipe = write(textwrap.dedent(f"""
            name: rig
            robot: {{kind: quadratot, profile: {profile_path}, duration_s: 0.4}}
            tracker: {{kind: wiitrack, port: {tracker.address[1]}, token_file: {token}}}
            space: {{dimensions: {{amplitude: 300, wavelength: 1.5, scale: -1, front_back: 1, left_right: -0.5}}}}
            optimiser: {{kind: random}}
            budget: {{trials: 3}}
            """))
        experiment = load_recipe(recipe)
        bus_emulator.jammed.add(5)  # outer_fl cannot move
        result = run(experiment, tmp_path / "run")
    assert result.status == "paused" and "servo outer_fl is" in result.reason and "stuck" in result.reason
    assert not any(bus_emulator.torque(s.id) for s in SIM.servos)  # parked
    bus_emulator.jammed.clear()


def test_a_dead_bus_fails_the_trial_then_ends_the_run_when_it_stays_dead(tmp_path):
    from gaitctl.core.errors import RobotFault
    from gaitctl.systems.quadratot.robot import Quadratot

    emulator = AX12Emulator([s.id for s in SIM.servos], speed=3000).__enter__()
    robot = Quadratot(Quadratot.Config(profile=str(rig_profile(tmp_path, emulator.port)), duration_s=0.2), space=None)
    robot.connect()
    params = {"amplitude": 200, "wavelength": 1.5, "scale": -1, "front_back": 1, "left_right": -0.5}
    try:
        robot.execute(params, np.random.default_rng(0))
        emulator.__exit__(None, None, None)  # the adapter is unplugged
        with pytest.raises(RobotFault, match="servo bus link"):
            robot.execute(params, np.random.default_rng(1))
        with pytest.raises(GaitctlError, match="servo bus at .* is gone") as gone:
            robot.execute(params, np.random.default_rng(2))
        assert not isinstance(gone.value, RobotFault)
    finally:
        robot.safe_state()
        robot.close()


PARAMS = {"amplitude": 200, "wavelength": 1.5, "scale": -1, "front_back": 1, "left_right": -0.5}


def rig_robot(tmp_path, emulator, timeout_s: float = REPLY_TIMEOUT_S):
    from gaitctl.systems.quadratot.robot import Quadratot

    profile = rig_profile(tmp_path, emulator.port, timeout_s)
    robot = Quadratot(Quadratot.Config(profile=str(profile), duration_s=0.2), space=None)
    robot.connect()
    return robot


def test_after_a_park_the_next_trial_arms_the_servos_again(bus_emulator, tmp_path):
    robot = rig_robot(tmp_path, bus_emulator)
    try:
        robot.execute(PARAMS, np.random.default_rng(0))
        robot.safe_state()  # parked for the operator: torque off
        assert not any(bus_emulator.torque(s.id) for s in SIM.servos)
        start = len(bus_emulator.goals)
        robot.execute(PARAMS, np.random.default_rng(1))  # the operator's retry
        assert all(bus_emulator.torque(s.id) for s in SIM.servos)  # the goals went to servos that hold them
        assert len(bus_emulator.goals) > start
    finally:
        robot.safe_state()
        robot.close()


def test_a_limp_or_overloaded_servo_fails_the_health_check(bus_emulator, tmp_path):
    from gaitctl.core.errors import RobotLost
    from gaitctl.rigs.ax12_emulator import ERROR_OVERLOAD, TORQUE_ENABLE

    robot = rig_robot(tmp_path, bus_emulator)
    try:
        bus_emulator.alarm(5, ERROR_OVERLOAD)  # outer_fl overloads: its alarm shutdown turns torque off
        with pytest.raises(RobotLost, match="servo outer_fl overload and has torque off"):
            robot.execute(PARAMS, np.random.default_rng(0))
        robot.safe_state()  # the runner parks the rig for the operator
        bus_emulator.alarm(5, 0)
        robot.execute(PARAMS, np.random.default_rng(1))  # cleared, and armed again
        bus_emulator.tables[9][TORQUE_ENABLE] = 0  # limp without an alarm (a brown-out)
        with pytest.raises(RobotLost, match="servo centre has torque off"):
            robot.execute(PARAMS, np.random.default_rng(2))
    finally:
        robot.safe_state()
        robot.close()


def test_torque_off_is_confirmed_servo_by_servo_and_retried(bus_emulator, tmp_path):
    robot = rig_robot(tmp_path, bus_emulator, timeout_s=0.3)  # each instruction a deaf servo misses costs it
    try:
        robot.execute(PARAMS, np.random.default_rng(0))
        bus_emulator.deaf[3] = 2  # noise eats two instructions to servo 3: the third try gets through
        robot.safe_state()
        assert not any(bus_emulator.torque(s.id) for s in SIM.servos)
        robot.bus.arm()
        bus_emulator.deaf[7] = 100  # servo 7's cable is off
        with pytest.raises(GaitctlError, match=r"servo ids \[7\] did not confirm torque off"):
            robot.safe_state()
        assert robot.bus.broken
    finally:
        bus_emulator.deaf.clear()
        robot.safe_state()
        robot.close()


def test_a_status_packet_is_awaited_for_the_profiles_timeout_without_spinning(bus_emulator, tmp_path):
    bus = DynamixelBus(load_profile(rig_profile(tmp_path, bus_emulator.port, timeout_s=0.5), ServoProfile))
    bus.connect()
    try:
        bus_emulator.reply_delay_s = 0.1  # a slow adapter: past the SDK's own 34 ms, within the profile's
        cpu = time.thread_time()
        assert bus.read() == [512] * 9
        assert time.thread_time() - cpu < 0.3  # nine waits of 0.1 s, blocked rather than polling
    finally:
        bus.close()


def test_a_packet_that_went_out_whole_is_no_write_timeout(bus_emulator, tmp_path):
    """However long the host took over it (pyserial's own write calls that a timeout)."""
    bus = DynamixelBus(load_profile(rig_profile(tmp_path, bus_emulator.port, write_timeout_s=1e-6), ServoProfile))
    bus.connect()
    try:
        assert bus.read() == [512] * 9
    finally:
        bus.close()


def test_a_late_status_packet_is_not_taken_for_the_next_instructions(tmp_path):
    """Protocol 1.0 status packets name the servo, not the instruction: a reply that comes after
    its read gave up must not be read as the answer to the next instruction to that servo."""
    from dynamixel_sdk import COMM_SUCCESS

    from gaitctl.rigs.ax12_emulator import PRESENT_POSITION, TORQUE_ENABLE

    with AX12Emulator([s.id for s in SIM.servos], start=700) as emulator:  # 700: low byte 188, torque 0
        bus = DynamixelBus(load_profile(rig_profile(tmp_path, emulator.port, timeout_s=0.2), ServoProfile))
        bus.connect()
        try:
            emulator.reply_delay_s = 0.3  # every reply comes after its request gave up
            assert bus.packets.read2ByteTxRx(bus.port, 5, PRESENT_POSITION)[1] != COMM_SUCCESS
            torque, result, _ = bus.packets.read1ByteTxRx(bus.port, 5, TORQUE_ENABLE)
            assert result != COMM_SUCCESS or torque == 0  # not the position's late bytes
            emulator.reply_delay_s = 0.0
            assert bus.read() == [700] * 9  # in step again: each reply is its own request's
        finally:
            bus.close()


def test_the_emulator_answers_as_an_ax12_does(bus_emulator):
    """ROBOTIS protocol 1.0: broadcast instructions are carried out and never answered, a bad
    checksum is answered only by the servo named, a short packet is an instruction error."""
    from gaitctl.rigs.ax12_emulator import BROADCAST, ERROR_CHECKSUM, ERROR_INSTRUCTION, READ, WRITE, checksum

    def packet(servo, instruction, *params, good=True):
        body = bytes([servo, len(params) + 2, instruction, *params])
        return b"\xff\xff" + body + bytes([checksum(body) ^ (0 if good else 0xFF)])

    def replies(data: bytes, wait: float = 0.3) -> bytes:
        os.write(fd, data)
        got, deadline = b"", time.monotonic() + wait
        while time.monotonic() < deadline:
            ready, _, _ = select.select([fd], [], [], 0.05)
            if ready:
                got += os.read(fd, 256)
        return got

    import select
    import tty

    fd = os.open(bus_emulator.port, os.O_RDWR | os.O_NOCTTY)
    tty.setraw(fd)
    try:
        assert replies(packet(BROADCAST, READ, 36, 2)) == b""  # nobody answers a broadcast read
        assert replies(packet(BROADCAST, WRITE, 24, 1)) == b""  # a broadcast write is obeyed, silently
        assert all(bus_emulator.torque(s.id) for s in SIM.servos)
        assert replies(packet(42, READ, 36, 2)) == b""  # no servo 42 on this bus
        assert replies(packet(BROADCAST, READ, 36, 2, good=False)) == b""
        bad = replies(packet(3, READ, 36, 2, good=False))
        assert bad[:5] == bytes([0xFF, 0xFF, 3, 2, ERROR_CHECKSUM])
        short = replies(packet(4, READ))  # READ without its address and length, checksum valid
        assert short[:5] == bytes([0xFF, 0xFF, 4, 2, ERROR_INSTRUCTION])
        assert replies(b"\xff\xff\x05\x01" + bytes([checksum(b"\x05\x01")])) == b""  # shorter than any instruction
        assert bus_emulator._thread.is_alive()  # and still serving
        good = replies(packet(5, READ, 36, 2))
        assert good[:5] == bytes([0xFF, 0xFF, 5, 4, 0])
    finally:
        os.close(fd)


def test_quadratot_s_bus_turns_its_torque_off_when_the_process_holding_it_is_killed(bus_emulator, tmp_path):
    """AX-12s hold their last goal with the host gone: the bus starts its guardian before torque on."""
    import signal
    import subprocess
    import sys

    from test_maestro import eventually  # waits on what the emulated servos report

    profile_path = rig_profile(tmp_path, bus_emulator.port)
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys\n"
         "from gaitctl.core.profiles import load_profile\n"
         "from gaitctl.rigs.dynamixel import DynamixelBus\n"
         "from gaitctl.rigs.servo_profile import ServoProfile\n"
         "bus = DynamixelBus(load_profile(sys.argv[1], ServoProfile))\n"
         "bus.open()\n"
         "print('armed', flush=True)\n"
         "sys.stdin.read()\n", str(profile_path)],  # holds the bus until killed
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        assert holder.stdout.readline().strip() == "armed"
        assert all(bus_emulator.torque(s.id) for s in SIM.servos)
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    assert eventually(lambda: not any(bus_emulator.torque(s.id) for s in SIM.servos), 30.0)  # a loaded machine
