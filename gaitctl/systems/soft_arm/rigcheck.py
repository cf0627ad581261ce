"""`gaitctl rig check`'s section for the soft arm's pressure rig: the driver's open checks its
devices (the regulators identify themselves and hold the profile's watchdog timeout; the valve
board's banner matches the profile), every sensor reads ~0 kPa vented, and the mocap tracker
sees both tip markers; with `actuate`, each chamber to 10 kPa and back."""

from __future__ import annotations

import time

import numpy as np

from gaitctl.core.errors import GaitctlError
from gaitctl.core.extras import require
from gaitctl.rigs.check import Check

from .rigplay import driver_needs
from .rigprofile import SoftArmProfile

ACTUATE_KPA = 10.0
_TOLERANCE_KPA = 2.0  # how near the measured pressure must come to a 10 kPa setpoint


def soft_arm_section(profile: SoftArmProfile, actuate: bool) -> list[Check]:
    require(f"the soft arm's {profile.driver} driver", *driver_needs(profile))
    driver = profile.driver_instance()
    try:
        driver.open()
    except GaitctlError as exc:
        return [Check("link", False, str(exc))]
    facts = driver.describe()
    checks = [Check("link", True, f"{driver.device} at {driver.where}: "
                                  + ", ".join(f"{k} {v}" for k, v in facts.items() if k not in ("where", "malformed")))]
    try:
        offsets = np.array(profile.calibration.offsets_kpa)
        vented = _mean_reading(driver, 10) - offsets
        worst = float(np.abs(vented).max())
        checks.append(Check("vented", worst <= profile.vented_kpa,
                            "sensors read " + " ".join(f"{v:.1f}" for v in vented) + f" kPa vented (offsets removed; "
                            f"within {profile.vented_kpa:g} kPa expected)"))
        checks.append(_tips(profile))
        if actuate and all(c.ok for c in checks):
            checks += _actuate(profile, driver, offsets)
    except GaitctlError as exc:
        checks.append(Check(driver.device, False, str(exc)))
    finally:
        try:
            driver.vent()
        except GaitctlError as exc:
            checks.append(Check("vent", False, str(exc)))
        driver.close()
    bad = _bad_replies(driver)
    if bad:
        checks.append(Check("replies", True, bad))
    return checks


def _bad_replies(driver) -> str:
    """What the link dropped during the check; empty when nothing."""
    malformed = getattr(driver, "malformed", None)
    if isinstance(malformed, dict):  # the regulators' counter: each asked again
        return f"malformed replies counted and asked again: {dict(malformed)}" if malformed else ""
    dropped = driver.describe().get("bad_frames_at_host", 0)
    return f"{dropped} frames from the board dropped (bad CRC, length or payload)" if dropped else ""


def _mean_reading(driver, samples: int) -> np.ndarray:
    return np.mean([driver.measure() for _ in range(samples)], axis=0)


def _tips(profile: SoftArmProfile) -> Check:
    """Both tip markers seen by the profile's mocap tracker within its max_age_s."""
    from gaitctl.rigs.trackers.mocap import MocapTracker

    config = MocapTracker.Config(**{k: v for k, v in profile.tracker.items() if k != "kind"})
    tracker = MocapTracker(config, space=None)
    try:
        tracker.connect()
        deadline = time.monotonic() + 2.0
        missing = [profile.markers.proximal, profile.markers.distal]
        while missing and time.monotonic() < deadline:
            missing = [m for m in missing if m not in tracker.receiver.latest]
            time.sleep(0.02)
        if missing:
            return Check("tip markers", False, f"motion capture does not see {missing} on port {config.port}")
        seen = [tracker.receiver.position(m, config.max_age_s) for m in (profile.markers.proximal, profile.markers.distal)]
        return Check("tip markers", True, "proximal at " + ", ".join(f"{v:.1f}" for v in seen[0][:2]) +
                     " mm, distal at " + ", ".join(f"{v:.1f}" for v in seen[1][:2]) + " mm")
    except GaitctlError as exc:
        return Check("tip markers", False, str(exc))
    finally:
        tracker.close()


def _actuate(profile: SoftArmProfile, driver, offsets: np.ndarray) -> list[Check]:
    from gaitctl.rigs.pressure import PressureSafety

    limits = profile.limits
    safety = PressureSafety(limits.max_kpa, limits.slew_kpa_per_s, limits.rate_hz)
    level = min(ACTUATE_KPA, limits.max_kpa)
    checks = []
    driver.arm()
    for channel in range(6):
        wanted = np.zeros(6)
        wanted[channel] = level
        reached, deadline = 0.0, time.monotonic() + profile.settle_s
        while time.monotonic() < deadline:
            driver.command(safety.limit(wanted))
            reached = float(driver.read()[channel] - offsets[channel])
            if abs(reached - level) <= _TOLERANCE_KPA:
                break
            time.sleep(1.0 / limits.rate_hz)
        driver.command(safety.limit(np.zeros(6)))
        back, deadline = reached, time.monotonic() + profile.settle_s
        while time.monotonic() < deadline:
            back = float(driver.read()[channel] - offsets[channel])
            if back <= _TOLERANCE_KPA:
                break
            driver.command(safety.limit(np.zeros(6)))
            time.sleep(1.0 / limits.rate_hz)
        chamber = profile.channels[channel]
        ok = abs(reached - level) <= _TOLERANCE_KPA and back <= _TOLERANCE_KPA
        checks.append(Check(f"chamber {chamber}", ok, f"channel {channel + 1}: {level:g} kPa set, {reached:.1f} "
                                                      f"reached, {back:.1f} after venting"))
    return checks


class SoftArmRig(SoftArmProfile):
    """The soft arm rig's profile kind as registered (`soft_arm`): the profile, checked by
    `soft_arm_section` and calibrated by `rigcalibrate.calibrate`. Apart from the schema, so that
    the modules the check uses can import the schema without importing themselves back."""

    def rig_check(self, actuate: bool) -> list[Check]:
        return soft_arm_section(self, actuate)

    def rig_calibrate(self, path, request) -> None:
        from .rigcalibrate import calibrate

        calibrate(path, self, request)
