"""The QuadraTot servo bus: Dynamixel AX-12s through ROBOTIS's dynamixel-sdk, protocol 1.0.

Opening writes the profile's limits into every servo's own angle limits (the second layer:
the servo refuses goals outside them even if the host misbehaves) and arms the bus (torque on,
each write confirmed). Goals go out as one SYNC_WRITE per control tick. The safe state is
torque off, confirmed servo by servo and retried; it disarms the bus, and the robot arms it
again, explicitly, before the next trial. Every status packet's alarm bits are kept: an
overloaded or overheated servo (which turns its own torque off) fails the health check, as a
limp one does. The port is opened exclusively, so no second process can drive the bus while a
run holds it. Each status packet is awaited (blocked, not polled) for the profile's read timeout
and taken only when its length fits the instruction it is to answer.
"""

from __future__ import annotations

import os
import select
import time

import numpy as np
import serial

from gaitctl.core.errors import GaitctlError, RobotFault, RobotLost
from gaitctl.core.extras import Extra, require

from .link import LINK_ERRORS, Link
from .servo_profile import ServoProfile

CW_LIMIT, CCW_LIMIT, TORQUE_ENABLE, GOAL_POSITION, PRESENT_POSITION = 6, 8, 24, 30, 36
DYNAMIXEL_SDK = Extra("servo", ("dynamixel_sdk",), "the Dynamixel SDK")
ATTEMPTS = 3  # a status packet lost to noise on a half-duplex bus is asked for again
_FIRST_READ_GUESS_S = 0.002  # one AX-12 status round trip at 1 Mbit/s through a low-latency adapter
ALARMS = {0x01: "input voltage out of range", 0x02: "goal outside the angle limits", 0x04: "overheating",
          0x20: "overload"}  # status error bits


def _port_handler(name: str, read_timeout: float, write_timeout: float):
    from dynamixel_sdk import PortHandler

    class ExclusivePort(PortHandler):
        """The SDK's port, opened exclusively and with the profile's timeouts in force."""

        def setupPort(self, cflag_baud):  # noqa: N802 - the SDK's name
            if self.is_open:
                self.closePort()
            self.ser = serial.serial_for_url(self.port_name, baudrate=self.baudrate, bytesize=serial.EIGHTBITS,
                                             timeout=0, write_timeout=write_timeout, exclusive=True,
                                             do_not_open=True)
            self.ser.open()
            try:
                self.fd = self.ser.fileno()
            except OSError:  # rfc2217://, loop://: nothing to wait on, so polled as the SDK does
                self.fd = None
            self.is_open = True
            self.ser.reset_input_buffer()
            self.tx_time_per_byte = (1000.0 / self.baudrate) * 10.0
            return True

        def setPacketTimeout(self, packet_length):  # noqa: N802 - the SDK's name
            # The SDK sets every transaction's deadline from the packet's length and an FTDI
            # latency timer (34 ms at 1 Mbit/s), overriding setPacketTimeoutMillis: the profile's
            # reply timeout is what a status packet is given.
            self.setPacketTimeoutMillis(read_timeout * 1000.0)

        def readPort(self, length):  # noqa: N802 - the SDK's name
            # The SDK's receive loop reads the non-blocking port until the deadline: waiting here
            # for the bytes keeps it from spinning, which on a busy host takes the core (and the
            # GIL) that whatever answers needs.
            left = (self.packet_timeout - self.getTimeSinceStart()) / 1000.0
            if self.fd is not None and length > 0 and left > 0:
                select.select([self.fd], [], [], left)
            return self.ser.read(length)

        def writePort(self, packet):  # noqa: N802 - the SDK's name
            # pyserial's POSIX write raises a write timeout after a packet went out whole when the
            # call itself outlasted the timeout (pyserial issue 281: a busy host), and a link that
            # works would be taken for a broken one. Here only a port that stays unwritable times out.
            if self.fd is None:  # the URL handlers' own writes have no such flaw
                return self.ser.write(packet)
            data, deadline = bytes(packet), time.monotonic() + write_timeout
            while data:
                _, writable, _ = select.select([], [self.fd], [], max(0.0, deadline - time.monotonic()))
                if not writable:
                    raise serial.SerialTimeoutException("Write timeout")
                try:
                    data = data[os.write(self.fd, data):]
                except BlockingIOError:
                    pass  # the port filled up again: wait for it once more
            return len(packet)

    return ExclusivePort(name)


def _packet_handler():
    from dynamixel_sdk import COMM_RX_TIMEOUT, COMM_SUCCESS, INST_READ, Protocol1PacketHandler
    from dynamixel_sdk.protocol1_packet_handler import PKT_INSTRUCTION, PKT_LENGTH, PKT_PARAMETER0

    class MatchedStatus(Protocol1PacketHandler):
        """A status packet names its servo but not the instruction it answers, and the SDK takes the
        first one from the servo asked: a late reply to an earlier instruction (a read that gave up)
        would be read as this one's, its bytes as another register's. One whose length does not fit
        the instruction sent (a READ of n bytes: n + 2; any other: 2) is skipped, and the wait goes on."""

        expected_length = None

        def txRxPacket(self, port, txpacket):  # noqa: N802 - the SDK's name
            read = txpacket[PKT_INSTRUCTION] == INST_READ
            self.expected_length = txpacket[PKT_PARAMETER0 + 1] + 2 if read else 2
            try:
                return super().txRxPacket(port, txpacket)
            finally:
                self.expected_length = None

        def rxPacket(self, port):  # noqa: N802 - the SDK's name
            while True:
                rxpacket, result = super().rxPacket(port)
                if result != COMM_SUCCESS or self.expected_length in (None, rxpacket[PKT_LENGTH]):
                    return rxpacket, result
                if port.isPacketTimeout():
                    return [], COMM_RX_TIMEOUT

    return MatchedStatus()


class DynamixelBus(Link):
    device = "servo bus"

    def __init__(self, profile: ServoProfile):
        require(f"the servo bus {profile.port}", DYNAMIXEL_SDK)
        self.profile = profile
        self.ids = [s.id for s in profile.servos]
        self.offsets = [s.offset for s in profile.servos]  # positions are the model's; the wire's add these
        self.port = None
        self.armed = False
        self.alarms: dict[int, int] = {}  # servo id -> alarm bits of its last status packet
        self.guardian = None  # turns torque off if this process dies holding the bus (rigs/guardian.py)

    def open(self) -> None:
        """Connect, write the profile's limits into the servos, start the guardian, turn torque on."""
        from .guardian import Guardian, ax12_torque_off

        self.connect()
        try:
            missing = [f"{name} (id {servo_id})" for name, servo_id, position in self.probe() if position is None]
            if missing:
                raise GaitctlError(f"no answer on {self.profile.port} from servo {', '.join(missing)}")
            for servo in self.profile.servos:
                self._write2(servo.id, CW_LIMIT, servo.min + servo.offset)
                self._write2(servo.id, CCW_LIMIT, servo.max + servo.offset)
            if self.guardian is None:  # before any torque: AX-12s have no watchdog of their own
                self.guardian = Guardian(self.profile.port, self.profile.baud, ax12_torque_off()).start()
            self.arm()
        except BaseException:
            self.close()  # the guardian and the port with it: an open that failed holds nothing
            raise

    def arm(self) -> None:
        """Torque on in every servo where it is, each confirmed; GaitctlError if one refuses (an
        alarm), RobotLost (the operator's to move) if one is outside its range. Each goal is first
        set to the servo's present position: a servo turned on holds its last goal, which a hand
        may have moved it far from while it was limp, and it would go there at its own full speed,
        past every ramp of the host's."""
        present = []
        for servo, offset in zip(self.profile.servos, self.offsets):
            found = self._present(servo.id, offset)
            if found is None:
                self.broken = True
                raise RobotFault(f"servo bus link: servo {servo.id} did not report its position to arm at")
            if not servo.min <= found <= servo.max:  # a goal there is an angle-limit error in the servo
                raise RobotLost(f"servo {servo.name} (id {servo.id}) is at {found}, outside its range {servo.min}-"
                                f"{servo.max}: move it inside by hand, then retry")
            present.append(found)
        for servo_id, offset, found in zip(self.ids, self.offsets, present):
            self._write2(servo_id, GOAL_POSITION, found + offset)
            self._write1(servo_id, TORQUE_ENABLE, 1)
        self.armed = True

    def health(self) -> list[str]:
        """What is wrong with each servo that answers: torque off (limp) or an alarm bit set."""
        from dynamixel_sdk import COMM_SUCCESS

        problems = []
        for servo in self.profile.servos:
            for _ in range(ATTEMPTS):
                try:
                    torque, result, error = self.packets.read1ByteTxRx(self.port, servo.id, TORQUE_ENABLE)
                except LINK_ERRORS:
                    result = None
                if result == COMM_SUCCESS:
                    break
            else:
                self.broken = True
                raise RobotFault(f"servo bus link: servo {servo.id} did not report its torque")
            alarms = [name for bit, name in ALARMS.items() if error & bit]
            if alarms or not torque:
                problems.append(f"servo {servo.name} " + (", ".join(alarms) if alarms else "") +
                                (" and " if alarms and not torque else "") + ("" if torque else "has torque off"))
        return problems

    def connect(self) -> None:
        """Open the bus port exclusively; nothing is written to the servos."""
        self.packets = _packet_handler()
        self.port = _port_handler(self.profile.port, self.profile.read_timeout_s, self.profile.write_timeout_s)
        try:
            if not self.port.openPort() or not self.port.setBaudRate(self.profile.baud):
                raise GaitctlError(f"cannot open the servo bus at {self.profile.port}")
        except LINK_ERRORS as exc:
            self.port = None
            raise GaitctlError(f"cannot open the servo bus at {self.profile.port}: {exc}") from None

    def probe(self) -> list[tuple[str, int, int | None]]:
        """(name, id, present position or None when it does not answer) of every servo."""
        return [(servo.name, servo.id, self._present(servo.id, servo.offset)) for servo in self.profile.servos]

    def _present(self, servo_id: int, offset: int, attempts: int = ATTEMPTS) -> int | None:
        from dynamixel_sdk import COMM_SUCCESS

        for _ in range(attempts):
            try:
                value, result, error = self.packets.read2ByteTxRx(self.port, servo_id, PRESENT_POSITION)
            except LINK_ERRORS:
                return None
            if result == COMM_SUCCESS:
                self.alarms[servo_id] = error
                return value - offset
        return None

    def write(self, positions) -> None:
        """Goal positions for every servo, in profile order, as one SYNC_WRITE."""
        from dynamixel_sdk import COMM_SUCCESS, GroupSyncWrite

        group = GroupSyncWrite(self.port, self.packets, GOAL_POSITION, 2)
        for servo_id, offset, position in zip(self.ids, self.offsets, positions):
            value = int(round(position)) + offset
            group.addParam(servo_id, [value & 0xFF, value >> 8])
        try:
            sent = group.txPacket() == COMM_SUCCESS
        except LINK_ERRORS:
            sent = False
        if not sent:
            self.broken = True
            raise RobotFault(f"servo bus link: the goal positions did not go out on {self.profile.port}")

    def rest(self, safety) -> list[float]:
        """From wherever the servos are to the rest pose at `safety`'s slew limit (not the servos'
        own speed); returns the last position sent."""
        path = safety.to_rest(self.read())
        self.stream(path, self.profile.limits.control_hz)
        return path[-1]

    def stream(self, positions, rate_hz: float, read_hz: float = 0.0) -> tuple[float, np.ndarray]:
        """Send rows of positions at `rate_hz`, one SYNC_WRITE each; returns how late it ended (s)
        and the present positions read on the way: rows (t, servo index, position), one servo a
        read in turn, at most `read_hz` reads a second, each only when the time left before the
        next tick exceeds the longest read so far (a read must never delay a goal)."""
        period = 1.0 / rate_hz
        start = time.monotonic()
        reads: list[tuple[float, int, int]] = []
        longest = _FIRST_READ_GUESS_S
        for tick, row in enumerate(positions):
            self.write(row)
            due = start + (tick + 1) * period
            if read_hz > 0 and len(reads) < (tick + 1) * period * read_hz and due - time.monotonic() > longest:
                servo = len(reads) % len(self.ids)
                began = time.monotonic()
                position = self._present(self.ids[servo], self.offsets[servo], attempts=1)
                longest = max(longest, time.monotonic() - began)
                reads.append((began - start, servo, np.nan if position is None else position))
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        return max(0.0, time.monotonic() - start - len(positions) * period), np.array(reads, dtype=float).reshape(-1, 3)

    def read(self) -> list[int]:
        """Present positions, in the motion model's units (the offsets taken off)."""
        positions = []
        for servo_id, offset in zip(self.ids, self.offsets):
            position = self._present(servo_id, offset)
            if position is None:
                self.broken = True
                raise RobotFault(f"servo bus link: servo {servo_id} did not report its position")
            positions.append(position)
        return positions

    def torque_off(self) -> list[int]:
        """The safe state: torque off in every servo, each write confirmed and retried. Returns
        the ids that never confirmed. On a dead bus nothing can be sent: AX-12s then hold their
        last goal (they have no watchdog), so the rig's power switch is the last layer."""
        from dynamixel_sdk import COMM_SUCCESS

        self.armed = False
        if self.port is None:
            return []
        unconfirmed = []
        for servo_id in self.ids:
            for _ in range(ATTEMPTS):
                try:
                    result, _ = self.packets.write1ByteTxRx(self.port, servo_id, TORQUE_ENABLE, 0)
                except LINK_ERRORS:
                    result = None
                if result == COMM_SUCCESS:
                    break
            else:
                unconfirmed.append(servo_id)
        if unconfirmed:
            self.broken = True
        return unconfirmed

    def close(self) -> None:
        if self.guardian is not None:
            self.guardian.close()  # the host leaves in order: the guardian writes nothing
            self.guardian = None
        if self.port is not None:
            try:
                self.port.closePort()
            except LINK_ERRORS:
                pass  # a port that went away is closed enough
            self.port = None

    def _write1(self, servo_id: int, address: int, value: int) -> None:
        self._written(lambda: self.packets.write1ByteTxRx(self.port, servo_id, address, value), servo_id)

    def _write2(self, servo_id: int, address: int, value: int) -> None:
        self._written(lambda: self.packets.write2ByteTxRx(self.port, servo_id, address, value), servo_id)

    def _written(self, write, servo_id: int) -> None:
        from dynamixel_sdk import COMM_SUCCESS

        for _ in range(ATTEMPTS):
            result, error = write()
            if result == COMM_SUCCESS and not error:
                return
        alarms = [name for bit, name in ALARMS.items() if error & bit]
        reason = ", ".join(alarms) if alarms and result == COMM_SUCCESS else self.packets.getTxRxResult(result)
        raise GaitctlError(f"servo {servo_id} refused a write ({reason})")
