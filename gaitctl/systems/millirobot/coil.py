"""The millirobot coil rig's controller: firmware/coil_controller on an Arduino, over pyserial.

Frames follow firmware/coil_controller/protocol.h in the framing of gaitctl/rigs/framing.py
(seq, type, payload, CRC-16/XMODEM, byte-stuffed between FLAG bytes). Opening the port resets the board, so `open` asks for the ready banner until
it comes, checks the firmware's compiled-in limits against the profile and sends the
calibration. `play` starts a gait and heartbeats until the firmware reports the periods
played; a missing or corrupt reply, a fault frame or a dead port is a RobotFault (a failed
trial with its reason). The safe state is the out-of-band STOP byte, then ZERO; a host that
dies without it is covered by the firmware, which zeroes the coils after its deadline.
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import serial

from gaitctl.core.errors import Aborted, GaitctlError, RobotFault, RobotLost
from gaitctl.rigs.framing import (  # noqa: F401 (the board's protocol names)
    ESC, FLAG, MAX_PAYLOAD, RESET_CAUSE_UNKNOWN, RESET_CAUSE_WATCHDOG, STOP, Deframer, Frame, encode)
from gaitctl.rigs.link import LINK_ERRORS, Link

from .profile import CoilProfile
from .waveform import CONTROL_RATE_HZ

# protocol.h, value for value (tests/test_coil_rig.py compares them)
PROTOCOL_VERSION = 2
MSG_QUERY, MSG_CALIBRATE, MSG_ARM, MSG_GAIT, MSG_DRIVE, MSG_HEARTBEAT, MSG_ZERO = b"QCRGDHZ"
MSG_BANNER, MSG_ACK, MSG_TELEMETRY, MSG_FAULT, MSG_ERROR = b"BATFE"
STATE_IDLE, STATE_PLAYING, STATE_DONE, STATE_TRIPPED, STATE_STOPPED, STATE_ESTOP, STATE_HOT = range(7)
# The e-stop is a person's: the run never arms the coils again by itself after it (a retry
# would, some 2 s after its release); the operator is asked, and an unattended run pauses.
ESTOP = "the e-stop was pressed: the coils are zeroed; release it when the rig is safe, then retry"
FLAG_FIELD_CLAMPED, FLAG_FREQUENCY_CLAMPED, FLAG_CURRENT_CLAMPED, FLAG_RX_OVERFLOW = 0x01, 0x02, 0x04, 0x08
ERR_CRC, ERR_LENGTH, ERR_TYPE, ERR_NOT_CALIBRATED, ERR_VALUE, ERR_STOPPED, ERR_ESTOP, ERR_HOT = range(1, 9)

STATES = {STATE_IDLE: "idle", STATE_PLAYING: "playing", STATE_DONE: "done",
          STATE_TRIPPED: "tripped: the host fell silent", STATE_STOPPED: "stopped (latched until armed)",
          STATE_ESTOP: "the e-stop is pressed (or the drivers are powering up after it)",
          STATE_HOT: "a coil used up its heat budget (I^2 t)"}
ERRORS = {ERR_CRC: "bad CRC", ERR_LENGTH: "bad length", ERR_TYPE: "unknown message",
          ERR_NOT_CALIBRATED: "not calibrated", ERR_VALUE: "value out of range",
          ERR_STOPPED: "stopped: not armed, or a STOP followed the request",
          ERR_ESTOP: "the e-stop is pressed, or the drivers are still powering up after it",
          ERR_HOT: "a coil is still above half its heat budget: let it cool"}
WATCHDOG_RESET = 0x08  # WDRF in MCUSR
_MCUSR_CAUSES = ((WATCHDOG_RESET, "watchdog"), (0x04, "brown-out"), (0x01, "power-on"), (0x02, "reset pin"),
                 (0x10, "JTAG"))
MAX_SWEEP_DEG = 327.67  # |alpha2 - alpha1| the firmware's 16-bit sweep can hold
MAX_ANGLE_DEG = 180.0  # |alpha1|, |alpha2| the firmware takes
_BANNER = struct.Struct(">5B8HB")
_TELEMETRY = struct.Struct(">BBIHHH6bB")
_QUERY_EVERY_S = 0.25
_STALLED_S = 1.0


@dataclass(frozen=True)
class Banner:
    protocol: int
    major: int
    minor: int
    coils: int
    first_address: int
    sample_rate_hz: int
    coil_limit_ma: int
    full_scale_ma: int
    field_limit_ut: int
    max_frequency_mhz: int
    deadline_ms: int
    continuous_ma: int
    heat_a2s: int
    reset_cause: int

    @classmethod
    def parse(cls, payload: bytes) -> Banner:
        if len(payload) != _BANNER.size:
            raise GaitctlError(f"the coil controller's banner has {len(payload)} bytes, not {_BANNER.size}: "
                               "flash the firmware that matches this gaitctl")
        return cls(*_BANNER.unpack(payload))

    @property
    def version(self) -> str:
        return f"{self.major}.{self.minor}"

    @property
    def watchdog_reset(self) -> bool:
        """The watchdog reset the board: its interrupt's mark, which no bootloader clears, or
        MCUSR's flag where the bootloader passed MCUSR on."""
        return bool(self.reset_cause & RESET_CAUSE_WATCHDOG) or (
            self.reset_cause_known and bool(self.reset_cause & WATCHDOG_RESET))

    @property
    def reset_cause_known(self) -> bool:
        """MCUSR reached the firmware (the stock bootloader clears it)."""
        return not self.reset_cause & RESET_CAUSE_UNKNOWN

    @property
    def reset_cause_text(self) -> str:
        if self.watchdog_reset:
            return "watchdog"
        if not self.reset_cause_known:
            return "unknown (the bootloader clears MCUSR)"
        return next((name for bit, name in _MCUSR_CAUSES if self.reset_cause & bit), "unknown")

    def as_dict(self) -> dict[str, object]:
        return {"firmware": self.version, "protocol": self.protocol, "sample_rate_hz": self.sample_rate_hz,
                "coil_limit_a": self.coil_limit_ma / 1000, "full_scale_current_a": self.full_scale_ma / 1000,
                "field_limit_mt": self.field_limit_ut / 1000, "max_frequency_hz": self.max_frequency_mhz / 1000,
                "host_deadline_ms": self.deadline_ms, "continuous_current_a": self.continuous_ma / 1000,
                "heat_budget_a2s": self.heat_a2s,
                "reset_cause": self.reset_cause_text,
                "last_reset_by_watchdog": True if self.watchdog_reset else False if self.reset_cause_known else None}


@dataclass(frozen=True)
class Telemetry:
    state: int
    flags: int
    samples: int
    periods: int
    rejected: int
    peak_ma: int
    duty: tuple[int, ...]
    heat_percent: int  # the hottest coil's I^2 t, in % of its budget

    @classmethod
    def parse(cls, payload: bytes) -> Telemetry:
        state, flags, samples, periods, rejected, peak, *duty, heat = _TELEMETRY.unpack(payload)
        return cls(state, flags, samples, periods, rejected, peak, tuple(duty), heat)


@dataclass(frozen=True)
class Gait:
    """What the firmware plays: the millirobot waveform for `periods` periods."""

    b_max_mt: float
    f_hz: float
    alpha1_deg: float
    alpha2_deg: float
    periods: int

    def payload(self) -> bytes:
        if max(abs(self.alpha1_deg), abs(self.alpha2_deg)) > MAX_ANGLE_DEG:
            raise RobotFault(f"gait {self} points the field beyond +-{MAX_ANGLE_DEG:g} deg, which the coil "
                             "controller refuses")
        if abs(self.alpha2_deg - self.alpha1_deg) > MAX_SWEEP_DEG:
            raise RobotFault(f"gait {self} sweeps the field through more than {MAX_SWEEP_DEG} deg, beyond the "
                             "coil controller's range")
        try:
            return struct.pack(">HHhhH", round(self.b_max_mt * 1000), round(self.f_hz * 1000),
                               round(self.alpha1_deg * 100), round(self.alpha2_deg * 100), self.periods)
        except (struct.error, ValueError, OverflowError):
            raise RobotFault(f"gait {self} cannot be sent to the coil controller (out of its number range)") from None


HEARTBEAT_COLUMNS = ("t_s", "samples", "peak_a", *(f"duty_{k}" for k in range(1, 7)), "heat_percent")


@dataclass(frozen=True)
class Played:
    telemetry: Telemetry
    flags: int  # everything clamped, from the acknowledgement and the heartbeats
    seconds: float
    heartbeats: np.ndarray  # the firmware's account at each heartbeat: HEARTBEAT_COLUMNS, duty as a fraction of full


def limit_mismatches(banner: Banner, profile: CoilProfile) -> list[str]:
    """Why this firmware must not drive this profile's rig; empty when they agree."""
    problems = []
    if banner.protocol != PROTOCOL_VERSION:
        problems.append(f"the firmware speaks protocol {banner.protocol}, gaitctl speaks {PROTOCOL_VERSION}: "
                        "flash firmware/coil_controller from this release")
    if banner.coils != 6 or banner.sample_rate_hz != CONTROL_RATE_HZ:
        problems.append(f"the firmware drives {banner.coils} coils at {banner.sample_rate_hz} Hz; "
                        f"the waveform needs 6 coils at {CONTROL_RATE_HZ:g} Hz")
    if abs(banner.coil_limit_ma - 1000 * profile.limits.coil_current_a) > 0.5:
        problems.append(f"the firmware clamps every coil at {banner.coil_limit_ma / 1000:g} A but the profile's "
                        f"limits.coil_current_a is {profile.limits.coil_current_a:g} A: state the firmware's limit "
                        "in the profile, or change config.h and reflash")
    if abs(banner.full_scale_ma - 1000 * profile.calibration.full_scale_current_a) > 0.5:
        problems.append(f"the firmware takes full duty as {banner.full_scale_ma / 1000:g} A but the profile's "
                        f"calibration.full_scale_current_a is {profile.calibration.full_scale_current_a:g} A")
    if 1000 * profile.limits.field_mt > banner.field_limit_ut:
        problems.append(f"the profile allows {profile.limits.field_mt:g} mT but the firmware clamps the field at "
                        f"{banner.field_limit_ut / 1000:g} mT")
    limits = profile.limits
    if 1000 * limits.coil_continuous_a > banner.continuous_ma + 0.5 or limits.coil_heat_a2s > banner.heat_a2s:
        problems.append(f"the profile allows {limits.coil_continuous_a:g} A continuous and {limits.coil_heat_a2s:g} A^2 s "
                        f"above it, the firmware at most {banner.continuous_ma / 1000:g} A and {banner.heat_a2s} A^2 s")
    if 1000 * profile.heartbeat_s > banner.deadline_ms / 2:
        problems.append(f"heartbeat_s {profile.heartbeat_s:g} s is too slow for the firmware's "
                        f"{banner.deadline_ms} ms host deadline (at most half of it)")
    return problems


def calibration_payload(profile: CoilProfile) -> bytes:
    """Coil current per mT of field along y and z (the waveform's plane), in 0.1 mA per mT, then
    the profile's heating limits (the firmware takes them if at most its own)."""
    gains = np.linalg.pinv(profile.actuation)[:, 1:] * 10_000  # (6 x 2), A per mT -> 0.1 mA per mT
    if np.any(np.abs(gains) > 32767):
        raise GaitctlError("the actuation matrix needs more than 3.2 A per mT in a coil, beyond the firmware's range")
    heat = struct.pack(">HH", round(1000 * profile.limits.coil_continuous_a), round(profile.limits.coil_heat_a2s))
    return b"".join(struct.pack(">hh", *np.round(row).astype(int)) for row in gains) + heat


class CoilController(Link):
    device = "coil controller"

    def __init__(self, profile: CoilProfile):
        self.profile = profile
        self.port: serial.SerialBase | None = None
        self.banner: Banner | None = None
        self.deframer = Deframer()
        self.fault: int | None = None  # the last state the firmware reported in a fault frame
        self.reset: Banner | None = None  # the banner of a reset the board went through on its own
        self.armed = False
        self._seq = 0

    # -- link ---------------------------------------------------------------------------------
    def open(self) -> Banner:
        """Connect, refuse firmware whose limits disagree with the profile, calibrate and arm."""
        banner = self.connect()
        try:
            problems = limit_mismatches(banner, self.profile)
            if problems:
                raise GaitctlError(f"the coil controller at {self.profile.port} does not match profile "
                                   f"{self.profile.rig!r}:\n  " + "\n  ".join(problems))
            self.calibrate()
            self.arm()
        except BaseException:
            self.close()
            raise
        return banner

    def calibrate(self) -> None:
        self.request(MSG_CALIBRATE, calibration_payload(self.profile), MSG_ACK)

    def arm(self) -> None:
        """Leave the latched stop the board boots in (and enters on STOP, e-stop or overheating)."""
        self.request(MSG_ARM, b"", MSG_ACK)
        self.armed = True

    def connect(self) -> Banner:
        """Open the port and wait for the ready banner; nothing is sent that drives a coil."""
        p = self.profile
        try:
            self.port = serial.serial_for_url(p.port, baudrate=p.baud, timeout=p.read_timeout_s,
                                              write_timeout=p.write_timeout_s, exclusive=True)
        except (*LINK_ERRORS, ValueError) as exc:
            raise GaitctlError(f"cannot open the coil controller at {p.port}: {exc}") from None
        try:
            self.banner = None  # a banner before ours is the boot we caused, not a reset mid-trial
            self.banner = self._wait_for_banner()
        except BaseException:
            self.close()
            raise
        return self.banner

    def close(self) -> None:
        if self.port is None:
            return
        self.safe_state()
        try:
            self.port.close()
        except LINK_ERRORS:
            pass  # a port whose device has gone is closed enough
        self.port = None

    def safe_state(self) -> None:
        """STOP, then ZERO. A link too broken for either is already safe: the firmware zeroes
        the coils by itself once the host has been silent for its deadline."""
        if self.port is None:
            return
        self.armed = False  # the firmware latches the STOP until the next explicit arm
        try:
            self.port.write(bytes([STOP]))
            self.port.flush()
            self.request(MSG_ZERO, b"", MSG_ACK)
        except Aborted:
            raise  # a second signal while zeroing: the STOP went first, and the signal is the run's to end it
        except (GaitctlError, *LINK_ERRORS):
            pass

    def _wait_for_banner(self) -> Banner:
        deadline = time.monotonic() + self.profile.boot_timeout_s
        self.port.reset_input_buffer()  # whatever the board said before we listened
        while time.monotonic() < deadline:
            self._send(MSG_QUERY)
            frame = self._receive(lambda f: f.kind == MSG_BANNER, min(deadline, time.monotonic() + _QUERY_EVERY_S))
            if frame is not None:
                return Banner.parse(frame.payload)
        raise GaitctlError(f"no ready banner from the coil controller at {self.profile.port} within "
                           f"{self.profile.boot_timeout_s:g} s: is firmware/coil_controller flashed, and does it "
                           f"talk at {self.profile.baud} baud?")

    def _send(self, kind: int, payload: bytes = b"") -> int:
        self._seq = self._seq % 255 + 1  # 0 is the firmware's own frames
        try:
            self.port.write(encode(self._seq, kind, payload))
        except LINK_ERRORS as exc:
            self.broken = True
            raise RobotFault(f"coil link: cannot send to {self.profile.port}: {exc}") from None
        return self._seq

    def _receive(self, wanted: Callable[[Frame], bool], until: float) -> Frame | None:
        while True:
            try:
                data = self.port.read(max(1, self.port.in_waiting))
            except LINK_ERRORS as exc:
                self.broken = True
                raise RobotFault(f"coil link: cannot read from {self.profile.port}: {exc}") from None
            for frame in self.deframer.feed(data):
                if frame.kind == MSG_FAULT and frame.payload:
                    self.fault = frame.payload[0]
                elif frame.kind == MSG_BANNER and frame.seq == 0 and self.banner is not None:
                    self.reset = Banner.parse(frame.payload)  # the board booted again on its own
                    self.broken = True
                    return None
                elif wanted(frame):
                    return frame
            if time.monotonic() >= until:
                return None

    def request(self, kind: int, payload: bytes, reply: int) -> bytes:
        """Send one command and return the payload of its reply; RobotFault if none comes."""
        seq = self._send(kind, payload)
        frame = self._receive(lambda f: f.seq == seq and f.kind in (reply, MSG_ERROR),
                              time.monotonic() + self.profile.read_timeout_s)
        if self.reset is not None:
            if self.reset.watchdog_reset:  # the firmware hung: as `rig check` does, a person looks first
                raise RobotLost("the coil controller restarted by its watchdog (the firmware hung): the coils were "
                                "zeroed; look at the rig, then retry")
            raise RobotFault("the coil controller restarted (a reset): the coils were zeroed and it must be "
                             "calibrated and armed again")
        if frame is None:
            self.broken = True
            raise RobotFault(f"coil link: no reply to {chr(kind)!r} within {self.profile.read_timeout_s:g} s "
                             f"({self.deframer.rejected} corrupt frames so far)")
        if frame.kind == MSG_ERROR:
            code = frame.payload[1] if len(frame.payload) > 1 else 0
            if code == ERR_ESTOP:
                raise RobotLost(ESTOP)
            raise RobotFault(f"the coil controller refused {chr(kind)!r}: {ERRORS.get(code, code)}")
        return frame.payload

    # -- trials -------------------------------------------------------------------------------
    def heartbeat(self) -> Telemetry:
        return Telemetry.parse(self.request(MSG_HEARTBEAT, b"", MSG_TELEMETRY))

    def play(self, gait: Gait) -> Played:
        """Play the gait to its end, heartbeating; RobotFault as soon as anything is wrong."""
        seconds = gait.periods / min(gait.f_hz, self.banner.max_frequency_mhz / 1000)
        return self._driven(MSG_GAIT, gait.payload(), seconds)

    def drive(self, coil: int, current_a: float, seconds: float) -> Played:
        """One coil alone at a steady current (the firmware clamps it to its limit), for calibration."""
        payload = struct.pack(">BhH", coil, round(1000 * current_a), round(1000 * seconds))
        return self._driven(MSG_DRIVE, payload, seconds)

    def _driven(self, kind: int, payload: bytes, expected: float) -> Played:
        if not self.armed:
            raise RobotFault("the coil controller is not armed (it was stopped): arm it first")
        self.fault = self.reset = None
        flags = self.request(kind, payload, MSG_ACK)[1]
        start = time.monotonic()
        beat = progressed = start
        samples = 0
        heartbeats = []
        while True:
            telemetry = self.heartbeat()
            heartbeats.append((time.monotonic() - start, telemetry.samples, telemetry.peak_ma / 1000,
                               *(d / 127 for d in telemetry.duty), telemetry.heat_percent))
            flags |= telemetry.flags
            if telemetry.samples != samples:
                samples, progressed = telemetry.samples, time.monotonic()
            if STATE_ESTOP in (self.fault, telemetry.state):
                raise RobotLost(ESTOP)
            if self.fault is not None:
                raise RobotFault(f"the coil controller zeroed the coils mid-trial: {STATES.get(self.fault, self.fault)}")
            if telemetry.state == STATE_DONE:
                return Played(telemetry, flags, time.monotonic() - start, np.array(heartbeats, dtype=float))
            if telemetry.state != STATE_PLAYING:
                raise RobotFault(f"the coil controller stopped playing: {STATES.get(telemetry.state, telemetry.state)}")
            # The board's own clock says when it should have ended; the wall clock only catches a
            # board that stopped counting (a simulated one on a loaded machine runs slower than real time).
            if telemetry.samples > (expected + 0.1) * self.banner.sample_rate_hz:
                raise RobotFault(f"the gait should have ended after {expected:.2f} s but is still playing")
            if time.monotonic() - progressed > _STALLED_S:
                raise RobotFault(f"the coil controller played no sample for {_STALLED_S:g} s")
            beat += self.profile.heartbeat_s
            time.sleep(max(0.0, beat - time.monotonic()))
