"""`gaitctl rig check`'s section for a Dynamixel servo bus: each servo's answer and position
against the profile; with `actuate`, the rest pose reached at the slew limit."""

from __future__ import annotations

import numpy as np

from gaitctl.core.errors import GaitctlError

from .check import Check
from .servo_profile import ServoProfile

_ARRIVED_UNITS = 10  # an AX-12 settles within a few units of its goal under no load


def servo_section(profile: ServoProfile, actuate: bool) -> list[Check]:
    from .dynamixel import DynamixelBus

    bus = DynamixelBus(profile)
    try:
        bus.connect()
    except GaitctlError as exc:
        return [Check("link", False, str(exc))]
    checks = [Check("link", True, f"{profile.port} at {profile.baud} baud")]
    try:
        limits = {s.name: s for s in profile.servos}
        for name, servo_id, position in bus.probe():
            servo = limits[name]
            if position is None:
                checks.append(Check(f"servo {name}", False, f"id {servo_id} does not answer"))
            else:
                inside = servo.min <= position <= servo.max
                checks.append(Check(f"servo {name}", inside, f"id {servo_id} at {position}, range "
                                    f"{servo.min}-{servo.max}" + ("" if inside else ": outside its range")))
        if actuate and all(c.ok for c in checks):
            checks.append(_home_servos(profile, bus))
    except GaitctlError as exc:
        checks.append(Check("servos", False, str(exc)))
    finally:
        unconfirmed = bus.torque_off()
        bus.close()
    if unconfirmed:
        checks.append(Check("torque off", False, f"servo ids {unconfirmed} did not confirm torque off"))
    return checks


def _home_servos(profile: ServoProfile, bus) -> Check:
    from .servo_safety import ServoSafety

    safety = ServoSafety(profile)
    bus.open()
    bus.rest(safety)
    arrived = np.abs(np.array(bus.read()) - safety.home)
    return Check("actuate", bool(np.all(arrived <= _ARRIVED_UNITS)),
                 f"moved to the rest pose at {profile.limits.slew_units_per_s:g} units/s; largest miss "
                 f"{int(arrived.max())} units")


class ServoRig(ServoProfile):
    """The servo bus's profile kind as registered (`servo`): the profile, checked by `servo_section`."""

    def rig_check(self, actuate: bool) -> list[Check]:
        return servo_section(self, actuate)
