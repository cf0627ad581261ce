"""`gaitctl rig check`: is this rig the one its profile describes, and can it run?

Each profile kind brings its own section (`RigProfile.rig_check`: the coil rig's in
systems/millirobot/rigcheck.py, the servo bus's in servo_check.py, a plugin's): it opens the
link, reads what the hardware says about itself, compares it with the profile and moves nothing
unless `actuate` is set. Then the profile's tracker is connected.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gaitctl.core import registry
from gaitctl.core.errors import GaitctlError
from gaitctl.core.extras import require
from gaitctl.core.profiles import RigProfile, load_profile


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
    elif type(profile).rig_check is RigProfile.rig_check:  # never pass a real rig that nothing checked
        checks.append(Check("link", False, f"profile kind {profile.kind!r} has no rig check: nothing of its "
                                           "hardware was checked"))
    else:
        checks += profile.rig_check(actuate)
    checks += _tracker(profile)
    return profile, checks


def _tracker(profile: RigProfile) -> list[Check]:
    if profile.tracker is None:
        return [Check("tracker", True, "the profile names none: recipes name their own")]
    kind = profile.tracker["kind"]
    cls = registry.resolve("trackers", kind)
    config = cls.Config(**{k: v for k, v in profile.tracker.items() if k != "kind"})
    require(f"tracker {kind}", *cls.needs(config))
    tracker = cls(config, space=None)
    try:
        tracker.connect()
    except (GaitctlError, OSError) as exc:
        return [Check(f"tracker {kind}", False, str(exc))]
    finally:
        tracker.close()
    return [Check(f"tracker {kind}", True, "ready")]
