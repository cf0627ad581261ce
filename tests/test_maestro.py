"""The Pololu Maestro driver against the emulated Maestro on a pty: the real wire protocol."""

import os
import select
import time
import tty

import pytest
import serial
from hypothesis import example, given, settings
from hypothesis import strategies as st

from gaitctl.core.background import Background
from gaitctl.core.errors import GaitctlError, RobotFault
from gaitctl.rigs.maestro import (
    GET_ERRORS,
    GET_POSITION,
    GO_HOME,
    SERIAL_TIMEOUT,
    SET_ACCELERATION,
    SET_MULTIPLE_TARGETS,
    SET_SPEED,
    SET_TARGET,
    MaestroBus,
    crc7,
)
from gaitctl.rigs.maestro_emulator import SERIAL_CRC, SERIAL_PROTOCOL, MaestroEmulator

# The emulator is a Python thread on a shared, loaded machine: replies may take far longer than
# a Maestro's. Every wait below is on what the device reports, with these deadlines.
TIMEOUT_S = 0.5
DEADLINE_S = 20.0


def eventually(condition, timeout: float = DEADLINE_S) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.01)
    return False


class Listener(Background):
    """A pty that records the bytes sent to it and answers each burst with `reply`: a device
    that is not a Maestro, or a Maestro whose replies are damaged."""

    def __init__(self, reply: bytes = b""):
        super().__init__()
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self.reply, self.received = reply, bytearray()

    def work(self):
        while not self.stopping.is_set():
            if select.select([self.master], [], [], 0.01)[0]:
                try:
                    self.received += os.read(self.master, 1024)
                except OSError:
                    return
                if self.reply:
                    os.write(self.master, self.reply)

    def release(self):
        os.close(self.master)
        os.close(self._slave)


def sent(listener: Listener, size: int) -> bytes:
    assert eventually(lambda: len(listener.received) >= size), listener.received.hex(" ")
    return bytes(listener.received)


def opened(emulator, channels=(0, 1, 2), **options) -> MaestroBus:
    bus = MaestroBus(emulator.port, list(channels), read_timeout_s=TIMEOUT_S, crc=emulator.crc, **options)
    bus.open()
    return bus


@pytest.mark.parametrize("protocol", ["compact", "pololu"])
def test_the_guides_set_target_bytes_in_either_protocol_with_and_without_crc(protocol):
    """Pololu's guide: channel 2 to 1500 us (6000 quarter-us) is 0x84 0x02 0x70 0x2E compact,
    0xAA 0x0C 0x04 0x02 0x70 0x2E in the Pololu protocol; its CRC-7 of 0x83 0x01 is 0x17."""
    assert crc7(bytes([0x83, 0x01])) == 0x17
    body = bytes([0x84, 0x02, 0x70, 0x2E]) if protocol == "compact" else bytes([0xAA, 0x0C, 0x04, 0x02, 0x70, 0x2E])
    for crc in (False, True):
        with Listener() as device:
            bus = MaestroBus(device.port, [2], protocol=protocol, crc=crc)
            bus.link = serial.Serial(device.port, exclusive=True)
            try:
                bus.write([6000])
                expected = body + (bytes([crc7(body)]) if crc else b"")
                assert sent(device, len(expected)) == expected
            finally:
                bus.close()


@pytest.mark.parametrize("protocol,crc", [("compact", False), ("compact", True), ("pololu", False), ("pololu", True)])
def test_every_command_reaches_the_maestro_and_is_answered(protocol, crc):
    with MaestroEmulator(6, crc=crc, home=[6000, 0, 5000, 6000, 6000, 6000],
                         on_error=["go_to", "off", "go_to", "go_to", "go_to", "go_to"]) as maestro:
        bus = opened(maestro, (0, 1, 2), protocol=protocol)
        try:
            assert bus.read() == [6000, 0, 5000]  # "On startup or error" applied at power-up
            bus.set_speed_acceleration(200, 10)
            assert eventually(lambda: maestro.speed[:3] == [200] * 3 and maestro.acceleration[:3] == [10] * 3)
            bus.write([7000, 4000, 6400])
            assert eventually(lambda: maestro.targets[:3] == [7000, 4000, 6400])
            assert eventually(lambda: not bus.moving())  # the pulses reach their targets at 200 a tick
            assert bus.read() == [7000, 4000, 6400]
            bus.go_home()
            assert eventually(lambda: bus.read() == [6000, 0, 5000])
            bus.limp()
            assert [maestro.output(c) for c in range(3)] == [0, 0, 0]
            assert bus.errors() == 0
            commands = {command for _, command, _ in maestro.commands}
            assert {SET_TARGET, SET_SPEED, SET_ACCELERATION, GET_POSITION, GET_ERRORS, GO_HOME} <= commands
        finally:
            bus.close()


def test_multiple_targets_go_out_as_one_packet_per_run_of_consecutive_channels():
    with Listener() as device:
        bus = MaestroBus(device.port, [4, 0, 1], multiple_targets=True)
        bus.link = serial.Serial(device.port, exclusive=True)
        try:
            bus.write([6000, 4000, 8000])  # channel 4, 0, 1
            low = lambda v: bytes([v & 0x7F, v >> 7])
            expected = (bytes([SET_MULTIPLE_TARGETS, 2, 0]) + low(4000) + low(8000) +
                        bytes([SET_MULTIPLE_TARGETS, 1, 4]) + low(6000))
            assert sent(device, len(expected)) == expected
        finally:
            bus.close()
    with MaestroEmulator(12) as maestro:  # a Mini Maestro 12
        bus = opened(maestro, (3, 4, 5), multiple_targets=True)
        try:
            bus.write([5000, 5100, 5200])
            assert eventually(lambda: maestro.targets[3:6] == [5000, 5100, 5200])
            assert [c for _, c, _ in maestro.commands].count(SET_MULTIPLE_TARGETS) == 1
        finally:
            bus.close()


def test_a_micro_maestro_refuses_multiple_targets_with_a_protocol_error():
    with MaestroEmulator(6) as maestro:
        bus = opened(maestro, (0, 1), multiple_targets=True)
        try:
            bus.write([5000, 5000])
            assert bus.errors() & SERIAL_PROTOCOL
            assert maestro.targets[:2] == [0, 0]
        finally:
            bus.close()


def test_the_maestro_sets_its_error_bits_as_the_device_does():
    with MaestroEmulator(6, crc=True) as maestro:
        bus = opened(maestro)
        try:
            body = bytes([0x84, 0x00, 0x70, 0x2E])
            bus.link.write(body + bytes([crc7(body) ^ 1]))  # a wrong CRC byte
            assert eventually(lambda: maestro.error_bits & SERIAL_CRC)
            assert bus.errors() == SERIAL_CRC and maestro.targets[0] == 0
            bus.link.write(bytes([0xC3]))  # no such command
            assert eventually(lambda: maestro.error_bits & SERIAL_PROTOCOL)
            assert bus.errors() == SERIAL_PROTOCOL and bus.errors() == 0  # Get Errors clears them
        finally:
            bus.close()


def test_targets_outside_the_channels_limits_are_clamped_by_the_maestro():
    with MaestroEmulator(6, minimum=4000, maximum=7000) as maestro:
        bus = opened(maestro, (0, 1))
        try:
            bus.write([3000, 9000])
            assert eventually(lambda: bus.read() == [4000, 7000])
        finally:
            bus.close()


def test_the_port_is_opened_exclusively():
    with MaestroEmulator(6) as maestro:
        first = opened(maestro)
        try:
            with pytest.raises(GaitctlError, match=f"cannot open the Pololu Maestro at {maestro.port}"):
                opened(maestro)
        finally:
            first.close()


@pytest.mark.parametrize("reply,said", [(b"", "nothing"), (b"hello, I am a GPS\r\n", "the bytes 68 65 6c")])
def test_a_wrong_device_is_a_clear_error_naming_the_port_and_what_answered(reply, said):
    with Listener(reply) as device:
        bus = MaestroBus(device.port, [0], read_timeout_s=0.2)
        with pytest.raises(GaitctlError, match=f"no Pololu Maestro on {device.port}: .* answered by {said}"):
            bus.open()
        assert bus.link is None


def test_a_silent_maestro_is_a_link_fault_without_a_hang():
    with MaestroEmulator(6) as maestro:
        bus = opened(maestro)
        try:
            maestro.silent = True
            bus.read_timeout_s = 0.1  # nothing comes however long it waits: each attempt waits its timeout
            began = time.monotonic()
            with pytest.raises(RobotFault, match="no reply to Get Position"):
                bus.read()
            assert time.monotonic() - began < 3 * 0.1 * 2 + 2.0  # its attempts, each bounded
            assert bus.broken
            with pytest.raises(RobotFault, match="did not confirm no pulses"):
                bus.limp()
            maestro.silent = False
            bus.read_timeout_s = TIMEOUT_S
            bus.reconnect()
            assert not bus.broken and bus.read() == [0, 0, 0]
        finally:
            bus.close()


def test_a_lost_reply_is_asked_for_again():
    with MaestroEmulator(6, home=6000) as maestro:
        bus = opened(maestro)
        try:
            maestro.drop_replies = 2
            assert bus.read() == [6000] * 3 and maestro.drop_replies == 0
        finally:
            bus.close()


def test_the_serial_timeout_sends_the_channels_to_their_error_settings():
    with MaestroEmulator(6, serial_timeout_s=0.3, home=[5000, 6000, 0, 0, 0, 0],
                         on_error=["go_to", "go_to", "off", "off", "off", "off"]) as maestro:
        bus = opened(maestro)
        try:
            bus.write([7000, 7000, 7000])
            assert eventually(lambda: bus.read() == [7000] * 3)
            silent_since = time.monotonic()  # the host dies
            assert eventually(lambda: (maestro.timed_out_at or 0) > silent_since)
            assert maestro.timed_out_at - maestro.commands[-1][0] >= 0.3
            assert [maestro.output(c) for c in range(3)] == [5000, 6000, 0]
            assert bus.errors() & SERIAL_TIMEOUT
        finally:
            bus.close()


@pytest.mark.parametrize("timeout_s,on_error,passes,says", [
    (0.3, "go_to", True, "sent every channel home"),
    (0.0, "go_to", False, "set Serial timeout to 0.3 s"),
    (0.3, "ignore", False, "set On startup or error to Go to"),
])
def test_check_timeout_tells_whether_the_maestro_is_set_to_go_home(timeout_s, on_error, passes, says):
    with MaestroEmulator(6, serial_timeout_s=timeout_s, home=[5000, 6000, 7000, 6000, 6000, 6000],
                         on_error=on_error, speed=0) as maestro:
        bus = opened(maestro)
        try:
            if on_error == "ignore":
                bus.write([5000, 6000, 7000])  # where Go Home (which ignores them) learns the homes
            ok, message = bus.check_timeout(0.3)
            assert ok is passes and says in message, message
        finally:
            bus.close()


def _damaged_device_answers(device: Listener, reply: bytes, call) -> None:
    device.reply = reply
    began = time.monotonic()
    try:
        call()
    except (RobotFault, GaitctlError):
        pass  # a located link fault is the only failure allowed
    assert time.monotonic() - began < 3 * 0.05 * 4 + 2.0


def _any_reply_is_a_value_or_a_link_fault(reply: bytes) -> None:
    with Listener() as device:
        bus = MaestroBus(device.port, [0, 1], read_timeout_s=0.05)
        _damaged_device_answers(device, reply, bus.open)
        if bus.link is None:
            bus.link = serial.Serial(device.port, exclusive=True)
        try:
            _damaged_device_answers(device, reply, bus.errors)
            _damaged_device_answers(device, reply, bus.read)
            _damaged_device_answers(device, reply, bus.limp)
        finally:
            bus.close()


REPLIES = st.one_of(st.binary(max_size=12), st.binary(min_size=1, max_size=3).map(lambda b: b * 5))


# Each example waits out read timeouts (up to 1.6 s): the suite runs the replies that take each
# path, and a few drawn; -m slow draws 40.
@example(b"")  # a silent device: every call times out
@example(b"\x00")  # short: the rest may come late
@example(b"\x00\x00")  # what a Maestro with no errors and no pulses sends: every call succeeds
@example(b"\xff\x7f")  # past the 14-bit data and the Maestro's error bits
@example(b"\x00\x00\x00")  # one byte too many for Get Errors, one too few for two positions
@example(b"\x10\x00" * 5)  # a longer answer than any request's
@settings(max_examples=4, deadline=None)
@given(reply=REPLIES)
def test_fuzz_any_reply_is_a_value_or_a_link_fault_never_a_crash_or_hang(reply):
    _any_reply_is_a_value_or_a_link_fault(reply)


@pytest.mark.slow
@settings(max_examples=40, deadline=None)
@given(reply=REPLIES)
def test_fuzz_many_replies_are_each_a_value_or_a_link_fault_never_a_crash_or_hang(reply):
    _any_reply_is_a_value_or_a_link_fault(reply)


@pytest.fixture(scope="module")
def noisy_maestro():
    """One emulator and one open bus for every example (opening waits out its read timeout)."""
    with MaestroEmulator(6, home=6000) as maestro:
        bus = opened(maestro, (0,))
        try:
            yield maestro, bus
        finally:
            bus.close()


@example(b"\x90\x07")  # Get Position of a channel the device does not have
@example(b"\x84\x00\x70")  # Set Target cut short by the next command
@example(b"\xaa\x0d\x04\x00\x70\x2e")  # a Pololu packet for another device number
@example(b"\x2e\xc3\xaa\x8c")  # a stray data byte, an unknown command, a command byte as device number
@settings(max_examples=25, deadline=None)
@given(noise=st.binary(max_size=64))
def test_fuzz_the_emulator_survives_any_bytes_and_answers_after_them(noisy_maestro, noise):
    maestro, bus = noisy_maestro  # each example after all the noise of the ones before it
    before = maestro.bytes_read
    bus.link.write(noise)
    assert eventually(lambda: maestro.bytes_read >= before + len(noise))
    bus.errors()  # whatever the noise set, and whatever it asked answered before this
    assert maestro._thread.is_alive()
    bus.set_speed_acceleration(0, 0)
    bus.write([6000])
    assert eventually(lambda: bus.read() == [6000])


@pytest.mark.parametrize("reply, call", [
    (b"\xff\xff\xff\xff", "read"),      # pulse widths past the 14-bit data a Maestro can hold
    (b"\x00\x80", "errors"),            # an error bit the Maestro does not have
])
def test_replies_no_maestro_sends_are_counted_and_dropped_as_a_link_fault(reply, call):
    with Listener() as device:
        bus = MaestroBus(device.port, [0, 1], read_timeout_s=0.05)
        bus.link = serial.Serial(device.port, exclusive=True)
        device.reply = reply
        try:
            with pytest.raises(RobotFault):
                getattr(bus, call)()
            assert bus.malformed >= 1
        finally:
            bus.close()
