"""`gaitctl rig check`: is this rig the one its profile describes, and can it run?

Opens the link, reads what the hardware says about itself (the coil firmware's banner and
compiled-in limits; each servo's answer and position), compares it with the profile and
connects the profile's tracker. Nothing moves and no coil is driven unless `actuate` is set:
then the coils play two gentle periods, or the servos go to their rest pose at the slew
limit and report where they arrived.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import registry
from .errors import GaitctlError
from .profiles import CoilProfile, RigProfile, ServoProfile, load_profile

_GENTLE_FIELD_MT, _GENTLE_F_HZ = 5.0, 2.0
_ARRIVED_UNITS = 10  # an AX-12 settles within a few units of its goal under no load


@dataclass(frozen=True)
class Check:
    what: str
    ok: bool
    detail: str


def check_rig(path: str | Path, actuate: bool = False) -> tuple[RigProfile, list[Check]]:
    """The profile's checks: its own kind's section (`RigProfile.rig_check`, built in or a
    plugin's) for a real rig, then its tracker."""
    profile = load_profile(path)
    checks = [Check("profile", True, f"{path}: rig {profile.rig!r}, {profile.kind}"
                                     f"{', simulated' if profile.simulated else ''}")]
    if not profile.exclusive:
        checks.append(Check("link", True, "a simulator: there is nothing to open"))
    else:
        checks += profile.rig_check(actuate)
    checks += _tracker(profile)
    return profile, checks


def coil_section(profile: CoilProfile, actuate: bool) -> list[Check]:
    from .hardware.coil import STATE_DONE, STATE_IDLE, STATE_STOPPED, STATES, CoilController, Gait, limit_mismatches

    controller = CoilController(profile)
    try:
        banner = controller.connect()
    except GaitctlError as exc:
        return [Check("link", False, str(exc))]
    facts = banner.as_dict()
    checks = [Check("link", True, f"{profile.port} at {profile.baud} baud: coil controller firmware "
                                  f"{facts['firmware']}, protocol {facts['protocol']}"),
              Check("firmware limits", True, f"{facts['coil_limit_a']:g} A per coil, {facts['field_limit_mt']:g} mT, "
                                             f"{facts['max_frequency_hz']:g} Hz, full duty "
                                             f"{facts['full_scale_current_a']:g} A, host deadline "
                                             f"{facts['host_deadline_ms']} ms")]
    try:
        mismatches = limit_mismatches(banner, profile)
        checks += ([Check("profile vs firmware", False, problem) for problem in mismatches]
                   or [Check("profile vs firmware", True, "the profile states the firmware's limits")])
        if banner.watchdog_reset:
            checks.append(Check("last reset", False, "the board last reset by its watchdog: the firmware hung"))
        elif not banner.reset_cause_known:
            checks.append(Check("last reset", True, "unknown: the board's bootloader clears the reset cause, so a "
                                                    "watchdog reset cannot be reported (docs/rigs.md: optiboot)"))
        if actuate and all(c.ok for c in checks):
            controller.calibrate()
            controller.arm()
            field = min(_GENTLE_FIELD_MT, profile.limits.field_mt)
            played = controller.play(Gait(field, _GENTLE_F_HZ, 30.0, 60.0, periods=2))
            checks.append(Check("actuate", True, f"played 2 periods at {field:g} mT, {_GENTLE_F_HZ:g} Hz: "
                                                 f"{played.telemetry.samples} samples, peak "
                                                 f"{played.telemetry.peak_ma / 1000:.2f} A"))
        else:
            state = controller.heartbeat().state
            checks.append(Check("controller", state in (STATE_IDLE, STATE_DONE, STATE_STOPPED),
                                f"{STATES.get(state, state)}; nothing was driven"))
    except GaitctlError as exc:
        checks.append(Check("controller", False, str(exc)))
    finally:
        controller.close()
    return checks


def servo_section(profile: ServoProfile, actuate: bool) -> list[Check]:
    from .hardware.dynamixel import DynamixelBus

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
    from .quadratot.safety import ServoSafety

    safety = ServoSafety(profile)
    bus.open()
    bus.rest(safety)
    arrived = np.abs(np.array(bus.read()) - safety.home)
    return Check("actuate", bool(np.all(arrived <= _ARRIVED_UNITS)),
                 f"moved to the rest pose at {profile.limits.slew_units_per_s:g} units/s; largest miss "
                 f"{int(arrived.max())} units")


def _tracker(profile: RigProfile) -> list[Check]:
    if profile.tracker is None:
        return [Check("tracker", True, "the profile names none: recipes name their own")]
    kind = profile.tracker["kind"]
    cls = registry.resolve("trackers", kind)
    tracker = cls(cls.Config(**{k: v for k, v in profile.tracker.items() if k != "kind"}), space=None)
    try:
        tracker.connect()
    except (GaitctlError, OSError) as exc:
        return [Check(f"tracker {kind}", False, str(exc))]
    finally:
        tracker.close()
    return [Check(f"tracker {kind}", True, "ready")]
