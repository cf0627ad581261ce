"""Hardware profiles: what one rig is (calibration, hard limits), validated like recipes.

A profile's `kind` picks its model through the registry's `profiles` group: `sim` below, the
coil rig's (systems/millirobot) and the servo bus's (rigs/servo_check.py), or a plugin's
`RigProfile` subclass (entry point group `gaitctl.profiles`); each real rig's kind brings its
own `gaitctl rig check` section (`rig_check`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .errors import InputError, Problem
from .validation import Checks, coerced_problems, non_finite_problems, validation_problems
from .yamlsource import load_yaml


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RigProfile(_Strict):
    """What every rig profile says: which rig it is, where its lock lives, what tracks it."""

    rig: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$", description="rig id; one user at a time per id (real hardware)")
    simulated: bool = False
    lock_file: str | None = Field(None, description="default: <lock dir>/<rig>.lock (GAITCTL_LOCK_DIR)")
    tracker: dict[str, Any] | None = Field(None, description="the rig's tracker, {kind: ..., options}: used when a "
                                                             "recipe names none; a recipe's options of the same kind "
                                                             "override these")

    @field_validator("tracker")
    @classmethod
    def _tracker_kind(cls, tracker: dict[str, Any] | None) -> dict[str, Any] | None:
        if tracker is not None and not isinstance(tracker.get("kind"), str):
            raise ValueError("a tracker needs a kind, such as camera or wiitrack")
        return tracker

    @property
    def exclusive(self) -> bool:
        """Whether one user at a time holds this rig: real hardware is; a simulator holds no
        device, so any number of runs and sessions share it."""
        return not self.simulated

    def rig_check(self, actuate: bool) -> list:
        """`gaitctl rig check`'s section for a real rig of this kind (`gaitctl.rigs.check.Check`
        items): open the link, read what the hardware says about itself, compare it with the
        profile. Nothing may move unless `actuate`. Not called for simulated profiles; the
        profile's tracker is checked after it (gaitctl.rigs.check). A real rig's kind that does
        not override it fails its rig check: nothing of its hardware would be checked."""
        return []

    def rig_calibrate(self, path: Path, request) -> None:
        """`gaitctl rig calibrate` for a real rig of this kind: measure what this profile must
        state, with the operator (`gaitctl.rigs.calibrate.CalibrateRequest`: the options given,
        `ask`, `say`), and write it into the profile at `path` in place
        (`gaitctl.rigs.calibrate.rewrite_profile`). Called under the rig lock."""
        raise InputError(Problem(str(path), f"profile kind {self.kind!r} has nothing gaitctl rig calibrate measures"))


class SerialRig(RigProfile):
    """A rig reached over a serial link: a device path or any pyserial URL."""

    port: str | None = Field(None, description="device (/dev/ttyACM0) or pyserial URL (loop://, "
                                               "socket://host:port, rfc2217://host:port); real rigs only")
    read_timeout_s: float = Field(0.1, gt=0, le=10, description="longest wait for one reply")
    write_timeout_s: float = Field(0.1, gt=0, le=10, description="longest wait for one command to leave")

    @model_validator(mode="after")
    def _port_for_real_rigs(self) -> SerialRig:
        if not self.simulated and not self.port:
            raise ValueError(f"a real {self.kind} rig needs a port (a device such as /dev/ttyUSB0, or a pyserial URL)")
        return self


class SimProfile(RigProfile):
    """A rig that is a simulator with no hardware of its own (function robots, models)."""

    kind: Literal["sim"]


def load_profile(path: str | Path, kind: type[RigProfile] | None = None) -> RigProfile:
    """Load a hardware profile; InputError with file, line and field on any problem."""
    doc = load_yaml(path, "hardware profile (YAML)")
    model = profile_model(doc)
    checks = Checks(doc)
    with checks.part():
        try:
            profile = model.model_validate(doc.data)
        except ValidationError as exc:
            raise InputError(validation_problems(doc, exc, model)) from None
        checks.problems.extend(non_finite_problems(doc, profile))
        checks.problems.extend(coerced_problems(doc, doc.data, profile))
        if profile.tracker is not None:
            _check_tracker(doc, profile.tracker)
    checks.raise_any()
    if kind is not None and not isinstance(profile, kind):
        raise InputError(doc.problem(("kind",), f"expected a {kind.model_fields['kind'].annotation.__args__[0]!r} "
                                                f"profile, found {profile.kind!r}"))
    return profile


def profile_problems(exc: InputError) -> list[tuple[tuple, str]]:
    """A hardware profile's problems as its robot's `check` reports them, at the recipe's
    `profile`: every one, each with the profile's own file, line and field."""
    return [(("profile",), str(problem)) for problem in exc.problems]


def profile_model(doc) -> type[RigProfile]:
    """The model of the profile in `doc`, by its `kind` (built in or a plugin's); InputError at
    the kind for a missing, unknown, clashing or broken one."""
    from . import registry

    data = doc.data if isinstance(doc.data, dict) else {}
    kind = data.get("kind")
    if not isinstance(kind, str):
        raise InputError([doc.problem(("kind",) if "kind" in data else (), "a hardware profile needs a kind, one of "
                                      + ", ".join(registry.names("profiles")))])
    try:
        model = registry.resolve("profiles", kind)
    except LookupError as exc:  # unknown, a plugin shadowing a built-in or another plugin, or one that fails to import
        raise InputError([doc.problem(("kind",), str(exc))]) from None
    if not (isinstance(model, type) and issubclass(model, RigProfile)):
        raise InputError([doc.problem(("kind",), f"profile kind {kind!r} is registered as {model!r}, which is not "
                                                 "a gaitctl.core.profiles.RigProfile")])
    return model


def _check_tracker(doc, tracker: dict[str, Any]) -> None:
    from . import registry

    try:
        cls = registry.resolve("trackers", tracker["kind"])
    except LookupError as exc:
        raise InputError([doc.problem(("tracker", "kind"), str(exc))]) from None
    options = {k: v for k, v in tracker.items() if k != "kind"}
    try:
        config = cls.Config.model_validate(options)
    except ValidationError as exc:
        raise InputError(validation_problems(doc, exc, cls.Config, prefix=("tracker",))) from None
    coerced = coerced_problems(doc, options, config, ("tracker",))
    if coerced:
        raise InputError(coerced)
