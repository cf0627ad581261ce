"""Hardware profiles: what one rig is (calibration, hard limits), validated like recipes.

A profile's `kind` picks its model through the registry's `profiles` group: the built-in
`sim`, `coil` and `servo` below, or a plugin's `RigProfile` subclass (entry point group
`gaitctl.profiles`), which brings its own `gaitctl rig check` section (`rig_check`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .errors import InputError
from .validation import Checks, non_finite_problems, validation_problems
from .yamlsource import load_yaml


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class CoilCalibration(_Strict):
    coil_names: list[str] = Field(min_length=6, max_length=6)
    actuation_matrix: list[list[float]] = Field(description="3 x 6: field (mT) at the workspace centre per ampere")
    full_scale_current_a: float = Field(12.0, gt=0, description="coil current at full driver duty "
                                                                "(supply voltage / coil resistance)")

    @field_validator("actuation_matrix")
    @classmethod
    def _three_by_six(cls, rows: list[list[float]]) -> list[list[float]]:
        if len(rows) != 3 or any(len(r) != 6 for r in rows):
            raise ValueError(f"expected 3 rows (x, y, z) of 6 coil gains, but got {[len(r) for r in rows]}")
        if np.linalg.matrix_rank(np.asarray(rows)) < 3:
            raise ValueError("the coils cannot make every field direction (rank below 3)")
        return rows


class CoilLimits(_Strict):
    coil_current_a: float = Field(gt=0, description="largest current in any coil")
    field_mt: float = Field(gt=0, description="largest field magnitude asked for")
    coil_continuous_a: float = Field(3.0, gt=0, description="current a coil may carry for ever (heating)")
    coil_heat_a2s: float = Field(300.0, gt=0, le=65535, description="I^2 t above the continuous current a coil may "
                                                                    "take before the firmware zeroes every coil")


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
        """`gaitctl rig check`'s section for a real rig of this kind (`gaitctl.rigcheck.Check`
        items): open the link, read what the hardware says about itself, compare it with the
        profile. Nothing may move unless `actuate`. Not called for simulated profiles; the
        profile's tracker is checked after it by rigcheck."""
        return []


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


class CoilProfile(SerialRig):
    """The six-coil electromagnet: an Arduino running firmware/coil_controller and six SyRen25s."""

    kind: Literal["coil"]
    baud: int = Field(115200, gt=0, description="the controller's USB serial rate")
    boot_timeout_s: float = Field(3.0, gt=0, le=30, description="opening the port resets the board: how long "
                                                                "to wait for its ready banner")
    heartbeat_s: float = Field(0.05, gt=0, le=0.1, description="heartbeat period during a trial (the firmware "
                                                               "zeroes the coils when they stop)")
    calibration: CoilCalibration
    limits: CoilLimits

    @property
    def actuation(self) -> np.ndarray:
        return np.asarray(self.calibration.actuation_matrix, dtype=float)

    def rig_check(self, actuate: bool) -> list:
        from .rigcheck import coil_section

        return coil_section(self, actuate)


class Servo(_Strict):
    name: str
    id: int = Field(ge=0, le=253, description="Dynamixel bus id")
    min: int = Field(ge=0, le=1023, description="lowest allowed position (AX-12 units)")
    max: int = Field(ge=0, le=1023, description="highest allowed position (AX-12 units)")
    home: int = Field(ge=0, le=1023, description="position at rest, before and after each run")
    offset: int = Field(0, ge=-1023, le=1023, description="calibration: what the servo reads, less what the "
                                                         "motion model means (a horn mounted off by some teeth)")

    @model_validator(mode="after")
    def _reachable(self) -> Servo:
        if not 0 <= self.min + self.offset <= self.max + self.offset <= 1023:
            raise ValueError(f"servo {self.name}: min and max plus the offset must lie in 0-1023, but got "
                             f"{self.min + self.offset}-{self.max + self.offset}")
        return self


class ServoLimits(_Strict):
    slew_units_per_s: float = Field(gt=0, description="largest change of a commanded position per second")
    ramp_s: float = Field(1.0, ge=0, description="smooth interpolation into and out of each run")
    control_hz: float = Field(50.0, gt=0, description="rate at which positions are commanded")
    stall_units: int = Field(60, gt=0, description="health check: a servo still this far from its goal after a "
                                                   "run is stuck or overloaded, and the operator looks")
    settle_s: float = Field(0.5, ge=0, description="how long servos may take to reach the rest pose after a run")
    read_hz: float = Field(50.0, ge=0, description="present positions read during a run (one servo a read, in "
                                                   "turn), only in the slack between control ticks; 0: none")


class ServoProfile(SerialRig):
    """A Dynamixel AX-12 servo bus (QuadraTot): the servos, their limits and the tracker scale."""

    kind: Literal["servo"]
    baud: int = Field(1_000_000, gt=0, description="AX-12 default: 1 Mbit/s")
    read_timeout_s: float = Field(0.05, gt=0, le=10, description="longest wait for one status packet")
    servos: list[Servo] = Field(min_length=1)
    limits: ServoLimits
    body_length_m: float = Field(gt=0, description="for scores in body lengths per minute")

    @field_validator("servos")
    @classmethod
    def _ordered(cls, servos: list[Servo]) -> list[Servo]:
        for servo in servos:
            if not servo.min <= servo.home <= servo.max:
                raise ValueError(f"servo {servo.name}: min <= home <= max must hold, but got "
                                 f"{servo.min}, {servo.home}, {servo.max}")
        return servos

    def rig_check(self, actuate: bool) -> list:
        from .rigcheck import servo_section

        return servo_section(self, actuate)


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
        if profile.tracker is not None:
            _check_tracker(doc, profile.tracker)
    checks.raise_any()
    if kind is not None and not isinstance(profile, kind):
        raise InputError(doc.problem(("kind",), f"expected a {kind.model_fields['kind'].annotation.__args__[0]!r} "
                                                f"profile, found {profile.kind!r}"))
    return profile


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
                                                 "a gaitctl.profiles.RigProfile")])
    return model


def _check_tracker(doc, tracker: dict[str, Any]) -> None:
    from . import registry

    try:
        cls = registry.resolve("trackers", tracker["kind"])
    except LookupError as exc:
        raise InputError([doc.problem(("tracker", "kind"), str(exc))]) from None
    try:
        cls.Config.model_validate({k: v for k, v in tracker.items() if k != "kind"})
    except ValidationError as exc:
        raise InputError(validation_problems(doc, exc, cls.Config, prefix=("tracker",))) from None
