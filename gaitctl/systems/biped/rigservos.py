"""The biped's four ankle servos behind one interface, on a Pololu Maestro or an AX-12 bus.

Both hold limits of their own: the Maestro its speed limit (set on opening) and its
channels' range and serial timeout (its settings, checked by `gaitctl rig check`); AX-12s
their angle-limit registers, which `DynamixelBus.open` writes from the profile. AX-12s have
no watchdog, so `DynamixelBus` starts a `Guardian` child that turns their torque off if this
process dies.
"""

from __future__ import annotations

import time

from gaitctl.core.errors import GaitctlError
from gaitctl.rigs.servo_profile import ServoProfile

from .rigprofile import ANKLES, BipedProfile

def ax12_bus_profile(profile: BipedProfile) -> ServoProfile:
    """The ankle servos as the AX-12 driver's profile: its angle limits are the ankles' min-max."""
    s = profile.servos
    servos = [{"name": name, "id": a.id, "min": int(round(a.min)), "max": int(round(a.max)),
               "home": int(round(a.zero))} for name, a in zip(ANKLES, s.ankles)]
    fastest = max(profile.limits.rate_rad_s * a.units_per_rad for a in s.ankles)
    return ServoProfile(rig=profile.rig, kind="servo", port=s.port, baud=s.line_rate, read_timeout_s=s.read_timeout_s,
                        write_timeout_s=s.write_timeout_s, servos=servos, body_length_m=1.0,
                        limits={"slew_units_per_s": fastest, "control_hz": profile.limits.control_hz, "ramp_s": 0.0})


class AnkleBus:
    """open, write (targets in ANKLES order), read, limp, close."""

    def __init__(self, profile: BipedProfile):
        self.profile = profile
        self.driver = profile.servos.driver
        self.bus = None

    @property
    def port(self) -> str:
        return self.profile.servos.port

    def open(self) -> None:
        s = self.profile.servos
        if self.driver == "maestro":
            from gaitctl.rigs.maestro import MaestroBus

            self.bus = MaestroBus(s.port, [a.channel for a in s.ankles], baud=s.line_rate, protocol=s.protocol,
                                  device_number=s.device_number, crc=s.crc, read_timeout_s=s.read_timeout_s,
                                  write_timeout_s=s.write_timeout_s)
            self.bus.open()
            # the Maestro's own speed limit, in 0.25 us per 10 ms: the rate limit a second time
            fastest = max(self.profile.limits.rate_rad_s * a.units_per_rad for a in s.ankles)
            self.bus.set_speed_acceleration(max(1, int(fastest / 100.0)), 0)
        else:
            from gaitctl.rigs.dynamixel import DynamixelBus

            self.bus = DynamixelBus(ax12_bus_profile(self.profile))  # it starts its guardian before torque on
            self.bus.open()

    def write(self, targets: list[int]) -> None:
        self.bus.write(targets)

    def read(self) -> list[int]:
        return list(self.bus.read())

    def present_rad(self) -> list[float]:
        """Where each ankle is, in rad, read back from the servos: a choke point starts its ramps
        there (`AnkleChokePoint.start_at`). A Maestro channel that is off reads 0 and its place
        is unknown: it counts as zero, and the Maestro sends a channel's first target after off
        at once, whatever its speed limit, so the operator levels the feet before the rig arms."""
        off = 0 if self.driver == "maestro" else None  # an AX-12's 0 is a position like any other
        return [0.0 if p == off else a.rad(p) for a, p in zip(self.profile.servos.ankles, self.read())]

    def play(self, ticks: list[list[int]]) -> None:
        """Send a choke point's ticks (`AnkleChokePoint.to_pose`, `jog`) one a control period, each
        deadline a whole number of periods from the first: the one way the ankles move between poses."""
        period = 1.0 / self.profile.limits.control_hz
        start = time.monotonic()
        for i, targets in enumerate(ticks):
            self.write(targets)
            delay = start + (i + 1) * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    def arm(self) -> None:
        """Torque on again after a limp (AX-12s; a Maestro drives again on its next target)."""
        if self.driver == "dynamixel" and not self.bus.armed:
            self.bus.arm()

    def limp(self) -> None:
        """Torque off: no pulses from the Maestro, torque off confirmed in every AX-12."""
        if self.bus is None:
            return
        if self.driver == "maestro":
            self.bus.limp()
            return
        unconfirmed = self.bus.torque_off()
        if unconfirmed:
            raise GaitctlError(f"ankle servo ids {unconfirmed} on {self.port} did not confirm torque off: they may "
                               "still hold their last goal; switch the rig's power off")

    def close(self) -> None:
        if self.bus is not None:
            self.bus.close()
            self.bus = None
