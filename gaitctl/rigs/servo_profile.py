"""A Dynamixel AX-12 servo bus's hardware profile: the servos, their limits and the tracker scale."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator, model_validator

from gaitctl.core.profiles import SerialRig, _Strict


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
        ids = [servo.id for servo in servos]
        twice = sorted({i for i in ids if ids.count(i) > 1})
        if twice:  # one servo would get both entries' limits, and the other never be armed or watched
            raise ValueError(f"each servo needs an id of its own, but id {', '.join(map(str, twice))} is given twice")
        names = [servo.name for servo in servos]
        named_twice = sorted({n for n in names if names.count(n) > 1})
        if named_twice:
            raise ValueError(f"each servo needs a name of its own, but {', '.join(named_twice)} is given twice")
        return servos
