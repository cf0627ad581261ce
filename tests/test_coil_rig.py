"""The millirobot coil rig against its real firmware, built with avr-gcc and run in simavr:
the host driver opens the board's pty exactly like /dev/ttyACM0, and the assertions read
the bytes the emulated SyRen25 drivers receive."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from coilboard import FIRMWARE, HOST, RIG, CoilBoard, build, build_with_test_hooks, rig_profile_text
from conftest import ROOT
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.errors import GaitctlError, InputError, RobotFault, RobotLost
from gaitctl.core.profiles import load_profile
from gaitctl.core.recipe import load_recipe
from gaitctl.rigs.trackers.camera import render_video
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.rawdata import load_raw
from gaitctl.runs.runner import run
from gaitctl.systems.millirobot import coil, waveform
from gaitctl.systems.millirobot.coil import CoilController, Deframer, Gait, encode
from gaitctl.systems.millirobot.profile import CoilProfile
from gaitctl.systems.millirobot.robot import Millirobot, MillirobotConfig


MSG_TEST_HANG = ord("X")  # coil_controller.c, in TEST_HOOKS builds only


def defines(header: str) -> dict[str, str]:
    """The #defines of one of the firmware's headers, and of the shared ones it includes (firmware/common/)."""
    text = (FIRMWARE / header).read_text()
    for included in re.findall(r'^#include "(\w+\.h)"', text, re.MULTILINE):
        text += (FIRMWARE.parent / "common" / included).read_text()
    return {m[1]: m[2] for m in re.finditer(r"^#define (\w+) ([^\s/]+)", text, re.MULTILINE)}


def test_the_host_speaks_the_firmware_protocol_word_for_word():
    for name, value in defines("protocol.h").items():
        expected = ord(value[1]) if value.startswith("'") else int(value, 0)
        assert getattr(coil, name) == expected, name


def test_the_shipped_rig_profile_states_the_firmware_limits():
    config = {k: int(v.rstrip("UL")) for k, v in defines("config.h").items() if v.rstrip("UL").isdigit()}
    profile = load_profile(RIG, CoilProfile)
    assert profile.limits.coil_current_a * 1000 == config["COIL_LIMIT_MA"]
    assert profile.calibration.full_scale_current_a * 1000 == config["COIL_FULL_SCALE_MA"]
    assert profile.limits.field_mt * 1000 <= config["FIELD_LIMIT_UT"]
    assert profile.baud == config["HOST_BAUD"] and config["HOST_DEADLINE_MS"] <= 250


def test_frames_survive_stuffing_and_corruption_is_rejected():
    payload = bytes([coil.FLAG, coil.ESC, coil.STOP, 0, 255])
    wire = encode(7, coil.MSG_TELEMETRY, payload)
    assert coil.STOP not in wire[1:-1] and coil.FLAG not in wire[1:-1]
    deframer = Deframer()
    assert deframer.feed(b"\x00junk" + wire) == [coil.Frame(7, coil.MSG_TELEMETRY, payload)]
    assert deframer.rejected == 1  # the junk before the first FLAG
    broken = bytearray(wire)
    broken[3] ^= 0x01
    assert deframer.feed(bytes(broken)) == [] and deframer.rejected == 2


def test_a_pyserial_url_opens_and_a_silent_peer_is_a_clear_error(tmp_path):
    profile = rig_profile(tmp_path, "loop://", boot_timeout_s=0.5)  # echoes our queries: never a banner
    controller = CoilController(profile)
    with pytest.raises(GaitctlError, match="no ready banner .* within 0.5 s"):
        controller.open()
    assert controller.port is None


# -- hardware in the loop -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def firmware(tmp_path_factory):
    return build(tmp_path_factory.mktemp("coil-firmware"))


@pytest.fixture
def board(firmware, tmp_path):
    board = CoilBoard(*firmware, tmp_path / "ttyACM0")
    yield board
    board.stop()


def rig_profile(tmp_path, port, video: str | None = None, **changes) -> CoilProfile:
    """The shipped rig profile on `port`, its camera reading `video` if given, with `changes`."""
    text = rig_profile_text(port)
    if video is not None:
        changes["device"] = f"null\n  video: {video}"
    for key, value in changes.items():
        text = re.sub(rf"^(\s*){key}: .*$", rf"\g<1>{key}: {value}", text, flags=re.MULTILINE)
    path = tmp_path / "rig.yaml"
    path.write_text(text)
    return load_profile(path, CoilProfile)


def expected_duties(profile: CoilProfile, gait: Gait) -> np.ndarray:
    """(n x 6) SyRen values of one period as the firmware should compute them."""
    magnitude, angle = waveform.one_period(gait.b_max_mt, gait.f_hz, gait.alpha1_deg, gait.alpha2_deg)
    currents = waveform.coil_currents(profile.actuation, waveform.field_vector(magnitude, angle))
    full = profile.calibration.full_scale_current_a
    limit = np.floor(profile.limits.coil_current_a / full * 127)
    return np.clip(np.round(currents / full * 127), -limit, limit)


def test_open_waits_for_the_banner_after_the_reset_and_checks_the_limits(board, tmp_path):
    controller = CoilController(rig_profile(tmp_path, board.port))
    banner = controller.open()
    try:
        assert banner.as_dict()["coil_limit_a"] == 6.0 and banner.deadline_ms <= 250
        assert any(e.word == "reset" for e in board.events)  # opening the port reset the board
        with pytest.raises(GaitctlError, match="cannot open"):
            CoilController(rig_profile(tmp_path, board.port)).open()  # exclusive
    finally:
        controller.close()
    with pytest.raises(GaitctlError, match=r"clamps every coil at 6 A but the profile's limits.coil_current_a is 8 A"):
        CoilController(rig_profile(tmp_path, board.port, coil_current_a=8.0)).open()


def test_a_gait_plays_the_waveform_on_the_drivers(board, tmp_path):
    profile = rig_profile(tmp_path, board.port)
    controller = CoilController(profile)
    controller.open()
    gait = Gait(10.0, 4.0, 30.0, 60.0, periods=4)
    try:
        start = time.monotonic()
        played = controller.play(gait)
    finally:
        controller.close()
    assert played.telemetry.state == coil.STATE_DONE and played.telemetry.periods == 4
    assert played.telemetry.samples == pytest.approx(4 * 1200 / 4.0, abs=2)
    # 1 s on the board's clock, from the first driven output to the last coil at zero; never
    # less on the wall clock (how much more depends on what else the machine runs)
    seen = [o for o in board.outputs if o.t >= start]
    first = next(o for o in seen if o.value)
    assert 0.9 < board.zeroed().sim - first.sim < 1.0 + 0.01  # the field is zero for 5% of each period
    assert played.seconds > 0.95
    expected = expected_duties(profile, gait)
    for k in range(6):
        values = [board.values_at(start)[k]] + [o.value for o in seen if o.coil == k]
        # every driver swings through the waveform's extremes, within one duty step
        assert max(values) == pytest.approx(expected[:, k].max(), abs=1), k
        assert min(values) == pytest.approx(expected[:, k].min(), abs=1), k
    assert board.all_zero()


def test_corrupted_frames_are_rejected_and_nothing_moves(board, tmp_path):
    controller = CoilController(rig_profile(tmp_path, board.port))
    controller.open()
    try:
        wire = bytearray(encode(77, coil.MSG_GAIT, Gait(10, 4, 30, 60, 100).payload()))
        wire[5] ^= 0x40  # one flipped bit in B_max
        controller.port.write(bytes(wire) + b"\x01\x02garbage\x7e")
        controller.port.write(encode(78, coil.MSG_GAIT, b"\x00\x01"))  # good CRC, short payload
        time.sleep(0.2)
        telemetry = controller.heartbeat()
        assert telemetry.state == coil.STATE_IDLE and telemetry.rejected >= 2
        assert board.last_nonzero() is None
    finally:
        controller.close()


def test_out_of_limit_requests_are_clamped_and_reported(board, tmp_path):
    profile = rig_profile(tmp_path, board.port)
    controller = CoilController(profile)
    controller.open()
    try:
        # straight to the wire, past the host's own field limit: the firmware clamps it
        flags = controller.request(coil.MSG_GAIT, Gait(40.0, 4.0, 30.0, 60.0, 2).payload(), coil.MSG_ACK)[1]
        assert flags & coil.FLAG_FIELD_CLAMPED
        # a calibration asking 0.9 A per mT: 15 mT would need 13.5 A, past the 6 A limit
        strong = b"".join(int(9000).to_bytes(2, "big", signed=True) * 2 for _ in range(6)) + bytes([11, 184, 1, 44])
        controller.request(coil.MSG_CALIBRATE, strong, coil.MSG_ACK)
        played = controller.play(Gait(15.0, 4.0, 30.0, 60.0, 2))
    finally:
        controller.close()
    assert played.flags & coil.FLAG_CURRENT_CLAMPED and played.telemetry.peak_ma > 6000
    limit = int(6000 * 127 / 12000)
    assert max(abs(o.value) for o in board.outputs) == limit


def test_the_stop_byte_zeroes_every_coil_at_once(board, tmp_path):
    controller = CoilController(rig_profile(tmp_path, board.port))
    controller.open()
    try:
        controller.request(coil.MSG_GAIT, Gait(12.0, 2.0, 30.0, 60.0, 100).payload(), coil.MSG_ACK)
        assert board.wait_for(lambda: any(board.values_at(time.monotonic())))
        stopped = time.monotonic()
        controller.port.write(bytes([coil.STOP]))
        assert board.wait_for(lambda: board.zeroed() is not None and board.zeroed().t > stopped)
        assert controller.heartbeat().state == coil.STATE_STOPPED
        zeroed = board.zeroed().t
        # the packets already on the buses, no more (and whatever a loaded machine took from the simulation)
        assert zeroed - stopped < 0.02 + board.lag_between(stopped, zeroed + 0.25)
    finally:
        controller.close()


def test_a_killed_host_leaves_the_coils_at_zero_within_250_ms(board, tmp_path):
    rig_profile(tmp_path, board.port)
    host = subprocess.Popen([sys.executable, "-c", HOST, str(tmp_path / "rig.yaml")], stdout=subprocess.PIPE,
                            text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        assert host.stdout.readline().strip() == "playing"
        assert board.wait_for(lambda: any(board.values_at(time.monotonic())))
        time.sleep(0.5)  # well into the gait, heartbeats flowing
        host.send_signal(signal.SIGKILL)
        killed = time.monotonic()
        host.wait(5)
    finally:
        host.kill()
    assert board.wait_for(lambda: time.monotonic() - killed > 0.4 and not any(board.values_at(time.monotonic())))
    (gone,) = [e for e in board.events if e.word == "disconnect"]
    zeroed = board.zeroed()  # the moment the last coil went to zero, not its last non-zero value
    # On the board's own clock: zero 150-200 ms after the kill (plus the packets on the buses),
    # the heartbeat period short of the deadline; so the deadline did it, not the kill itself.
    assert 0.1 < zeroed.sim - gone.sim < 0.25, "a coil stayed driven after the deadline"
    # On the wall clock the same, but for time a loaded machine took from the simulation
    assert zeroed.t - killed < 0.25 + board.lag_between(killed, zeroed.t + 0.25)


def test_a_dead_link_fails_the_trial_and_the_next_one_reconnects_or_ends_the_run(firmware, board, tmp_path):
    rig_profile(tmp_path, board.port)
    robot = Millirobot(MillirobotConfig(profile=str(tmp_path / "rig.yaml"), steps=2), space=None)
    robot.connect()
    gait = {"B_max": 8.0, "f": 4.0, "alpha1": 30.0, "alpha2": 60.0}
    try:
        robot.coils.request(coil.MSG_GAIT, Gait(12.0, 2.0, 30.0, 60.0, 1000).payload(), coil.MSG_ACK)
        board.process.kill()  # the board is unplugged mid-gait
        board.process.wait(5)
        with pytest.raises(RobotFault, match="coil link"):
            robot.coils.heartbeat()
        replugged = CoilBoard(*firmware, board.port)
        try:
            played = robot.execute(gait, np.random.default_rng(0))  # reopened, so reset, and calibrated again
            assert played.observations["samples"] == pytest.approx(2 * 1200 / 4.0, abs=2)
            assert replugged.last_nonzero() is not None
        finally:
            replugged.stop()
        robot.coils.broken = True  # the next link fault, and now no board at all
        with pytest.raises(GaitctlError, match="is gone") as gone:
            robot.execute(gait, np.random.default_rng(1))
        assert not isinstance(gone.value, RobotFault)  # not retried trial after trial: the run ends
    finally:
        robot.safe_state()
        robot.close()


def test_a_full_run_on_the_rig(board, tmp_path, write):
    """Recipe -> runner -> firmware in simavr -> SyRen bytes, measured by the camera on a video."""
    rig_profile(tmp_path, board.port, video=f"{tmp_path}/clip.avi")  # the profile's camera
    render_video(str(tmp_path / "clip.avi"), np.linspace(0.0, 4 * 0.8, 60))  # 4 steps of 0.8 mm
    recipe = write(f"""
        name: on-the-rig
        seed: 1
        robot: {{kind: millirobot, profile: {tmp_path}/rig.yaml, steps: 4}}
        space:
          dimensions:
            B_max: {{low: 8, high: 12, step: 2, unit: mT}}
            f: {{choices: [4, 8], unit: Hz}}
            alpha1: {{low: 20, high: 40, step: 10, unit: deg}}
            alpha2: {{low: 50, high: 70, step: 10, unit: deg}}
        optimiser: {{kind: random}}
        budget: {{trials: 2}}
    """)
    result = run(load_recipe(recipe), tmp_path / "run")
    assert result.status == "completed", result.reason
    trials = [r for r in read_log(tmp_path / "run" / LOG_NAME).records if r["type"] == "trial"]
    assert [t["status"] for t in trials] == ["completed", "completed"]
    for trial in trials:
        observed = trial["repeats"][0]["observations"]
        assert trial["score"] == pytest.approx(0.8, abs=0.05)  # the camera's stride
        assert observed["samples"] == pytest.approx(4 * 1200 / trial["params"]["f"], abs=2)
        assert observed["current_limited"] is False
        raw = load_raw(tmp_path / "run", trial["repeats"][0])  # what the host commanded, the firmware reported
        assert len(raw["coil_duty"].values) == pytest.approx(observed["samples"], abs=2)
        beats = raw["coil_heartbeats"].values
        assert np.all(np.diff(beats[:, 1]) >= 0) and beats[-1, 1] == observed["samples"]
        assert np.abs(beats[:, 3:9]).max() <= 6.0 / 12.0 + 1 / 127  # within the firmware's current limit
    assert board.all_zero()


def test_rig_check_reads_the_firmware_and_moves_nothing_unless_asked(board, tmp_path):
    render_video(str(tmp_path / "clip.avi"), np.linspace(0.0, 1.0, 10))
    rig_profile(tmp_path, board.port, video=f"{tmp_path}/clip.avi")
    result = CliRunner().invoke(app, ["rig", "check", str(tmp_path / "rig.yaml")])
    assert result.exit_code == 0, result.output
    assert "coil controller firmware 2.1" in result.output and "6 A per coil, 15 mT" in result.output
    assert "the profile states the firmware's limits" in result.output and "nothing was driven" in result.output
    assert board.last_nonzero() is None
    result = CliRunner().invoke(app, ["rig", "check", str(tmp_path / "rig.yaml"), "--actuate"])
    assert result.exit_code == 0, result.output
    assert "played 2 periods at 5 mT" in result.output and board.last_nonzero() is not None
    assert board.all_zero()


def test_rig_check_names_each_disagreement(board, tmp_path):
    rig_profile(tmp_path, board.port, coil_current_a=8.0, field_mt=20.0, video=f"{tmp_path}/x.avi")
    result = CliRunner().invoke(app, ["rig", "check", str(tmp_path / "rig.yaml"), "--actuate"])
    assert result.exit_code == 1
    fails = [line for line in result.output.splitlines() if line.startswith("FAIL")]
    assert len(fails) == 2 and "8 A" in fails[0] and "20 mT" in fails[1]
    assert board.last_nonzero() is None  # --actuate does nothing on a mismatched rig


def test_the_profile_names_the_rigs_tracker_and_a_recipe_refines_it(tmp_path, write):
    profile = tmp_path / "coils.yaml"
    profile.write_text((ROOT / "hardware_profiles" / "millirobot_sim.yaml").read_text()
                       + "tracker: {kind: camera, video: clip.avi, pixel_um: 25.0}\n")
    recipe = textwrap.dedent(f"""
        name: t
        robot: {{kind: millirobot, profile: {profile}}}
        space: {{dimensions: {{B_max: 10, f: 4, alpha1: 30, alpha2: 60}}}}
        optimiser: {{kind: random}}
        budget: {{trials: 1}}
    """)
    tracker = load_recipe(write(recipe)).tracker  # the recipe names none: the rig's
    assert tracker.kind == "camera" and tracker.config.pixel_um == 25.0 and tracker.config.video == "clip.avi"
    refined = load_recipe(write(recipe + "tracker: {kind: camera, pixel_um: 30.0}\n")).tracker.config
    assert refined.pixel_um == 30.0 and refined.video == "clip.avi"
    assert load_recipe(write(recipe + "tracker: {kind: manual}\n")).tracker.kind == "manual"
    profile.write_text(profile.read_text().replace("pixel_um: 25.0", "pixel_um: -2"))
    with pytest.raises(InputError) as bad:
        load_profile(profile)
    assert str(bad.value.problems[0]).startswith(f"{profile}:17") and "pixel_um" in str(bad.value.problems[0])


def test_sigterm_mid_trial_stops_the_coils_through_the_safe_state_not_the_deadline(board, tmp_path, write):
    render_video(str(tmp_path / "clip.avi"), np.linspace(0.0, 4.0, 60))
    rig_profile(tmp_path, board.port, video=f"{tmp_path}/clip.avi")
    recipe = write(f"""
        name: long-trials
        robot: {{kind: millirobot, profile: {tmp_path}/rig.yaml, steps: 40}}
        space: {{dimensions: {{B_max: {{value: 12, unit: mT}}, f: {{value: 2, unit: Hz}},
                               alpha1: {{value: 30, unit: deg}}, alpha2: {{value: 60, unit: deg}}}}}}
        optimiser: {{kind: random}}
        budget: {{trials: 2}}
    """)
    process = subprocess.Popen([sys.executable, "-m", "gaitctl", "run", str(recipe), "--output", str(tmp_path / "run")],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        assert board.wait_for(lambda: any(board.values_at(time.monotonic())), timeout=20)
        time.sleep(0.5)
        process.send_signal(signal.SIGTERM)
        terminated = time.monotonic()
        assert process.wait(20) == 143, process.stderr.read()
    finally:
        process.kill()
    assert board.wait_for(lambda: board.zeroed() is not None)
    zeroed = board.zeroed().t
    assert zeroed - terminated < 0.1 + board.lag_between(terminated, zeroed + 0.25)  # STOP, well before the deadline
    (trial,) = [r for r in read_log(tmp_path / "run" / LOG_NAME).records if r["type"] == "trial"]
    assert trial["status"] == "failed" and trial["cause"] == "aborted"


def test_stop_latches_a_gait_sent_just_before_it_never_plays_until_armed(board, tmp_path):
    controller = CoilController(rig_profile(tmp_path, board.port))
    controller.open()
    try:
        for seq in (90, 91, 92):  # a gait, and right behind it the STOP, in one write each time
            controller.port.write(encode(seq, coil.MSG_GAIT, Gait(12.0, 4.0, 30.0, 60.0, 40).payload())
                                  + bytes([coil.STOP]))
            time.sleep(0.1)
        telemetry = controller.heartbeat()
        assert telemetry.state == coil.STATE_STOPPED and board.last_nonzero() is None
        with pytest.raises(RobotFault, match="not armed"):  # the host knows it is latched
            controller.play(Gait(12.0, 4.0, 30.0, 60.0, 1))
        with pytest.raises(RobotFault, match="refused 'G': stopped"):  # and so does the firmware
            controller.request(coil.MSG_GAIT, Gait(12.0, 4.0, 30.0, 60.0, 1).payload(), coil.MSG_ACK)
        assert board.last_nonzero() is None
        controller.arm()
        assert controller.play(Gait(12.0, 8.0, 30.0, 60.0, 1)).telemetry.state == coil.STATE_DONE
        assert board.last_nonzero() is not None
    finally:
        controller.close()


def test_a_sample_takes_at_most_half_of_its_tick(board, tmp_path):
    """Cycles per sample on the firmware's sample pin, interrupts included: the budget is 50% of
    the 13,333-cycle tick at 1.2 kHz, so a slower build or a division back in the path fails."""
    controller = CoilController(rig_profile(tmp_path, board.port))
    controller.open()
    try:
        controller.play(Gait(15.0, 4.0, -170.0, 150.0, periods=2))  # the widest sweep, the largest field
    finally:
        controller.close()
    loads = board.loads()
    assert sum(n for n, _, _ in loads) >= 500
    assert max(longest for _, longest, _ in loads) <= 16_000_000 / 1200 / 2, loads


def test_a_sweep_past_16_bits_is_refused_by_host_and_firmware(board, tmp_path):
    controller = CoilController(rig_profile(tmp_path, board.port))
    controller.open()
    try:
        with pytest.raises(RobotFault, match="more than 327.67 deg"):
            controller.play(Gait(10.0, 4.0, -170.0, 170.0, 1))
        raw = Gait(10.0, 4.0, 0.0, 0.0, 1).payload()[:4] + (-17000).to_bytes(2, "big", signed=True) \
            + (17000).to_bytes(2, "big", signed=True) + (1).to_bytes(2, "big")
        with pytest.raises(RobotFault, match="value out of range"):
            controller.request(coil.MSG_GAIT, raw, coil.MSG_ACK)
        assert board.last_nonzero() is None
    finally:
        controller.close()


def test_after_a_park_the_next_trial_arms_the_coils_again(board, tmp_path):
    rig_profile(tmp_path, board.port)
    robot = Millirobot(MillirobotConfig(profile=str(tmp_path / "rig.yaml"), steps=2), space=None)
    robot.connect()
    gait = {"B_max": 8.0, "f": 8.0, "alpha1": 30.0, "alpha2": 60.0}
    try:
        robot.execute(gait, np.random.default_rng(0))
        robot.safe_state()  # parked for the operator: STOP, latched in the firmware
        start = len(board.outputs)
        assert robot.execute(gait, np.random.default_rng(1)).observations["samples"] == pytest.approx(300, abs=2)
        assert any(o.value for o in board.outputs[start:])
    finally:
        robot.safe_state()
        robot.close()


def test_a_weak_field_limit_holds_in_the_relaxed_phase_too(board, tmp_path):
    """The waveform relaxes at 4 mT; a profile allowing 1 mT must not see 4 mT there."""
    profile = rig_profile(tmp_path, board.port, field_mt=1.0)
    robot = Millirobot(MillirobotConfig(profile=str(tmp_path / "rig.yaml"), steps=2), space=None)
    robot.connect()
    try:
        robot.execute({"B_max": 10.0, "f": 8.0, "alpha1": 30.0, "alpha2": 60.0}, np.random.default_rng(0))
    finally:
        robot.safe_state()
        robot.close()
    gains = np.linalg.norm(np.linalg.pinv(profile.actuation)[:, 1:], axis=1)  # A per mT in each coil
    allowed = np.round(1.0 * gains / 12.0 * 127) + 1
    assert board.last_nonzero() is not None
    for out in board.outputs:
        assert abs(out.value) <= allowed[out.coil], out


def test_the_estop_input_zeroes_latches_and_rebauds_the_drivers_after_release(board, tmp_path):
    """Every wait is on the board's clock: the re-bauding comes SYREN_POWER_UP_MS of board time
    after the release, which a loaded machine can stretch to a minute of wall time."""
    controller = CoilController(rig_profile(tmp_path, board.port))
    controller.open()

    def powered_and_bauded():
        """The drivers' last return of supply, and the bauding bytes they got after it."""
        events = list(board.events)
        power = max(i for i, e in enumerate(events) if e.word == "power" and e.rest == ["1"])
        return events[power], [e for e in events[power:] if e.word == "baud"]

    try:
        controller.request(coil.MSG_GAIT, Gait(12.0, 2.0, 30.0, 60.0, 100).payload(), coil.MSG_ACK)
        assert board.until(lambda: any(board.values_at(float("inf"))), board_s=1.0)
        board.command("estop 1")
        assert board.until(lambda: controller.heartbeat().state == coil.STATE_ESTOP, board_s=1.0)
        assert controller.heartbeat().duty == (0,) * 6
        with pytest.raises(RobotLost, match="the e-stop was pressed: the coils are zeroed; release it"):
            controller.arm()  # the operator's: never a fault a run would retry, arming by itself
        board.command("estop 0")  # the drivers' supply returns: they start deaf, then need bauding
        assert board.until(lambda: len(powered_and_bauded()[1]) == 3, board_s=5.0)
        power, bauded = powered_and_bauded()
        assert all(e.sim - power.sim >= 2.0 for e in bauded)  # after SYREN_POWER_UP_MS, on the board's clock
        assert board.until(lambda: controller.heartbeat().state == coil.STATE_STOPPED, board_s=1.0)  # still latched
        board.clock()  # every output line so far has been read
        assert not any(board.values_at(float("inf")))
        controller.arm()
        before = len(board.outputs)
        controller.play(Gait(12.0, 8.0, 30.0, 60.0, 1))
        board.clock()  # and every line the harness printed while the gait played
        assert any(o.value for o in board.outputs[before:])  # the re-bauded drivers drive again
    finally:
        controller.close()


def test_a_coil_past_its_heat_budget_zeroes_every_coil_and_stays_latched(board, tmp_path):
    controller = CoilController(rig_profile(tmp_path, board.port, coil_heat_a2s=2, coil_continuous_a=0.5))
    controller.open()
    try:
        with pytest.raises(RobotFault, match="heat budget"):
            controller.play(Gait(15.0, 2.0, 0.0, 0.0, 40))
        assert board.all_zero() and controller.heartbeat().state == coil.STATE_HOT
        with pytest.raises(RobotFault, match="let it cool"):
            controller.arm()
    finally:
        controller.close()


def test_a_board_that_resets_itself_mid_trial_fails_the_trial_with_the_reason(board, tmp_path):
    controller = CoilController(rig_profile(tmp_path, board.port))
    controller.open()
    try:
        controller.request(coil.MSG_GAIT, Gait(12.0, 2.0, 30.0, 60.0, 20).payload(), coil.MSG_ACK)
        assert board.wait_for(lambda: any(board.values_at(time.monotonic())))
        board.command("reset")  # a watchdog or brown-out reset, the port left open
        with pytest.raises(RobotFault, match="restarted"):
            while True:  # heartbeats, as during a trial, until the board's own banner comes
                try:
                    controller.heartbeat()
                except RobotFault as fault:
                    if "no reply" not in str(fault):  # lost while the board was in its bootloader
                        raise
        assert controller.broken  # so the robot reconnects, calibrating and arming again
    finally:
        controller.close()


def test_the_banner_says_when_the_bootloader_hid_the_reset_cause():
    fields = dict(protocol=2, major=2, minor=1, coils=6, first_address=128, sample_rate_hz=1200, coil_limit_ma=6000,
                  full_scale_ma=12000, field_limit_ut=15000, max_frequency_mhz=40000, deadline_ms=200,
                  continuous_ma=3000, heat_a2s=300)
    assert coil.Banner(**fields, reset_cause=coil.WATCHDOG_RESET).watchdog_reset
    assert coil.Banner(**fields, reset_cause=0x02).as_dict()["reset_cause"] == "reset pin"
    unknown = coil.Banner(**fields, reset_cause=coil.RESET_CAUSE_UNKNOWN | coil.WATCHDOG_RESET)
    assert not unknown.reset_cause_known and not unknown.watchdog_reset
    assert unknown.as_dict()["last_reset_by_watchdog"] is None
    marked = coil.Banner(**fields, reset_cause=coil.RESET_CAUSE_UNKNOWN | coil.RESET_CAUSE_WATCHDOG)
    assert marked.watchdog_reset and marked.as_dict()["reset_cause"] == "watchdog"  # the mark, whatever MCUSR said


@pytest.mark.parametrize("bootloader", ["stk500v2", "none"])
def test_a_hung_firmware_is_reset_by_its_watchdog_and_its_next_banner_says_so(firmware, tmp_path, bootloader):
    """stk500v2: the firmware ignores MCUSR, as the stock Mega's bootloader clears it; only the
    mark the watchdog's interrupt leaves in RAM can say what happened. none: MCUSR says so too."""
    elf = build_with_test_hooks(tmp_path / "hooks", bootloader)
    board = CoilBoard(elf, firmware[1], tmp_path / "ttyACM0")
    # Not knowing why it reset, the stk500v2 build waits SYREN_POWER_UP_MS of board time for the
    # drivers after each open: a loaded machine stretches that past any profile's boot timeout
    # (at most 30 s), so here the host waits as long as a live board takes.
    profile = rig_profile(tmp_path, board.port).model_copy(update={"boot_timeout_s": 600.0})
    controller = CoilController(profile)
    try:
        assert not controller.open().watchdog_reset  # opening the port reset the board by its reset pin
        controller.request(coil.MSG_GAIT, Gait(12.0, 2.0, 30.0, 60.0, 20).payload(), coil.MSG_ACK)
        assert board.until(lambda: any(board.values_at(float("inf"))), board_s=1.0)
        controller._send(MSG_TEST_HANG)  # the main loop never resets the watchdog again
        hung = board.clock()
        with pytest.raises(RobotLost, match=r"restarted by its watchdog \(the firmware hung\)"):
            # heartbeats, as during a trial, until the board's own banner comes; the watchdog needs
            # 0.26 s of the board's time, however long the machine takes to simulate it
            while board.clock() - hung < 5.0:
                try:
                    controller.heartbeat()
                except RobotFault as fault:
                    if "no reply" not in str(fault):
                        raise
        assert controller.reset.watchdog_reset and controller.reset.as_dict()["reset_cause"] == "watchdog"
        assert bool(controller.reset.reset_cause & coil.WATCHDOG_RESET) == (bootloader == "none")  # MCUSR's word
        board.clock()  # every output line so far has been read
        assert not any(board.values_at(float("inf")))
        controller.close()
        # the board resets when the port opens again only if the harness saw it closed first
        assert board.until(lambda: [e.word for e in board.events if e.word in ("connect", "disconnect")][-1]
                           == "disconnect", board_s=1.0)
        controller = CoilController(profile)
        assert not controller.open().watchdog_reset  # the mark was read once and cleared
    finally:
        controller.close()
        board.stop()


def test_rig_calibrate_fits_the_actuation_matrix_and_the_camera_scale_into_the_profile(board, tmp_path):
    import cv2

    frame = np.full((480, 640, 3), 220, dtype=np.uint8)
    frame[100:300, 200:400] = 20  # a 5.4 mm square target seen at 27 um per pixel: 200 px a side
    writer = cv2.VideoWriter(str(tmp_path / "target.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10, (640, 480))
    writer.write(frame)
    writer.release()
    rig_profile(tmp_path, board.port, video=f"{tmp_path}/target.avi", pixel_um=99.0)
    path = tmp_path / "rig.yaml"
    truth = np.array([[1.50, 1.55, 0.05, -0.03, 0.02, 0.01],
                      [0.03, -0.02, 1.80, 1.75, 0.02, -0.02],
                      [0.02, 0.01, -0.01, 0.04, 1.40, 1.45]])
    background = np.array([0.02, -0.04, 0.05])  # the Earth's field, in mT
    noise = np.random.default_rng(3)
    answers = []
    for k in range(6):
        for current in (1.5, -1.5):
            field = truth[:, k] * current + background + noise.normal(0, 0.002, 3)
            answers += ["", " ".join(f"{v:.4f}" for v in field)]
    answers.insert(1, "12 mT")  # a typo is asked again, not taken
    result = CliRunner().invoke(app, ["rig", "calibrate", str(path), "--current", "1.5", "--levels", "2",
                                      "--hold", "0.5", "--camera-target-mm", "5.4"], input="\n".join(answers) + "\n")
    assert result.exit_code == 0, result.output
    assert "expected three numbers" in result.output and "camera: 27 um per pixel" in result.output
    written = load_profile(path, CoilProfile)
    assert np.allclose(written.actuation, truth, atol=0.01)
    assert written.tracker["pixel_um"] == pytest.approx(27.0, abs=0.2)
    assert "# fitted by gaitctl rig calibrate at 1.5 A" in path.read_text()
    assert "# field (mT) at the workspace centre" in path.read_text()  # the profile's own comments stay
    for k in range(6):  # each coil was driven alone, at 1.5 A as a duty
        assert max(abs(o.value) for o in board.outputs if o.coil == k) == round(1.5 / 12 * 127)
    assert board.all_zero()
