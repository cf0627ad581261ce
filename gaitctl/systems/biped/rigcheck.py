"""`gaitctl rig check`'s section for the biped's rig: the servo controller (Maestro errors, or
each AX-12's ping and model) and the BNO055 (chip id, self-test, calibration, a reading),
against the profile. With `actuate`: each ankle moved gently to zero, and the Maestro's own
serial timeout seen to send every channel home."""

from __future__ import annotations


from gaitctl.core.errors import GaitctlError
from gaitctl.rigs.check import Check

from .rigprofile import ANKLES, BipedProfile
from .rigrobot import open_imu
from .rigsafety import AnkleChokePoint
from .rigservos import AnkleBus

AX12_MODEL = 12  # the AX-12's model number (control table address 0)


def biped_section(profile: BipedProfile, actuate: bool) -> list[Check]:
    return _servo_checks(profile, actuate) + _imu_checks(profile)


def _servo_checks(profile: BipedProfile, actuate: bool) -> list[Check]:
    s = profile.servos
    if s.driver == "dynamixel":
        return _ax12_checks(profile, actuate)
    from gaitctl.rigs.maestro import error_names

    ankles = AnkleBus(profile)  # as a run opens it: the Maestro's own speed limit set too
    try:
        ankles.open()
    except GaitctlError as exc:
        return [Check("servos", False, str(exc))]
    bus = ankles.bus
    checks = []
    try:
        bits = bus.errors_at_open
        checks.append(Check("servos", True, f"Pololu Maestro on {s.port} ({s.protocol} protocol), errors latched "
                                            f"before: {', '.join(error_names(bits)) or 'none'}"))
        checks += _positions(profile, bus.read())
        if actuate and all(c.ok for c in checks):
            checks.append(_to_zero(profile, ankles))
            zeros = [int(round(a.zero)) for a in s.ankles]
            ok, detail = bus.check_timeout(s.serial_timeout_s, homes=zeros)
            checks.append(Check("serial timeout", ok, detail))
    except GaitctlError as exc:
        checks.append(Check("servos", False, str(exc)))
    finally:
        try:
            if actuate:  # what moved goes limp again; without --actuate nothing was sent to move
                bus.limp()
        except GaitctlError as exc:
            checks.append(Check("limp", False, str(exc)))
        ankles.close()
    return checks


def _positions(profile: BipedProfile, found: list[int]) -> list[Check]:
    """Each ankle's target now (a Maestro's pulse, 0 when off; an AX-12's position) against min-max."""
    checks = []
    for name, servo, value in zip(ANKLES, profile.servos.ankles, found):
        where = f"{profile.servos.address} {getattr(servo, profile.servos.address)}"
        if profile.servos.driver == "maestro" and value == 0:
            checks.append(Check(f"ankle {name}", True, f"{where}: no pulses (limp)"))
            continue
        inside = servo.min <= value <= servo.max
        checks.append(Check(f"ankle {name}", inside, f"{where} at {value} ({servo.rad(value):+.3f} rad), range "
                                                     f"{servo.min:g}-{servo.max:g}" + ("" if inside else
                                                                                        ": outside its range")))
    return checks


def _to_zero(profile: BipedProfile, bus: AnkleBus) -> Check:
    """From where each ankle is to zero through the choke point, at the rate limit."""
    choke = AnkleChokePoint(profile)
    choke.start_at(bus.present_rad())
    bus.play(choke.to_zero())
    zeros = [int(round(a.zero)) for a in profile.servos.ankles]
    return Check("actuate", True, f"every ankle moved to zero ({zeros}) at {profile.limits.rate_rad_s:g} rad/s")


def _ax12_checks(profile: BipedProfile, actuate: bool) -> list[Check]:
    bus = AnkleBus(profile)
    from gaitctl.rigs.dynamixel import DynamixelBus

    from .rigservos import ax12_bus_profile

    dxl = DynamixelBus(ax12_bus_profile(profile))
    try:
        dxl.connect()
    except GaitctlError as exc:
        return [Check("servos", False, str(exc))]
    checks = [Check("servos", True, f"AX-12 bus on {profile.servos.port} at {profile.servos.line_rate} baud")]
    try:
        for name, servo in zip(ANKLES, profile.servos.ankles):
            model, result, _ = dxl.packets.ping(dxl.port, servo.id)
            if result != 0:
                checks.append(Check(f"ankle {name}", False, f"id {servo.id} does not answer a ping"))
            elif model != AX12_MODEL:
                checks.append(Check(f"ankle {name}", False, f"id {servo.id} is model {model}, not an AX-12"))
        if all(c.ok for c in checks):
            checks += _positions(profile, dxl.read())
        if actuate and all(c.ok for c in checks):
            dxl.close()
            bus.open()  # writes the angle limits, torque on, the guardian started
            checks.append(_to_zero(profile, bus))
    except GaitctlError as exc:
        checks.append(Check("servos", False, str(exc)))
    finally:
        link = bus.bus or dxl
        unconfirmed = link.torque_off() if link.port is not None else []
        bus.close()
        dxl.close()
    if unconfirmed:
        checks.append(Check("torque off", False, f"servo ids {unconfirmed} did not confirm torque off"))
    return checks


def _imu_checks(profile: BipedProfile) -> list[Check]:
    try:
        imu = open_imu(profile)
    except GaitctlError as exc:
        return [Check("imu", False, str(exc))]
    try:
        status = imu.status()
        working = status["system"] == "sensor fusion running" and status["error"] == "none"
        checks = [Check("imu", working, f"BNO055 (chip id 0xA0) on {profile.imu.port}, {profile.imu.mode} mode: "
                                        f"{status['system']}, error {status['error']}")]
        tested = status["self_test"]
        needed = ("microcontroller", "gyroscope", "accelerometer") + (("magnetometer",) if profile.imu.mode == "ndof"
                                                                      else ())
        failed = [part for part in needed if not tested[part]]
        checks.append(Check("imu self-test", not failed, f"failed: {', '.join(failed)}" if failed else
                            "passed: " + ", ".join(needed)))
        calibration = status["calibration"]
        checks.append(Check("imu calibration", True, ", ".join(f"{part} {level}/3" for part, level in
                                                               calibration.items())))
        _, roll, rate = imu.read()
        roll = profile.imu.sign * roll - profile.imu.bias.roll_rad
        rate = profile.imu.sign * rate - profile.imu.bias.roll_rate_rad_s
        upright = abs(roll) < profile.limits.fall_roll_rad
        checks.append(Check("imu reading", upright, f"roll {roll:+.3f} rad, rate {rate:+.3f} rad/s" +
                            ("" if upright else f": beyond fall_roll_rad {profile.limits.fall_roll_rad:g}; is the "
                                                "robot standing, and the axis and sign right?")))
    except GaitctlError as exc:
        checks = [Check("imu", False, str(exc))]
    finally:
        imu.close()
    return checks


class BipedRig(BipedProfile):
    """The biped rig's profile kind as registered (`biped`): the profile, checked by
    `biped_section` and calibrated by `rigcalibrate.calibrate`. Apart from the schema, so that
    the modules the check uses can import the schema without importing themselves back."""

    def rig_check(self, actuate: bool) -> list[Check]:
        return biped_section(self, actuate)

    def rig_calibrate(self, path, request) -> None:
        from .rigcalibrate import calibrate

        calibrate(path, request)
