"""Hardware profiles: what one rig is (calibration, hard limits), validated like recipes."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, field_validator, model_validator

from .errors import InputError
from .validation import validation_problems
from .yamlsource import load_yaml


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class CoilCalibration(_Strict):
    coil_names: list[str] = Field(min_length=6, max_length=6)
    actuation_matrix: list[list[float]] = Field(description="3 x 6: field (mT) at the workspace centre per ampere")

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


class RigProfile(_Strict):
    """What every rig profile says: which rig it is and where its lock lives."""

    rig: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$", description="rig id; one user at a time per id")
    simulated: bool = False
    lock_file: str | None = Field(None, description="default: <lock dir>/<rig>.lock (GAITCTL_LOCK_DIR)")


class SimProfile(RigProfile):
    """A rig that is a simulator with no hardware of its own (function robots, models)."""

    kind: Literal["sim"]


class CoilProfile(RigProfile):
    kind: Literal["coil"]
    calibration: CoilCalibration
    limits: CoilLimits

    @property
    def actuation(self) -> np.ndarray:
        return np.asarray(self.calibration.actuation_matrix, dtype=float)


class Servo(_Strict):
    name: str
    id: int = Field(ge=0, le=253, description="Dynamixel bus id")
    min: int = Field(ge=0, le=1023, description="lowest allowed position (AX-12 units)")
    max: int = Field(ge=0, le=1023, description="highest allowed position (AX-12 units)")
    home: int = Field(ge=0, le=1023, description="position at rest, before and after each run")


class ServoLimits(_Strict):
    slew_units_per_s: float = Field(gt=0, description="largest change of a commanded position per second")
    ramp_s: float = Field(1.0, ge=0, description="smooth interpolation into and out of each run")
    control_hz: float = Field(50.0, gt=0, description="rate at which positions are commanded")


class ServoProfile(RigProfile):
    """A Dynamixel AX-12 servo bus (QuadraTot): the servos, their limits and the tracker scale."""

    kind: Literal["servo"]
    port: str | None = Field(None, description="serial device or pyserial URL of the bus (real rigs)")
    baud: int = Field(1_000_000, gt=0, description="AX-12 default: 1 Mbit/s")
    timeout_s: float = Field(0.05, gt=0, description="read timeout of one status packet")
    servos: list[Servo] = Field(min_length=1)
    limits: ServoLimits
    body_length_m: float = Field(gt=0, description="for scores in body lengths per minute")

    @model_validator(mode="after")
    def _port_for_real_rigs(self) -> ServoProfile:
        if not self.simulated and not self.port:
            raise ValueError("a real servo rig needs a port (a device such as /dev/ttyUSB0)")
        return self

    @field_validator("servos")
    @classmethod
    def _ordered(cls, servos: list[Servo]) -> list[Servo]:
        for servo in servos:
            if not servo.min <= servo.home <= servo.max:
                raise ValueError(f"servo {servo.name}: min <= home <= max must hold, but got "
                                 f"{servo.min}, {servo.home}, {servo.max}")
        return servos


Profile = Annotated[Union[SimProfile, CoilProfile, ServoProfile], Field(discriminator="kind")]
_PROFILE = TypeAdapter(Profile)


def load_profile(path: str | Path, kind: type[RigProfile] | None = None) -> RigProfile:
    """Load a hardware profile; InputError with file, line and field on any problem."""
    doc = load_yaml(path, "hardware profile (YAML)")
    try:
        profile = _PROFILE.validate_python(doc.data)
    except ValidationError as exc:
        raise InputError(validation_problems(doc, exc, RigProfile)) from None
    if kind is not None and not isinstance(profile, kind):
        raise InputError(doc.problem(("kind",), f"expected a {kind.model_fields['kind'].annotation.__args__[0]!r} "
                                                f"profile, found {profile.kind!r}"))
    return profile
