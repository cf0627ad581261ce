"""The soft arm's valve board against its real firmware, built with avr-gcc and run in simavr:
the host driver opens the board's pty exactly like /dev/ttyACM0, and the assertions read the
valves as the pins switch them and the pressures of the harness's pneumatic model."""

from __future__ import annotations

import os
import pty
import random
import re
import struct
import time

import numpy as np
import pytest
from coilboard import CoilBoard
from coilboard import build as build_coil_board
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from valveboard import FIRMWARE, ValveRig, build, killed_host

from gaitctl.core.errors import GaitctlError, RobotFault
from gaitctl.rigs import valve_board
from gaitctl.rigs.pressure import PressureSafety
from gaitctl.rigs.valve_board import (
    Deframer,
    Frame,
    Telemetry,
    ValveBoard,
    ValveBoardOptions,
    encode,
)

MSG_TEST_HANG = ord("X")  # valve_controller.c, in TEST_HOOKS builds only
REPLY_TIMEOUT_S = 2.0  # a simulation on a shared machine may stall; 0.1 s on the real board
HYSTERESIS_KPA, OVERSHOOT_KPA = 1.0, 4.0  # config.h's band; docs/rigs.md's bound on the overshoot
FUZZ = settings(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def defines(header: str) -> dict[str, str]:
    """The #defines of one of the firmware's headers, and of the shared ones it includes (firmware/common/)."""
    text = (FIRMWARE / header).read_text()
    for included in re.findall(r'^#include "(\w+\.h)"', text, re.MULTILINE):
        text += (FIRMWARE.parent / "common" / included).read_text()
    return {m[1]: m[2] for m in re.finditer(r"^#define (\w+) ([^\s/]+)", text, re.MULTILINE)}


def test_the_host_speaks_the_firmware_protocol_word_for_word():
    names = defines("protocol.h")
    assert len(names) > 30
    for name, value in names.items():
        if name == "VALVE_PROTOCOL_H":
            continue
        expected = ord(value[1]) if value.startswith("'") else int(value, 0)
        assert getattr(valve_board, name) == expected, name


def test_frames_survive_stuffing_and_corruption_is_rejected():
    payload = bytes([valve_board.FLAG, valve_board.ESC, valve_board.STOP, 0, 255])
    wire = encode(7, valve_board.MSG_TELEMETRY, payload)
    assert valve_board.STOP not in wire and valve_board.FLAG not in wire[1:-1]
    deframer = Deframer()
    assert deframer.feed(b"\x00junk" + wire) == [Frame(7, valve_board.MSG_TELEMETRY, payload)]
    assert deframer.rejected == 1  # the junk before the first FLAG
    broken = bytearray(wire)
    broken[3] ^= 0x01
    assert deframer.feed(bytes(broken)) == [] and deframer.rejected == 2


FRAMES = st.builds(lambda seq, kind, payload: encode(seq, kind, payload), st.integers(0, 255),
                   st.sampled_from(b"BATFEQRSH"), st.binary(max_size=valve_board.MAX_PAYLOAD))


@given(st.lists(st.one_of(FRAMES, st.binary(max_size=80)), max_size=20))
@settings(FUZZ, max_examples=300)
def test_the_host_parser_drops_any_garbage_and_keeps_every_whole_frame(chunks):
    """Junk and frames interleaved, a FLAG before each: every frame comes out whole and in order,
    nothing raises, and a payload of the wrong size parses as nothing rather than a crash."""
    deframer = Deframer()
    out = []
    for chunk in chunks:
        out += deframer.feed(bytes([valve_board.FLAG]) + chunk)
    for frame in out:
        Telemetry.parse(frame.payload), valve_board.Banner.parse(frame.payload)
    sent = [Deframer().feed(c)[0] for c in chunks if c[:1] == bytes([valve_board.FLAG])]
    found = iter(out)
    assert all(frame in found for frame in sent)  # a subsequence: none lost, none reordered


def test_the_host_parser_stays_bounded_without_a_flag():
    deframer = Deframer()
    assert deframer.feed(bytes(range(1, 120)) * 1000) == [] and len(deframer.buffer) <= valve_board.MAX_PAYLOAD + 5
    assert deframer.feed(bytes([valve_board.FLAG])) == [] and deframer.rejected == 1


def test_options_are_a_located_model():
    with pytest.raises(Exception, match="max_kpa"):
        ValveBoardOptions(port="/dev/null", max_kpa=150)
    with pytest.raises(Exception, match="(?i)extra"):
        ValveBoardOptions(port="/dev/null", baudrate=9600)


# -- missing and wrong boards -------------------------------------------------------------------

def test_a_port_that_does_not_exist_is_named():
    with pytest.raises(GaitctlError, match="cannot open the valve board at /nonexistent/ttyACM7"):
        ValveBoard(ValveBoardOptions(port="/nonexistent/ttyACM7")).open()


def test_a_port_where_nothing_answers_is_named_and_says_so():
    master, slave = pty.openpty()  # a serial port with nothing behind it
    path = os.ttyname(slave)
    try:
        board = ValveBoard(ValveBoardOptions(port=path, boot_timeout_s=0.6))
        with pytest.raises(GaitctlError, match=rf"no valve board banner from {path} within 0.6 s; what answered: nothing"):
            board.open()
        assert board.port is None
    finally:
        os.close(master), os.close(slave)


def test_another_firmware_answering_is_refused_naming_the_port(tmp_path):
    coil = CoilBoard(*build_coil_board(tmp_path / "coil"), tmp_path / "ttyACM0")
    try:
        board = ValveBoard(ValveBoardOptions(port=coil.port, boot_timeout_s=6.0, read_timeout_s=REPLY_TIMEOUT_S))
        with pytest.raises(GaitctlError, match=rf"from {coil.port} .* a banner of 22 bytes, not a valve board's 15"):
            board.open()
    finally:
        coil.stop()


# -- hardware in the loop -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def firmware(tmp_path_factory):
    return build(tmp_path_factory.mktemp("valve-firmware"))


@pytest.fixture
def rig(firmware, tmp_path):
    rig = ValveRig(*firmware, tmp_path / "ttyACM0")
    yield rig
    rig.stop()


def options(rig: ValveRig, **changes) -> ValveBoardOptions:
    return ValveBoardOptions(port=rig.port, read_timeout_s=REPLY_TIMEOUT_S, **changes)


def opened(rig: ValveRig, **changes) -> ValveBoard:
    board = ValveBoard(options(rig, **changes))
    board.open()
    return board


def stream(board: ValveBoard, kpa, samples: int) -> None:
    """`samples` SET frames, one per 10 ms of wall time (the robot's pace)."""
    t = time.monotonic()
    for _ in range(samples):
        board.command(kpa)
        t += 0.01
        time.sleep(max(0.0, t - time.monotonic()))


def stream_until(rig: ValveRig, board: ValveBoard, kpa, predicate, board_s: float) -> bool:
    """Setpoints streamed until predicate() holds, at most `board_s` of the board's time."""
    start = rig.clock()
    while True:
        stream(board, kpa, 5)
        now = rig.clock()
        if predicate():
            return True
        if now - start > board_s:
            return False


def test_open_reads_the_banner_and_refuses_other_limits(rig):
    board = opened(rig)
    try:
        info = board.describe()
        assert info["max_kpa"] == 90.0 and info["over_pressure_kpa"] == 100.0 and info["host_deadline_ms"] == 100
        assert info["sample_rate_hz"] >= 500
        assert any(e.word == "reset" for e in rig.events)  # opening the port reset the board
        assert rig.now().vented and not rig.ever_filled()  # it boots vented
        with pytest.raises(GaitctlError, match="cannot open"):
            ValveBoard(options(rig)).open()  # exclusive
    finally:
        board.close()
    with pytest.raises(GaitctlError, match=rf"(?s)valve board at {rig.port} .* clamps every setpoint at 90 kPa but "
                                           "the profile's max_kpa is 80 kPa"):
        opened(rig, max_kpa=80)


def test_opening_a_board_the_port_did_not_reset_vents_it_first(firmware, tmp_path):
    """A board whose reset-enable trace is cut (or behind a bridge that drops DTR) keeps what it
    held when its host's link dropped without a STOP; the next host's open vents it, confirmed."""
    rig = ValveRig(*firmware, tmp_path / "ttyACM0", auto_reset=False)
    try:
        first = opened(rig)
        first.arm()
        assert stream_until(rig, first, np.full(6, 40.0), lambda: min(rig.latest_pressures()) > 30.0, board_s=2.0)
        first.port.close()  # the link drops: no STOP reaches the board
        first.port = None
        second = opened(rig)
        try:
            assert not any(e.word == "reset" for e in rig.events)  # nothing reset it
            rig.clock()  # every line the harness printed so far is read
            assert rig.now().vented and second.telemetry.vented and not second.armed
        finally:
            second.close()
    finally:
        rig.stop()


TARGETS = np.array([20.0, 40.0, 60.0, 80.0, 90.0, 10.0])


def test_setpoints_are_tracked_within_the_band(rig):
    """Every chamber inside setpoint +- (band + overshoot) within 0.5 s of the board's time of its
    first SET, and the firmware's measurement agrees with the model's pressure."""
    board = opened(rig)
    try:
        board.arm()
        start = rig.clock()

        def tracked():
            late = [p for sim, p in rig.pressures if sim > start + 0.5]
            return len(late) > 20 and np.all(np.abs(np.array(late) - TARGETS) <= HYSTERESIS_KPA + OVERSHOOT_KPA)

        assert stream_until(rig, board, TARGETS, tracked, board_s=3.0), rig.pressures[-5:]
        assert np.all(np.abs(board.read() - rig.latest_pressures()) <= 1.0)  # measured through the ADC
        assert 0 < board.round_trip_s < REPLY_TIMEOUT_S
    finally:
        board.close()
    rig.clock()  # every valve line so far has been read
    assert rig.now().vented


def raw_set(board: ValveBoard, dkpa) -> Telemetry:
    """A SET frame straight to the firmware, past every host-side check."""
    payload = struct.pack(">6H", *dkpa)
    return board._telemetry(board.request(valve_board.MSG_SET, payload, valve_board.MSG_TELEMETRY))


def test_the_firmware_clamps_setpoints_past_its_limit(rig):
    board = opened(rig)
    try:
        board.arm()
        with pytest.raises(RobotFault, match="outside 0-90 kPa"):
            board.command(np.full(6, 95.0))  # the host refuses to send it ...
        t = time.monotonic() + 1.5
        frames = 0
        while time.monotonic() < t:  # ... the firmware clamps it when it comes anyway
            telemetry = raw_set(board, [65535, 901, 1000, 2000, 900, 0])
            frames += 1
            time.sleep(0.01)
        assert telemetry.state == valve_board.STATE_ACTIVE and telemetry.clamped == 4 * frames
        peaks = rig.peak()
        assert max(peaks) <= 90.0 + OVERSHOOT_KPA and min(peaks[:5]) > 85.0, peaks  # reached 90, never past
    finally:
        board.close()


def test_stop_vents_every_chamber_and_latches_until_armed(rig):
    board = opened(rig)
    try:
        board.arm()
        assert stream_until(rig, board, TARGETS, lambda: min(rig.latest_pressures()) > 5.0, board_s=2.0)
        board.port.write(bytes([valve_board.STOP]))
        stopped = rig.clock()
        assert rig.until(lambda: rig.vented_since() is not None, board_s=0.5)
        assert rig.vented_since().sim - stopped < 0.005  # the receive interrupt, not a sample later
        before = len(rig.valves)
        telemetry = raw_set(board, [500] * 6)  # latched: not taken
        assert telemetry.state == valve_board.STATE_VENTED and telemetry.reason == valve_board.REASON_STOP
        assert telemetry.vented
        with pytest.raises(RobotFault, match="vented every chamber: the STOP byte"):
            board.command(TARGETS)  # the STOP went around the driver: it learns of it from the reply
        with pytest.raises(RobotFault, match="not armed"):
            board.command(TARGETS)  # and sends nothing more until armed
        stream_frames = time.monotonic() + 0.3
        while time.monotonic() < stream_frames:
            raw_set(board, [500] * 6)
        assert not rig.ever_filled(before)
        board.arm()
        assert stream_until(rig, board, TARGETS, lambda: rig.ever_filled(before), board_s=1.0)
    finally:
        board.close()


def test_host_silence_vents_after_the_deadline_on_the_boards_clock(rig):
    board = opened(rig)
    try:
        board.arm()
        assert stream_until(rig, board, TARGETS, lambda: rig.ever_filled(), board_s=1.0)
        before = rig.clock()
        board.command(TARGETS)  # the last SET
        after = rig.clock()
        assert rig.until(lambda: rig.vented_since() is not None, board_s=1.0)
        vented = rig.vented_since().sim
        assert vented - after <= 0.100 + 0.006  # the deadline, plus up to a sample and a scan
        assert vented - before >= 0.100 - 0.004  # and not earlier: the deadline did it
        with pytest.raises(RobotFault, match="vented every chamber: the host fell silent"):
            board.armed = True  # as if the host had not yet seen the latch
            board.command(TARGETS)
    finally:
        board.close()


def test_over_pressure_in_one_chamber_vents_them_all_and_arm_waits_for_it_to_fall(rig):
    board = opened(rig)
    try:
        board.arm()
        assert stream_until(rig, board, np.full(6, 50.0), lambda: min(rig.latest_pressures()) > 48.0, board_s=2.0)
        rig.command("leak 2")  # its fill valve sticks open: the vent cannot hold it below 107 kPa
        with pytest.raises(RobotFault, match=r"over-pressure \(chamber 3\)"):
            stream(board, np.full(6, 50.0), 300)
        rig.clock()  # every line the harness printed so far has been read
        vented = rig.vented_since()
        assert vented is not None
        # the model's next 10 ms sample, once the harness has printed it
        assert rig.until(lambda: rig.pressures[-1][0] >= vented.sim, board_s=0.1)
        at_vent = next(p for sim, p in rig.pressures if sim >= vented.sim)  # at most 10 ms later
        assert 99.5 <= at_vent[2] <= 102.5  # tripped as it crossed 100 kPa (it rises 1 kPa in 10 ms)
        assert all(p < 60.0 for k, p in enumerate(at_vent) if k != 2)
        assert board.telemetry.chamber == 2 and board.telemetry.reason == valve_board.REASON_OVER_PRESSURE
        with pytest.raises(RobotFault, match="still above the over-pressure limit"):
            board.arm()
        rig.command("leak off")
        assert rig.until(lambda: rig.latest_pressures()[2] < 95.0, board_s=2.0)
        board.arm()
    finally:
        board.close()


def test_a_disconnected_sensor_vents_every_chamber_and_blocks_arming(rig):
    board = opened(rig)
    try:
        board.arm()
        assert stream_until(rig, board, TARGETS, lambda: rig.ever_filled(), board_s=1.0)
        rig.command("sensor 4 off")
        with pytest.raises(RobotFault, match=r"sensor reading out of its range \(disconnected\?\) \(chamber 5\)"):
            stream(board, TARGETS, 300)
        rig.clock()  # every valve line so far has been read
        assert rig.vented_since() is not None and board.telemetry.sensor_faults == 1 << 4
        with pytest.raises(RobotFault, match="refused 'R': a sensor reads out of its range"):
            board.arm()
        rig.command("sensor 4 on")
        assert rig.until(lambda: board.refresh().sensor_faults == 0, board_s=1.0)
        board.arm()
    finally:
        board.close()


def test_a_frame_with_a_bad_crc_is_answered_and_never_acted_on(rig):
    board = opened(rig)
    try:
        board.arm()
        dropped = board.refresh().bad_frames  # a query cut by the boot may have been one
        wire = bytearray(encode(9, valve_board.MSG_SET, struct.pack(">6H", *[800] * 6)))
        wire[5] ^= 0x01  # one setpoint's byte
        t = time.monotonic() + 0.3
        errors = 0
        while time.monotonic() < t:
            board.port.write(bytes(wire))
            reply = board._receive(lambda f: f.seq == 9, time.monotonic() + REPLY_TIMEOUT_S)
            assert reply.kind == valve_board.MSG_ERROR and reply.payload == bytes([0, valve_board.ERR_CRC])
            errors += 1
            board.refresh()  # a valid frame keeps the host alive
        assert board.telemetry.bad_frames - dropped == errors and board.telemetry.state == valve_board.STATE_ACTIVE
        assert not rig.ever_filled()
    finally:
        board.close()


@given(st.lists(st.one_of(
    st.binary(min_size=1, max_size=60).map(lambda b: bytes(c for c in b if c != valve_board.STOP)),
    st.builds(lambda seq, i, bit: (seq, i, bit), st.integers(1, 255), st.integers(1, 17), st.integers(0, 7))),
    min_size=1, max_size=12))
@settings(FUZZ, max_examples=15)
def test_the_firmware_parser_survives_malformed_frames_and_acts_on_none(fuzz_board, chunks):
    """Junk, and SET frames with one bit flipped, between valid READs: the firmware stays armed
    and answering, counts what it dropped, and never opens a fill valve for any of it."""
    rig, board = fuzz_board
    before = len(rig.valves)
    counted = board.refresh().bad_frames
    corrupted = 0
    for chunk in chunks:
        if isinstance(chunk, tuple):
            seq, i, bit = chunk
            wire = bytearray(encode(seq, valve_board.MSG_SET, struct.pack(">6H", *[700] * 6)))
            i = min(i, len(wire) - 2)
            flipped = wire[i] ^ (1 << bit)
            if flipped in (valve_board.FLAG, valve_board.ESC, valve_board.STOP) or wire[i] == valve_board.ESC:
                continue
            wire[i] = flipped
            chunk = bytes(wire)
            corrupted += 1
        board.port.write(chunk + bytes([valve_board.FLAG]))
        seq = board._send(valve_board.MSG_READ)  # the junk's own error replies may carry any seq: skip them
        reply = board._receive(lambda f, seq=seq: f.seq == seq and f.kind == valve_board.MSG_TELEMETRY,
                               time.monotonic() + REPLY_TIMEOUT_S)
        telemetry = board._telemetry(reply.payload)
        assert telemetry.state == valve_board.STATE_ACTIVE, telemetry.why
    assert telemetry.bad_frames - counted >= corrupted
    assert not rig.ever_filled(before)


@pytest.fixture(scope="module")
def fuzz_board(firmware, tmp_path_factory):
    rig = ValveRig(*firmware, tmp_path_factory.mktemp("fuzz") / "tty")
    board = ValveBoard(options(rig))
    board.open()
    board.arm()
    yield rig, board
    board.close()
    rig.stop()


def test_a_hung_firmware_vents_by_its_watchdog_and_says_so_after_the_reset(tmp_path):
    rig = ValveRig(*build(tmp_path / "hooks", test_hooks=True), tmp_path / "tty")
    board = opened(rig)
    try:
        board.arm()
        assert stream_until(rig, board, TARGETS, lambda: rig.ever_filled(), board_s=1.0)
        board.command(TARGETS)
        board.port.write(encode(200, MSG_TEST_HANG))
        hung = rig.clock()
        assert rig.until(lambda: rig.vented_since() is not None, board_s=1.0)
        # the watchdog's interrupt (about 64 ms), before the host deadline (100 ms) could
        assert rig.vented_since().sim - hung < 0.090
        with pytest.raises(RobotFault, match=r"restarted \(its watchdog\)"):
            # READs until the board's own banner comes: the reset needs about 0.13 s of the board's
            # time, however long a busy-looping simulation takes to run it
            while rig.clock() - hung < 5.0:
                try:
                    board.refresh()
                except RobotFault as fault:
                    if "no reply" not in str(fault):
                        raise
        assert board.broken and board.reset.watchdog_reset and board.reset.as_dict()["reset_cause"] == "watchdog"
        rig.clock()  # every valve line so far has been read
        assert rig.now().vented
        board.close()
        # the board resets when the port opens again only if the harness saw it closed first
        assert rig.until(lambda: [e.word for e in rig.events if e.word in ("connect", "disconnect")][-1]
                         == "disconnect", board_s=1.0)
        board = opened(rig)
        assert not board.banner.watchdog_reset  # the mark was read once and cleared
        assert board.refresh().vented and board.telemetry.reason == valve_board.REASON_BOOT
    finally:
        board.close()
        rig.stop()


def test_a_dead_link_is_a_robot_fault_and_marks_the_link_broken(rig):
    board = opened(rig)
    try:
        board.arm()
        stream(board, TARGETS, 5)
        rig.process.kill()  # the board is unplugged
        rig.process.wait(5)
        with pytest.raises(RobotFault, match="valve link"):
            stream(board, TARGETS, 50)
        assert board.broken
    finally:
        board.close()


def test_the_safety_layer_and_the_driver_together_put_nothing_past_the_limit_on_the_wire(rig):
    board = opened(rig)
    sent = []
    write = board.port.write
    board.port.write = lambda data: (sent.append(bytes(data)), write(data))[1]
    safety = PressureSafety(max_kpa=90.0, slew_kpa_per_s=2000.0, rate_hz=100.0)
    try:
        board.arm()
        for wanted in ([1e9] * 6, [float("nan")] * 6, [-5.0, 200.0, float("inf"), 90.1, 89.9, 45.0]):
            for _ in range(20):
                board.command(safety.limit(wanted))
    finally:
        board.close()
    frames = [f for chunk in sent for f in Deframer().feed(chunk) if f.kind == valve_board.MSG_SET]
    values = np.array([struct.unpack(">6H", f.payload) for f in frames])
    assert len(frames) == 60 and values.max() == 900 and values.min() == 0


def test_host_killed_at_a_random_moment_vents_every_chamber_within_the_deadline(rig):
    """Three SIGKILLs of a streaming host; board time from the host's last byte to every chamber
    venting (benchmarks/bench_valve_safety.py does twenty)."""
    chooser = random.Random(1)
    for _ in range(3):
        gone, vented, _ = killed_host(rig, chooser)
        # the deadline counts from the last whole frame, which ends with the host's last byte
        assert vented - gone >= 0.100 - 1e-4, "the chambers vented before the host-silence deadline"
        assert vented - gone <= 0.100 + 0.006, "a chamber stayed pressurised past the deadline"
