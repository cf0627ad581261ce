"""The soft arm's valve board: firmware/valve_controller on an ATmega328P, over pyserial.

Frames follow firmware/valve_controller/protocol.h in the framing of gaitctl/rigs/framing.py
(seq, type, payload, CRC-16/XMODEM, byte-stuffed between FLAG bytes). Opening the port resets
the board, so `open` asks for the banner until it comes, refuses firmware whose compiled-in
limits disagree with the profile, and vents (a board the opening did not reset may hold
setpoints still). `command` sends one SET
frame per sample (the firmware's heartbeat too) and returns after its telemetry reply, keeping
the measured pressures and the round trip. The safe state is the out-of-band STOP byte,
confirmed by telemetry; a host that dies without it is covered by the firmware, which vents
every chamber after its deadline.
"""

from __future__ import annotations

import struct
import threading
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import serial
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.errors import Aborted, GaitctlError, RobotFault

from .framing import (  # noqa: F401 (the board's protocol names)
    ESC, FLAG, MAX_PAYLOAD, RESET_CAUSE_UNKNOWN, RESET_CAUSE_WATCHDOG, STOP, Deframer, Frame, encode)
from .link import LINK_ERRORS
from .pressure import PressureDriver

# protocol.h, value for value (tests/test_valve_rig.py compares them)
PROTOCOL_VERSION = 1
MSG_QUERY, MSG_ARM, MSG_SET, MSG_READ = b"QRSH"
MSG_BANNER, MSG_ACK, MSG_TELEMETRY, MSG_FAULT, MSG_ERROR = b"BATFE"
STATE_VENTED, STATE_ACTIVE = 0, 1
(REASON_NONE, REASON_BOOT, REASON_STOP, REASON_HOST_SILENT, REASON_OVER_PRESSURE, REASON_SENSOR,
 REASON_WATCHDOG) = range(7)
NO_CHAMBER = 0xFF
ERR_CRC, ERR_LENGTH, ERR_TYPE, ERR_STOPPED, ERR_SENSOR, ERR_OVER_PRESSURE = range(1, 7)

CHAMBERS = 6
REASONS = {REASON_NONE: "none", REASON_BOOT: "just booted", REASON_STOP: "the STOP byte",
           REASON_HOST_SILENT: "the host fell silent past the deadline", REASON_OVER_PRESSURE: "over-pressure",
           REASON_SENSOR: "a sensor reading out of its range (disconnected?)", REASON_WATCHDOG: "the watchdog"}
ERRORS = {ERR_CRC: "bad CRC", ERR_LENGTH: "bad length", ERR_TYPE: "unknown message",
          ERR_STOPPED: "a STOP followed the request", ERR_SENSOR: "a sensor reads out of its range (disconnected?)",
          ERR_OVER_PRESSURE: "a chamber is still above the over-pressure limit"}
_BANNER = struct.Struct(">4B5HB")
_TELEMETRY = struct.Struct(f">6BIHH{CHAMBERS}h")
_QUERY_EVERY_S = 0.25


class ValveBoardOptions(BaseModel):
    """The `driver: valve_board` options of a soft arm rig profile."""

    model_config = ConfigDict(extra="forbid")

    port: str = Field(description="the board's serial device (/dev/ttyACM0) or a pyserial URL")
    baud: int = Field(115200, gt=0)
    read_timeout_s: float = Field(0.1, gt=0, description="the longest wait for one reply")
    write_timeout_s: float = Field(0.1, gt=0)
    boot_timeout_s: float = Field(3.0, gt=0, description="how long to wait for the banner after opening (a reset)")
    max_kpa: float = Field(90.0, gt=0, le=100, description="the firmware's compiled-in MAX_KPA, stated again")


@dataclass(frozen=True)
class Banner:
    protocol: int
    major: int
    minor: int
    chambers: int
    sample_rate_hz: int
    max_dkpa: int
    over_pressure_dkpa: int
    deadline_ms: int
    hysteresis_dkpa: int
    reset_cause: int

    @classmethod
    def parse(cls, payload: bytes) -> Banner | None:
        return cls(*_BANNER.unpack(payload)) if len(payload) == _BANNER.size else None

    @property
    def watchdog_reset(self) -> bool:
        return bool(self.reset_cause & RESET_CAUSE_WATCHDOG)

    def as_dict(self) -> dict[str, object]:
        return {"firmware": f"{self.major}.{self.minor}", "protocol": self.protocol, "chambers": self.chambers,
                "sample_rate_hz": self.sample_rate_hz, "max_kpa": self.max_dkpa / 10,
                "over_pressure_kpa": self.over_pressure_dkpa / 10, "host_deadline_ms": self.deadline_ms,
                "hysteresis_kpa": self.hysteresis_dkpa / 10,
                "reset_cause": "watchdog" if self.watchdog_reset else f"0x{self.reset_cause:02x}"}


@dataclass(frozen=True)
class Telemetry:
    state: int
    reason: int
    chamber: int  # the chamber the latch reason names, NO_CHAMBER if none
    sensor_faults: int  # bit k: chamber k's sensor out of range
    fill_open: int  # bit k: chamber k's fill valve open
    vent_open: int
    samples: int
    clamped: int  # setpoints the firmware clamped to its MAX_KPA since boot
    bad_frames: int  # frames the firmware dropped since boot
    kpa: tuple[float, ...]

    @classmethod
    def parse(cls, payload: bytes) -> Telemetry | None:
        if len(payload) != _TELEMETRY.size:
            return None
        values = _TELEMETRY.unpack(payload)
        return cls(*values[:9], tuple(d / 10 for d in values[9:]))

    @property
    def vented(self) -> bool:
        return self.state == STATE_VENTED and self.fill_open == 0 and self.vent_open == (1 << CHAMBERS) - 1

    @property
    def why(self) -> str:
        where = f" (chamber {self.chamber + 1})" if self.chamber != NO_CHAMBER else ""
        return REASONS.get(self.reason, f"reason {self.reason}") + where


def limit_mismatches(banner: Banner, options: ValveBoardOptions) -> list[str]:
    """Why this firmware must not drive this profile's chambers; empty when they agree."""
    problems = []
    if banner.protocol != PROTOCOL_VERSION:
        problems.append(f"the firmware speaks protocol {banner.protocol}, gaitctl speaks {PROTOCOL_VERSION}: "
                        "flash firmware/valve_controller from this release")
    if banner.chambers != CHAMBERS:
        problems.append(f"the firmware drives {banner.chambers} chambers, the soft arm has {CHAMBERS}")
    if abs(banner.max_dkpa - 10 * options.max_kpa) > 0.5:
        problems.append(f"the firmware clamps every setpoint at {banner.max_dkpa / 10:g} kPa but the profile's "
                        f"max_kpa is {options.max_kpa:g} kPa: state the firmware's limit in the profile, or change "
                        "config.h and reflash")
    return problems


class ValveBoard(PressureDriver):
    device = "valve board"

    def __init__(self, options: ValveBoardOptions):
        self.options = options
        self.port: serial.SerialBase | None = None
        self.banner: Banner | None = None
        self.deframer = Deframer()
        self.malformed = 0  # frames with a good CRC but a payload of the wrong size, dropped
        self.telemetry: Telemetry | None = None
        self.measured = np.zeros(CHAMBERS)  # kPa, from the last reply
        self.round_trip_s = float("nan")  # of the last command
        self.fault: tuple[int, int] | None = None  # (reason, chamber) of the last fault frame
        self.restarted = False  # the board sent a boot banner on its own: it reset mid-run
        self.reset: Banner | None = None  # that banner, when it could be read
        self.armed = False
        self._seq = 0
        self._lock = threading.RLock()  # one exchange at a time: the trial loop and a keep-alive share the port

    @property
    def where(self) -> str:
        return self.options.port

    @property
    def silence_s(self) -> float | None:
        """The firmware's host deadline, from its banner."""
        return self.banner.deadline_ms / 1000 if self.banner else None

    # -- link ---------------------------------------------------------------------------------
    def open(self) -> None:
        o = self.options
        try:
            self.port = serial.serial_for_url(o.port, baudrate=o.baud, timeout=o.read_timeout_s,
                                              write_timeout=o.write_timeout_s, exclusive=True)
        except (*LINK_ERRORS, ValueError) as exc:
            raise GaitctlError(f"cannot open the valve board at {o.port}: {exc}") from None
        try:
            self.banner = None  # a banner before ours is the boot we caused, not a reset mid-run
            self.reset = self.fault = None
            self.restarted = False
            self.banner = self._wait_for_banner()
            problems = limit_mismatches(self.banner, o)
            if problems:
                raise GaitctlError(f"the valve board at {o.port} does not match the profile:\n  "
                                   + "\n  ".join(problems))
            # A board the opening did not reset (auto-reset cut, a socket:// bridge, a reconnect
            # whose STOP never arrived) may still hold its last setpoints: vent it, confirmed.
            with self._lock:
                self._vent()
        except BaseException:
            self.close()
            raise

    def _wait_for_banner(self) -> Banner:
        o = self.options
        deadline = time.monotonic() + o.boot_timeout_s
        self.port.reset_input_buffer()
        heard = bytearray()
        others: list[Frame] = []
        while time.monotonic() < deadline:
            self._send(MSG_QUERY)
            until = min(deadline, time.monotonic() + _QUERY_EVERY_S)
            frame = self._receive(lambda f: f.kind == MSG_BANNER, until, heard)
            if frame is not None:
                banner = Banner.parse(frame.payload)
                if banner is not None:
                    return banner
                others.append(frame)
        if others:
            answer = f"a banner of {len(others[-1].payload)} bytes, not a valve board's {_BANNER.size}"
        elif heard:
            answer = f"{len(heard)} bytes that are no valve board frame (first: {bytes(heard[:16]).hex(' ')})"
        else:
            answer = "nothing"
        raise GaitctlError(f"no valve board banner from {o.port} within {o.boot_timeout_s:g} s; what answered: "
                           f"{answer}. Is firmware/valve_controller flashed, and does it talk at {o.baud} baud?")

    def close(self) -> None:
        if self.port is None:
            return
        interrupted = None
        try:
            self.vent()
        except Aborted as exc:
            interrupted = exc  # a second signal: the port is still closed, then the signal goes on
        except (GaitctlError, *LINK_ERRORS):
            pass  # the firmware vents by itself once the host has been silent for its deadline
        try:
            self.port.close()
        except LINK_ERRORS:
            pass  # a port whose device has gone is closed enough
        self.port = None
        if interrupted is not None:
            raise interrupted

    # -- pressure channels ---------------------------------------------------------------------
    def arm(self) -> None:
        """Leave the latched vent the board boots in (and enters on any fault)."""
        self.request(MSG_ARM, b"", MSG_ACK)
        self.armed = True

    def command(self, kpa) -> None:
        """One sample's setpoints, already limited by `PressureSafety`; returns after the reply."""
        kpa = np.asarray(kpa, dtype=float).reshape(CHAMBERS)
        if not np.all(np.isfinite(kpa)) or kpa.min() < 0 or kpa.max() > self.options.max_kpa:
            raise RobotFault(f"setpoints {np.round(kpa, 2).tolist()} kPa are outside 0-{self.options.max_kpa:g} kPa: "
                             "commands pass PressureSafety before the driver, and nothing was sent")
        if not self.armed:
            raise RobotFault("the valve board is not armed (it vented): arm it first")
        payload = struct.pack(f">{CHAMBERS}H", *np.round(kpa * 10).astype(int))
        start = time.monotonic()
        telemetry = self._telemetry(self.request(MSG_SET, payload, MSG_TELEMETRY))
        self.round_trip_s = time.monotonic() - start
        if telemetry.state != STATE_ACTIVE:
            self.armed = False
            raise RobotFault(f"the valve board vented every chamber: {telemetry.why}")

    def read(self) -> np.ndarray:
        """The measured pressures of the last reply, or of a READ when nothing was asked yet."""
        if self.telemetry is None:
            self.refresh()
        return self.measured.copy()

    def measure(self) -> np.ndarray:
        """The measured pressures now (a READ)."""
        return np.array(self.refresh().kpa)

    def refresh(self) -> Telemetry:
        """The board's state and pressures now (a READ); a valid frame, so it keeps the host alive."""
        return self._telemetry(self.request(MSG_READ, b"", MSG_TELEMETRY))

    def vent(self) -> None:
        """STOP, then telemetry until it shows every fill valve closed and every vent open."""
        if self.port is None:
            return
        with self._lock:
            self._vent()

    def _vent(self) -> None:
        self.armed = False  # the firmware latches the STOP until the next explicit arm
        try:
            self.port.write(bytes([STOP]))
            self.port.flush()
        except LINK_ERRORS as exc:
            self.broken = True
            raise RobotFault(f"valve link: cannot send STOP to {self.options.port}: {exc}") from None
        deadline = time.monotonic() + max(self.options.read_timeout_s, 0.05)
        while True:
            telemetry = self.refresh()
            if telemetry.vented:
                return
            if time.monotonic() >= deadline:
                self.broken = True
                raise RobotFault(f"the valve board at {self.options.port} did not confirm venting: valves fill "
                                 f"{telemetry.fill_open:06b} vent {telemetry.vent_open:06b}")

    def describe(self) -> dict:
        info = {"where": self.options.port, **(self.banner.as_dict() if self.banner else {})}
        if self.telemetry is not None:
            t = self.telemetry
            info.update(state="active" if t.state == STATE_ACTIVE else f"vented: {t.why}",
                        setpoints_clamped=t.clamped, bad_frames_at_board=t.bad_frames)
        info.update(bad_frames_at_host=self.deframer.rejected + self.malformed)
        return info

    # -- frames ---------------------------------------------------------------------------------
    def _telemetry(self, payload: bytes) -> Telemetry:
        telemetry = Telemetry.parse(payload)
        if telemetry is None:  # request() only returns well-sized telemetry; a guard costs nothing
            raise RobotFault("valve link: a telemetry reply of the wrong size")
        self.telemetry = telemetry
        self.measured = np.array(telemetry.kpa)
        return telemetry

    def _send(self, kind: int, payload: bytes = b"") -> int:
        self._seq = self._seq % 255 + 1  # 0 is the firmware's own frames
        try:
            self.port.write(encode(self._seq, kind, payload))
        except LINK_ERRORS as exc:
            self.broken = True
            raise RobotFault(f"valve link: cannot send to {self.options.port}: {exc}") from None
        return self._seq

    def _receive(self, wanted: Callable[[Frame], bool], until: float, heard: bytearray | None = None) -> Frame | None:
        while True:
            try:
                data = self.port.read(max(1, self.port.in_waiting))
            except LINK_ERRORS as exc:
                self.broken = True
                raise RobotFault(f"valve link: cannot read from {self.options.port}: {exc}") from None
            if heard is not None:
                heard += data
            for frame in self.deframer.feed(data):
                if frame.kind == MSG_FAULT and frame.seq == 0 and len(frame.payload) == 2:
                    self.fault = (frame.payload[0], frame.payload[1])
                elif frame.kind == MSG_BANNER and frame.seq == 0 and self.banner is not None:
                    self.reset = Banner.parse(frame.payload)  # the board booted again on its own
                    self.restarted = True
                    self.broken = True
                    return None
                elif wanted(frame):
                    return frame
            if time.monotonic() >= until:
                return None

    def request(self, kind: int, payload: bytes, reply: int) -> bytes:
        """Send one command and return the payload of its reply; RobotFault if none comes."""
        with self._lock:
            return self._request(kind, payload, reply)

    def _request(self, kind: int, payload: bytes, reply: int) -> bytes:
        seq = self._send(kind, payload)

        def answer(frame: Frame) -> bool:
            if frame.seq != seq or frame.kind not in (reply, MSG_ERROR):
                return False
            if frame.kind == MSG_TELEMETRY and Telemetry.parse(frame.payload) is None or \
                    frame.kind == MSG_ERROR and len(frame.payload) != 2:
                self.malformed += 1  # a good CRC around the wrong payload: dropped
                return False
            return True

        frame = self._receive(answer, time.monotonic() + self.options.read_timeout_s)
        if self.restarted:
            cause = "its watchdog" if self.reset and self.reset.watchdog_reset else "a reset"
            raise RobotFault(f"the valve board restarted ({cause}): every chamber vented, and it must be armed again")
        if frame is None:
            self.broken = True
            raise RobotFault(f"valve link: no reply to {chr(kind)!r} from {self.options.port} within "
                             f"{self.options.read_timeout_s:g} s ({self.deframer.rejected + self.malformed} "
                             "malformed frames so far)")
        if frame.kind == MSG_ERROR:
            raise RobotFault(f"the valve board refused {chr(kind)!r}: {ERRORS.get(frame.payload[1], frame.payload[1])}")
        return frame.payload
