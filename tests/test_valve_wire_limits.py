"""Property: whatever setpoints are asked for, no chamber of the soft arm's valve board goes past
MAX_KPA beyond the controller's stated overshoot, and no setpoint past it reaches the wire.
Checked on the SET frames the host writes and on the pneumatic model's pressures, with the real
firmware in simavr: once through the host's choke point (PressureSafety, then ValveBoard), and
once with raw frames straight to the firmware, past every host-side check."""

from __future__ import annotations

import struct
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from valveboard import ValveRig, build

from gaitctl.rigs import valve_board
from gaitctl.rigs.pressure import PressureSafety
from gaitctl.rigs.valve_board import Deframer, ValveBoard, ValveBoardOptions

MAX_KPA, OVERSHOOT_KPA = 90.0, 4.0  # config.h; docs/rigs.md: band + the fastest fill over one sample and scan
ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)
PROPERTY = settings(deadline=None, derandomize=True, database=None, max_examples=10,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
# Each example vents the arm and streams up to 0.4 s of setpoints to the simulated board: the
# suite runs the extreme examples and three drawn; -m slow draws ten.
FAST = settings(PROPERTY, max_examples=3)
SUPPLY = st.sampled_from([150, 400])  # the regulated supply, and a regulator failed open


@pytest.fixture(scope="module")
def wire(tmp_path_factory):
    """One simulated board and one open driver for all examples, its writes recorded."""
    rig = ValveRig(*build(tmp_path_factory.mktemp("valve-firmware")), tmp_path_factory.mktemp("wire") / "tty")
    board = ValveBoard(ValveBoardOptions(port=rig.port, read_timeout_s=2.0))
    board.open()
    sent: list[bytes] = []
    write = board.port.write
    board.port.write = lambda data: (sent.append(bytes(data)), write(data))[1]
    yield rig, board, sent
    board.close()
    rig.stop()


def paced(samples, send) -> None:
    t = time.monotonic()
    for sample in samples:
        send(sample)
        t += 0.01
        time.sleep(max(0.0, t - time.monotonic()))


def set_frames(chunks: list[bytes]) -> np.ndarray:
    deframer = Deframer()
    frames = [f for chunk in chunks for f in deframer.feed(chunk) if f.kind == valve_board.MSG_SET]
    return np.array([struct.unpack(">6H", f.payload) for f in frames]).reshape(-1, 6)


def start(rig: ValveRig, board: ValveBoard, supply: int) -> None:
    rig.command(f"supply {supply}")
    board.vent()  # each example from a vented arm, so one example's pressure is not the next one's
    assert rig.until(lambda: max(rig.latest_pressures()) < 5.0, board_s=5.0)
    rig.peak()  # the peaks from here on
    board.arm()


SAFETY_EXAMPLES = (st.lists(st.lists(ANY_FLOAT, min_size=6, max_size=6), min_size=1, max_size=40),
                   st.floats(50, 5000), SUPPLY)


def through_the_safety_layer(wire, wanted, slew, supply) -> None:
    rig, board, sent = wire
    start(rig, board, supply)
    safety = PressureSafety(MAX_KPA, slew, rate_hz=100.0)
    first = len(sent)
    paced(wanted, lambda kpa: board.command(safety.limit(kpa)))
    values = set_frames(sent[first:])
    assert len(values) == len(wanted) and values.min() >= 0 and values.max() <= 10 * MAX_KPA
    assert max(rig.peak()) <= MAX_KPA + OVERSHOOT_KPA


@given(*SAFETY_EXAMPLES)
@example([[1e9] * 6] * 40, 5000.0, 400)
@example([[90.0, 89.9, float("nan"), -1.0, float("inf"), 1e300]] * 40, 2000.0, 150)
@FAST
def test_through_the_safety_layer_no_setpoint_past_the_limit_reaches_the_wire(wire, wanted, slew, supply):
    through_the_safety_layer(wire, wanted, slew, supply)


@pytest.mark.slow
@given(*SAFETY_EXAMPLES)
@PROPERTY
def test_through_the_safety_layer_no_drawn_setpoint_past_the_limit_reaches_the_wire(wire, wanted, slew, supply):
    through_the_safety_layer(wire, wanted, slew, supply)


FIRMWARE_EXAMPLES = (st.lists(st.lists(st.integers(0, 65535), min_size=6, max_size=6), min_size=1, max_size=40),
                     SUPPLY)


def the_firmware_alone(wire, raw, supply) -> None:
    rig, board, _ = wire
    start(rig, board, supply)
    clamped = board.refresh().clamped

    def send(dkpa):
        payload = struct.pack(">6H", *dkpa)
        board._telemetry(board.request(valve_board.MSG_SET, payload, valve_board.MSG_TELEMETRY))

    paced(raw, send)
    assert board.telemetry.state == valve_board.STATE_ACTIVE, board.telemetry.why
    assert board.telemetry.clamped - clamped == sum(v > 10 * MAX_KPA for sample in raw for v in sample)
    peaks = rig.peak()
    assert max(peaks) <= MAX_KPA + OVERSHOOT_KPA, peaks
    if len(raw) == 40 and min(raw[0]) == 65535:
        assert min(peaks) >= MAX_KPA - 1.0  # it did fill to the limit


@given(*FIRMWARE_EXAMPLES)
@example([[65535] * 6] * 40, 400)
@example([[901, 900, 899, 1000, 32768, 0]] * 40, 150)
@FAST
def test_the_firmware_alone_keeps_every_chamber_within_its_limit(wire, raw, supply):
    the_firmware_alone(wire, raw, supply)


@pytest.mark.slow
@given(*FIRMWARE_EXAMPLES)
@PROPERTY
def test_the_firmware_alone_keeps_every_drawn_chamber_within_its_limit(wire, raw, supply):
    the_firmware_alone(wire, raw, supply)
