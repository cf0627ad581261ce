"""The biped rig's hardware profile (kind `biped`): four ankle servos on a Pololu Maestro or an
AX-12 bus, a BNO055 IMU for the body's roll, and the limits the 100 Hz loop keeps."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from gaitctl.core.profiles import RigProfile, _Strict

from .servo import Servo
from .walker import MAX_STEP_S

ANKLES = ("left_roll", "left_pitch", "right_roll", "right_pitch")  # the order of every command and target


class AnkleServo(_Strict):
    channel: int | None = Field(None, ge=0, le=23, description="Maestro channel (driver maestro)")
    id: int | None = Field(None, ge=0, le=253, description="Dynamixel id (driver dynamixel)")
    zero: float = Field(description="device units at 0 rad (calibration: the foot level)")
    units_per_rad: float = Field(gt=0, description="device units per radian (Maestro: quarter-microseconds)")
    sign: Literal[1, -1] = Field(1, description="-1 when the servo turns the foot the other way")
    min: float = Field(ge=0, description="lowest device target ever sent")
    max: float = Field(ge=0, description="highest device target ever sent")

    @model_validator(mode="after")
    def _ordered(self) -> AnkleServo:
        if not self.min < self.max:
            raise ValueError(f"min < max must hold, but got min={self.min:g}, max={self.max:g}")
        if not self.min <= self.zero <= self.max:
            raise ValueError(f"zero must lie in min-max ({self.min:g}-{self.max:g}), but got {self.zero:g}")
        return self

    def units(self, rad: float) -> float:
        return self.zero + self.sign * self.units_per_rad * rad

    def rad(self, units: float) -> float:
        return (units - self.zero) / (self.sign * self.units_per_rad)


class AnkleServos(_Strict):
    driver: Literal["maestro", "dynamixel"]
    port: str = Field(description="device (/dev/ttyACM0) or pyserial URL")
    baud: int | None = Field(None, gt=0, description="default: 115200 for the Maestro, 1,000,000 for AX-12s")
    protocol: Literal["compact", "pololu"] = Field("compact", description="Maestro serial protocol")
    device_number: int = Field(12, ge=0, le=127, description="Maestro device number (pololu protocol)")
    crc: bool = Field(False, description="Maestro: a CRC-7 byte after each command (its serial setting)")
    serial_timeout_s: float = Field(0.1, gt=0, le=2.0, description="Maestro: its own serial timeout, after which "
                                                                   "it sends every channel home (its setting)")
    read_timeout_s: float = Field(0.05, gt=0, le=10)
    write_timeout_s: float = Field(0.1, gt=0, le=10)
    left_roll: AnkleServo
    left_pitch: AnkleServo
    right_roll: AnkleServo
    right_pitch: AnkleServo

    @property
    def ankles(self) -> list[AnkleServo]:
        return [getattr(self, name) for name in ANKLES]

    @property
    def address(self) -> str:
        return "channel" if self.driver == "maestro" else "id"

    @property
    def line_rate(self) -> int:
        return self.baud or (115200 if self.driver == "maestro" else 1_000_000)

    @field_validator(*ANKLES)
    @classmethod
    def _address(cls, servo: AnkleServo, info: ValidationInfo) -> AnkleServo:
        """Each ankle has its driver's address, and no earlier ankle has it."""
        driver = info.data.get("driver")
        if driver is None:
            return servo  # reported at driver
        address = "channel" if driver == "maestro" else "id"
        value = getattr(servo, address)
        if value is None:
            raise ValueError(f"the {driver} driver needs each servo's {address}, but got none")
        for other in ANKLES[:ANKLES.index(info.field_name)]:
            if other in info.data and getattr(info.data[other], address) == value:
                raise ValueError(f"{address} {value} is {other}'s already, but got it again")
        if driver == "dynamixel" and not 0 <= servo.min < servo.max <= 1023:
            raise ValueError(f"AX-12 positions lie in 0-1023, but got min-max {servo.min:g}-{servo.max:g}")
        return servo


class ImuBias(_Strict):
    roll_rad: float = Field(0.0, ge=-0.3, le=0.3, description="what the IMU reads as roll with the robot level")
    roll_rate_rad_s: float = Field(0.0, ge=-0.5, le=0.5, description="what the gyro reads held still")


class Imu(_Strict):
    port: str = Field(description="the BNO055's UART (its PS1 pin high)")
    baud: int = Field(115200, gt=0)
    mode: Literal["imu", "ndof"] = Field("imu", description="fusion mode: imu (gyro + accelerometer), or ndof")
    axis: Literal["roll", "pitch"] = Field("roll", description="the chip's Euler angle that is the body's roll: "
                                                                "roll with the chip's Y axis along the walking "
                                                                "direction, pitch with its X axis")
    axis_map: tuple[int, int] | None = Field(None, description="AXIS_MAP_CONFIG and AXIS_MAP_SIGN for a chip "
                                                               "mounted otherwise; unset: as the chip has it")
    sign: Literal[1, -1] = Field(1, description="-1 when the sensor's roll is positive rolling onto the right foot")
    read_timeout_s: float = Field(0.02, gt=0, le=1)
    bias: ImuBias = ImuBias()


class BipedLimits(_Strict):
    roll_rad: float = Field(Servo.limit, gt=0, le=0.5, description="ankle roll range +-, as the walker's Servo.limit")
    pitch_rad: float = Field(0.2, gt=0, le=0.5, description="ankle pitch range +-")
    rate_rad_s: float = Field(gt=0, le=50, description="fastest ankle move (the servo's datasheet speed)")
    pitch_lean_rad: float = Field(0.0, description="the sagittal lean the pitch servos hold while walking")
    fall_roll_rad: float = Field(0.3, gt=0, le=1.0, description="a body roll beyond this is a fall")
    control_hz: float = Field(100.0, ge=10, le=1000)
    late_tick_ms: float = Field(5.0, gt=0, description="a tick this much behind its deadline is late")
    late_ticks_allowed: int = Field(3, ge=0, description="a step with more late ticks than this is a fault")
    max_step_s: float = Field(MAX_STEP_S, gt=0, le=60, description="a step that reaches no crossing in this long "
                                                                   "halted, as the walker's MAX_STEP_S")

    @model_validator(mode="after")
    def _lean_inside(self) -> BipedLimits:
        if abs(self.pitch_lean_rad) > self.pitch_rad:
            raise ValueError(f"pitch_lean_rad must lie in the pitch range +-{self.pitch_rad:g} rad, but got "
                             f"{self.pitch_lean_rad:g}")
        return self


class BipedProfile(RigProfile):
    """The biped's rig: its ankle servos, its IMU and the limits of its 100 Hz loop. The kind
    registered as `biped` is `rigcheck.BipedRig`, this with its rig check and calibration."""

    kind: Literal["biped"]
    servos: AnkleServos
    imu: Imu
    limits: BipedLimits

    @model_validator(mode="after")
    def _range_reachable(self) -> BipedProfile:
        for name, servo in zip(ANKLES, self.servos.ankles):
            span = self.limits.roll_rad if name.endswith("roll") else self.limits.pitch_rad
            ends = sorted((servo.units(-span), servo.units(span)))
            if ends[0] < servo.min - 1e-9 or ends[1] > servo.max + 1e-9:
                raise ValueError(f"servos.{name}: the range +-{span:g} rad must lie in min-max {servo.min:g}-"
                                 f"{servo.max:g}, but got {ends[0]:g}-{ends[1]:g} units")
        if self.servos.port == self.imu.port:
            raise ValueError(f"the servos and the IMU need ports of their own, but got {self.imu.port} for both")
        if not math.isfinite(self.limits.rate_rad_s / self.limits.control_hz):
            raise ValueError("limits.rate_rad_s / control_hz must be finite")
        return self
