"""The BNO055 driver against the emulated chip on a pty: its UART protocol, units, axes and faults."""

import math
import os
import select
import time
import tty

import pytest
import serial
from hypothesis import given, settings
from hypothesis import strategies as st
from test_maestro import Listener, eventually

from gaitctl.core.errors import GaitctlError, RobotFault
from gaitctl.rigs.bno055 import (
    AXIS_MAP_CONFIG,
    BNO055,
    CHIP_ID,
    OPR_MODE,
    PAGE_ID,
    UNIT_SEL,
)
from gaitctl.rigs.bno055_emulator import BNO055Emulator

# Replies from a Python thread on a loaded machine: the reads here are given this long.
TIMEOUT_S = 0.5
LSB = 1 / 900  # radians


def opened(emulator, **options) -> BNO055:
    imu = BNO055(emulator.port, read_timeout_s=TIMEOUT_S, **options)
    imu.open()
    return imu


def raw_read(port: str, register: int, size: int) -> bytes:
    """One read request as the datasheet frames it, and the chip's whole reply."""
    fd = os.open(port, os.O_RDWR | os.O_NOCTTY)
    tty.setraw(fd)
    try:
        os.write(fd, bytes([0xAA, 0x01, register, size]))
        reply, deadline = b"", time.monotonic() + 10
        while len(reply) < size + 2 and time.monotonic() < deadline:
            if select.select([fd], [], [], 0.1)[0]:
                reply += os.read(fd, 64)
        return reply
    finally:
        os.close(fd)


@pytest.mark.parametrize("mode,value", [("imu", 0x08), ("ndof", 0x0C)])
def test_opening_sets_config_mode_radians_then_the_fusion_mode(mode, value):
    with BNO055Emulator() as chip:
        imu = opened(chip, mode=mode)
        try:
            assert chip.writes == [(OPR_MODE, b"\x00"), (PAGE_ID, b"\x00"), (UNIT_SEL, b"\x06"),
                                   (OPR_MODE, bytes([value]))]
            assert chip.mode == value
        finally:
            imu.close()


def test_the_chip_reports_in_its_default_units_until_told_radians():
    with BNO055Emulator() as chip:
        chip.registers[OPR_MODE] = 0x08  # fusing, default UNIT_SEL: degrees and degrees a second
        chip.set_motion(0.3, -1.2)
        reply = raw_read(chip.port, 0x14, 12)
        assert reply[:2] == bytes([0xBB, 12])
        gyro_y = int.from_bytes(reply[4:6], "little", signed=True)
        roll = int.from_bytes(reply[2 + 8:2 + 10], "little", signed=True)
        assert gyro_y == round(-1.2 * 180 / math.pi * 16) and roll == round(0.3 * 180 / math.pi * 16)
        imu = opened(chip)  # radians: 900 LSB per radian
        try:
            _, angle, rate = imu.read()
            assert abs(angle - 0.3) <= LSB and abs(rate + 1.2) <= LSB
        finally:
            imu.close()


@pytest.mark.parametrize("axis,expected", [("roll", (0.3, -1.2)), ("-roll", (-0.3, 1.2)), ("pitch", (0.1, 0.0))])
def test_the_axis_and_its_sign_choose_the_angle_and_its_rate(axis, expected):
    with BNO055Emulator() as chip:
        chip.set_motion(0.3, -1.2, pitch=0.1)
        imu = opened(chip, axis=axis)
        try:
            began = time.monotonic()
            t, angle, rate = imu.read()
            assert began <= t <= time.monotonic()
            assert abs(angle - expected[0]) <= LSB and abs(rate - expected[1]) <= LSB
        finally:
            imu.close()


def test_the_axis_remap_undoes_how_the_chip_is_mounted():
    mounting = (0x21, 0x02)  # the chip turned a quarter about Z: its X is the robot's -Y, its Y the robot's X
    with BNO055Emulator(mounting=mounting) as chip:
        chip.set_motion(0.3, -1.2, pitch=0.1)
        imu = opened(chip)
        try:
            _, angle, rate = imu.read()
            assert abs(angle - 0.1) <= LSB and abs(rate) <= LSB  # the robot's pitch, not its roll
        finally:
            imu.close()
        imu = opened(chip, axis_map=mounting)
        try:
            _, angle, rate = imu.read()
            assert abs(angle - 0.3) <= LSB and abs(rate + 1.2) <= LSB
            assert (AXIS_MAP_CONFIG, b"\x21") in chip.writes
        finally:
            imu.close()


def test_gyro_bias_shows_in_the_rate():
    with BNO055Emulator(gyro_bias_rad_s=0.05) as chip:
        chip.set_motion(0.0, 1.0)
        imu = opened(chip)
        try:
            assert abs(imu.read()[2] - 1.05) <= LSB
        finally:
            imu.close()


def test_over_runs_are_asked_again_and_counted_within_the_read_timeout():
    with BNO055Emulator() as chip:
        chip.set_motion(0.2, 0.5)
        imu = opened(chip)
        try:
            chip.overrun_next = 3
            _, angle, _ = imu.read()
            assert abs(angle - 0.2) <= LSB and imu.overruns == 3
            chip.overrun_rate = 1.0  # asked far too often: never an answer
            began = time.monotonic()
            with pytest.raises(RobotFault, match="within 500 ms .*bus over-run"):
                imu.read()
            assert time.monotonic() - began < TIMEOUT_S + 1.0
        finally:
            imu.close()


def test_config_mode_holds_the_data_registers_stale():
    with BNO055Emulator() as chip:
        chip.set_motion(0.1, 0.0)
        imu = opened(chip)
        try:
            assert abs(imu.read()[1] - 0.1) <= LSB
            imu._configure(OPR_MODE, 0x00)
            chip.set_motion(0.5, 0.0)
            assert abs(imu.read()[1] - 0.1) <= LSB  # not fusing: the last values
            imu._configure(OPR_MODE, 0x08)
            assert eventually(lambda: abs(imu.read()[1] - 0.5) <= LSB)
        finally:
            imu.close()


@pytest.mark.parametrize("register,says", [(CHIP_ID, "regmap write disabled"), (UNIT_SEL, "write fail"),
                                           (0x50, "regmap invalid address")])
def test_writes_the_chip_refuses_are_errors_naming_its_status(register, says):
    with BNO055Emulator() as chip:
        imu = opened(chip)  # in IMU mode: configuration registers are closed
        try:
            with pytest.raises(GaitctlError, match=f"refused register {register:#04x} = 0x01: {says}$"):
                imu._configure(register, 1)
        finally:
            imu.close()


def test_status_is_decoded():
    with BNO055Emulator(calibration=0b11100100) as chip:
        imu = opened(chip)
        try:
            status = imu.status()
            assert status["system"] == "sensor fusion running" and status["error"] == "none"
            assert status["calibration"] == {"system": 3, "gyroscope": 2, "accelerometer": 1, "magnetometer": 0}
            assert all(status["self_test"].values())
        finally:
            imu.close()


@pytest.mark.parametrize("reply,said", [(b"", "nothing"), (b"\xbb\x01\x55", "the bytes 55"),
                                        (b"$GPGGA,1\r\n", "the bytes 24 47 50")])
def test_a_wrong_device_is_a_clear_error_naming_the_port_and_what_answered(reply, said):
    with Listener(reply) as device:
        imu = BNO055(device.port, boot_timeout_s=0.3)
        with pytest.raises(GaitctlError, match=f"no BNO055 IMU on {device.port}: .* answered by {said}"):
            imu.open()
        assert imu.link is None


def test_a_silent_chip_is_a_late_reading_not_a_hang():
    with BNO055Emulator() as chip:
        imu = opened(chip)
        try:
            chip.silent = True
            began = time.monotonic()
            with pytest.raises(RobotFault, match="no reply"):
                imu.read()
            assert time.monotonic() - began < TIMEOUT_S + 1.0 and imu.malformed >= 1
            chip.silent = False
            assert imu.read()
        finally:
            imu.close()


GOOD = bytes([0xBB, 12]) + bytes(range(12))


REPLIES = st.one_of(st.binary(max_size=20),
                    st.integers(0, len(GOOD) - 1).map(lambda n: GOOD[:n]),
                    st.tuples(st.integers(0, len(GOOD) - 1), st.integers(1, 255)).map(
                        lambda c: GOOD[:c[0]] + bytes([GOOD[c[0]] ^ c[1]]) + GOOD[c[0] + 1:]))


@settings(max_examples=30, deadline=None)
@given(reply=REPLIES)
def test_fuzz_any_reply_is_a_reading_or_a_located_fault_never_a_crash_or_hang(reply):
    _any_reply_is_a_reading_or_a_located_fault(reply)


@pytest.mark.slow
@settings(max_examples=80, deadline=None)
@given(reply=REPLIES)
def test_fuzz_many_replies_are_each_a_reading_or_a_located_fault_never_a_crash_or_hang(reply):
    _any_reply_is_a_reading_or_a_located_fault(reply)


def _any_reply_is_a_reading_or_a_located_fault(reply):
    with Listener(reply) as device:
        imu = BNO055(device.port, read_timeout_s=0.05)
        imu.link = serial.Serial(device.port, exclusive=True)
        try:
            for call in (imu.read, imu.status):
                began = time.monotonic()
                try:
                    call()
                except RobotFault:
                    assert imu.malformed + imu.overruns + imu.refused > 0
                assert time.monotonic() - began < 0.1 + 1.0
        finally:
            imu.close()


@settings(max_examples=25, deadline=None)
@given(noise=st.binary(max_size=40))
def test_fuzz_the_emulator_survives_any_bytes_and_answers_after_them(noise):
    with BNO055Emulator() as chip:
        chip.set_motion(0.25, 0.0)
        imu = opened(chip, axis_map=(0x24, 0x00))  # the chip's own frame, restored whatever the noise wrote
        imu.read_timeout_s = imu.boot_timeout_s = 2.0  # past the chip's timeout for a frame the noise began
        try:
            imu.link.write(noise)
            imu.reconnect()
            assert abs(imu.read()[1] - 0.25) <= LSB
            assert chip._thread.is_alive()
        finally:
            imu.close()
