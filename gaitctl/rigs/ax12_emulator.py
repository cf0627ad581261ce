"""Emulated Dynamixel AX-12 servos on a pseudo-terminal, speaking protocol 1.0.

The host opens the pty's path exactly as it would open a USB2Dynamixel adapter. Implemented:
PING, READ, WRITE and SYNC_WRITE over the control-table entries gaitctl uses (model number,
id, angle limits, torque enable, goal position, moving speed, present position). The servo
clamps goals to its own angle limits, as the real one does, and moves its present position
toward the goal at `speed` units per second while torque is on.

As the ROBOTIS protocol 1.0 manual has it: an instruction to the broadcast id (254) is carried
out by every servo and answered by none; a packet for an id that is not on the bus is ignored;
a corrupt packet (bad checksum) is answered with the checksum error only by the servo it names;
a packet too short for its instruction is an instruction error. Each status packet carries the
servo's alarm bits (`alarm`), and an overload or overheating alarm turns its torque off (the
AX-12's alarm shutdown) until the alarm is cleared. `reply_delay_s` holds every status packet that
long, in order, as a slow adapter or a starved host does.
"""

from __future__ import annotations

import os
import select
import time
import tty

from gaitctl.core.background import Background

MODEL_NUMBER, ID, CW_LIMIT, CCW_LIMIT, TORQUE_ENABLE, GOAL_POSITION, MOVING_SPEED, PRESENT_POSITION = \
    0, 3, 6, 8, 24, 30, 32, 36
PING, READ, WRITE, SYNC_WRITE = 0x01, 0x02, 0x03, 0x83
BROADCAST = 0xFE
ERROR_VOLTAGE, ERROR_OVERHEATING, ERROR_CHECKSUM, ERROR_OVERLOAD, ERROR_INSTRUCTION = 0x01, 0x04, 0x10, 0x20, 0x40
SHUTDOWN = ERROR_OVERHEATING | ERROR_OVERLOAD  # the AX-12's default alarm shutdown
_STALE_S = 0.05  # a partial packet this old is noise (an adapter unplugged mid-packet): dropped


def checksum(body: bytes) -> int:
    return (~sum(body)) & 0xFF


class AX12Emulator(Background):
    def __init__(self, ids: list[int], speed: float = 600.0, start: int = 512):
        super().__init__()
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.port = os.ttyname(slave)
        self._slave = slave
        self.speed = speed
        self.tables = {i: bytearray(50) for i in ids}
        self._present = {i: float(start) for i in ids}
        for i, table in self.tables.items():
            table[MODEL_NUMBER:MODEL_NUMBER + 2] = (12).to_bytes(2, "little")
            table[ID] = i
            table[CCW_LIMIT:CCW_LIMIT + 2] = (1023).to_bytes(2, "little")
            table[GOAL_POSITION:GOAL_POSITION + 2] = start.to_bytes(2, "little")
        self.goals: list[tuple[float, dict[int, int]]] = []  # every goal received, for tests
        self.checksum_errors = 0
        self.jammed: set[int] = set()  # servos whose horn cannot move (a stuck leg), for tests
        self.alarms: dict[int, int] = {}  # alarm bits each servo reports, for tests
        self.deaf: dict[int, int] = {}  # servo -> instructions it misses (noise on the bus), for tests
        self.reply_delay_s = 0.0
        self._outbox: list[tuple[float, bytes]] = []  # (when it goes out, status packet), in order
        self._last = time.monotonic()

    def release(self) -> None:
        os.close(self.master)
        os.close(self._slave)

    def word(self, servo: int, address: int) -> int:
        self._advance()
        return int.from_bytes(self.tables[servo][address:address + 2], "little")

    def torque(self, servo: int) -> bool:
        return bool(self.tables[servo][TORQUE_ENABLE])

    def alarm(self, servo: int, bits: int) -> None:
        """Raise alarm bits on a servo (0 clears them); a shutdown alarm turns its torque off."""
        self.alarms[servo] = bits
        if bits & SHUTDOWN:
            self.tables[servo][TORQUE_ENABLE] = 0

    # -- dynamics --------------------------------------------------------------------------
    def _advance(self) -> None:
        now = time.monotonic()
        step = self.speed * (now - self._last)
        self._last = now
        for servo, table in self.tables.items():
            if table[TORQUE_ENABLE] and servo not in self.jammed:
                goal = int.from_bytes(table[GOAL_POSITION:GOAL_POSITION + 2], "little")
                self._present[servo] += max(-step, min(step, goal - self._present[servo]))
            table[PRESENT_POSITION:PRESENT_POSITION + 2] = int(round(self._present[servo])).to_bytes(2, "little")

    # -- the wire --------------------------------------------------------------------------
    def work(self) -> None:
        buffer, received = b"", time.monotonic()
        while not self.stopping.is_set():
            wait = min(0.02, max(0.0, self._outbox[0][0] - time.monotonic())) if self._outbox else 0.02
            ready, _, _ = select.select([self.master], [], [], wait)
            self._advance()
            self._send_due()
            if not ready:
                if buffer and time.monotonic() - received > _STALE_S:
                    buffer = b""
                continue
            try:
                buffer += os.read(self.master, 1024)
            except OSError:
                return
            received = time.monotonic()
            buffer = self._packets(buffer)

    def _packets(self, buffer: bytes) -> bytes:
        while True:
            start = buffer.find(b"\xff\xff")
            if start < 0 or len(buffer) < start + 4:
                return buffer[start:] if start >= 0 else b""
            servo, length = buffer[start + 2], buffer[start + 3]
            end = start + 4 + length
            if len(buffer) < end:
                return buffer[start:]
            body, received = buffer[start + 2:end - 1], buffer[end - 1]
            if length < 2 or checksum(body) != received:
                # noise, or a packet cut short: look for the next header just after this one
                self.checksum_errors += 1
                if length >= 2 and servo in self.tables:
                    self._reply(servo, ERROR_CHECKSUM, b"")
                buffer = buffer[start + 2:]
                continue
            buffer = buffer[end:]
            self._handle(servo, body[2], body[3:])

    def _handle(self, servo: int, instruction: int, params: bytes) -> None:
        targets = list(self.tables) if servo == BROADCAST else [servo] if servo in self.tables else []
        if instruction == SYNC_WRITE:
            self._sync_write(params)
            return
        for target in targets:
            if self.deaf.get(target, 0) > 0:
                self.deaf[target] -= 1
                continue
            error = self._carry_out(target, instruction, params)
            if servo != BROADCAST:  # a broadcast is never answered
                self._reply(target, *error)

    def _carry_out(self, servo: int, instruction: int, params: bytes) -> tuple[int, bytes]:
        """(error bits, parameters) of the status packet for one servo's instruction."""
        if instruction == PING:
            return 0, b""
        if instruction == READ and len(params) == 2:
            self._advance()
            address, size = params
            return 0, bytes(self.tables[servo][address:address + size])
        if instruction == WRITE and len(params) >= 2:
            self._write(servo, params[0], params[1:])
            return 0, b""
        return ERROR_INSTRUCTION, b""

    def _sync_write(self, params: bytes) -> None:
        if len(params) < 2 or params[1] == 0:
            return
        address, size = params[0], params[1]
        written = {}
        for offset in range(2, len(params) - size, size + 1):
            target = params[offset]
            if target in self.tables:
                data = params[offset + 1:offset + 1 + size]
                self._write(target, address, data)
                written[target] = int.from_bytes(data, "little")  # as it came over the wire
        if address == GOAL_POSITION:
            self.goals.append((time.monotonic(), written))

    def _write(self, servo: int, address: int, data: bytes) -> None:
        table = self.tables[servo]
        table[address:address + len(data)] = data
        if self.alarms.get(servo, 0) & SHUTDOWN:
            table[TORQUE_ENABLE] = 0  # alarm shutdown: torque stays off until the alarm clears
        if address <= GOAL_POSITION < address + len(data):  # the servo keeps goals inside its limits
            low = int.from_bytes(table[CW_LIMIT:CW_LIMIT + 2], "little")
            high = int.from_bytes(table[CCW_LIMIT:CCW_LIMIT + 2], "little")
            goal = int.from_bytes(table[GOAL_POSITION:GOAL_POSITION + 2], "little")
            table[GOAL_POSITION:GOAL_POSITION + 2] = min(max(goal, low), high).to_bytes(2, "little")

    def _reply(self, servo: int, error: int, params: bytes) -> None:
        body = bytes([servo, len(params) + 2, error | self.alarms.get(servo, 0)]) + params
        self._outbox.append((time.monotonic() + self.reply_delay_s, b"\xff\xff" + body + bytes([checksum(body)])))
        self._send_due()

    def _send_due(self) -> None:
        while self._outbox and self._outbox[0][0] <= time.monotonic():
            os.write(self.master, self._outbox.pop(0)[1])
