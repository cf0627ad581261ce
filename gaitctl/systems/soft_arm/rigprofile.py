"""The soft arm's pressure rig profile (`kind: soft_arm`): the driver and its options, the
chambers' order on it, the pressure limits, the tips' mocap markers and the calibration."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from gaitctl.core.profiles import RigProfile, _Strict
from gaitctl.rigs.modbus_regulators import ModbusOptions

from .arm import P_MAX_KPA


class PressureLimits(_Strict):
    max_kpa: float = Field(gt=0, le=P_MAX_KPA, description="highest pressure any chamber is commanded (kPa)")
    slew_kpa_per_s: float = Field(gt=0, description="fastest rise of a setpoint; falling is never limited")
    rate_hz: float = Field(100.0, ge=100, le=200, description="commands per second (the recipe's robot.rate_hz: at least 100, for the tips' recording)")
    late_ms: float = Field(5.0, gt=0, description="a command sent this long after its time is late")
    max_late: int = Field(20, ge=0, description="late commands in one execution beyond which it is a fault")


class TipMarkers(_Strict):
    proximal: str = Field(description="mocap marker on the proximal module's tip")
    distal: str = Field(description="mocap marker on the distal module's tip")


class ArmCalibration(_Strict):
    offsets_kpa: list[float] = Field([0.0] * 6, min_length=6, max_length=6,
                                     description="what each channel's sensor reads vented (gaitctl rig calibrate)")
    rest_mm: list[float] | None = Field(None, min_length=4, max_length=4,
                                        description="the tips' XY vented: x1, y1, x2, y2 (gaitctl rig calibrate)")


class SoftArmProfile(RigProfile):
    """A pneumatic soft arm's six chambers on pressure regulators (Modbus) or a valve board. The
    kind registered as `soft_arm` is `rigcheck.SoftArmRig`, this with its rig check and calibration."""

    kind: Literal["soft_arm"]
    driver: Literal["modbus", "valve_board"] = Field("modbus", description="modbus: pressure regulators; "
                                                     "valve_board: the valve controller firmware")
    modbus: ModbusOptions | None = None
    valve_board: dict[str, Any] | None = Field(None, description="the valve board's options (gaitctl.rigs.valve_board)")
    channels: list[int] = Field([1, 2, 3, 4, 5, 6], description="the chamber (1-6, as u1..u6) on each driver "
                                                                "channel, in channel order")
    limits: PressureLimits
    markers: TipMarkers
    calibration: ArmCalibration = ArmCalibration()
    vented_kpa: float = Field(2.0, gt=0, description="rig check: a vented sensor reads within this of its offset")
    settle_s: float = Field(5.0, gt=0, le=120, description="rig check --actuate: the longest wait for a chamber to "
                                                           "reach its 10 kPa, and again to vent")

    @field_validator("channels")
    @classmethod
    def _permutation(cls, channels: list[int]) -> list[int]:
        if sorted(channels) != [1, 2, 3, 4, 5, 6]:
            raise ValueError(f"expected each chamber 1-6 once, got {channels}")
        return channels

    @field_validator("valve_board")
    @classmethod
    def _valve_board_options(cls, options: dict[str, Any] | None) -> dict[str, Any] | None:
        if options is not None:
            valve_board_options().model_validate(options)
        return options

    @field_validator("limits")
    @classmethod
    def _below_the_firmware(cls, limits: PressureLimits, info: ValidationInfo) -> PressureLimits:
        """The host's limit inside the valve board's own: the board refuses a setpoint above its
        compiled-in MAX_KPA, so a host limit above it would fault trials mid-play."""
        board = info.data.get("valve_board")
        if info.data.get("driver") == "valve_board" and board is not None:
            firmware = valve_board_options().model_validate(board).max_kpa
            if limits.max_kpa > firmware:
                raise ValueError(f"limits.max_kpa {limits.max_kpa:g} is above the valve board firmware's "
                                 f"valve_board.max_kpa {firmware:g}: the board would refuse every command above "
                                 f"{firmware:g} kPa mid-trial; set limits.max_kpa at most {firmware:g}")
        return limits

    @field_validator("tracker")
    @classmethod
    def _mocap(cls, tracker: dict[str, Any] | None) -> dict[str, Any] | None:
        if tracker is None or tracker.get("kind") != "mocap":
            raise ValueError("the soft arm's tracker is mocap, recording both tips' markers")
        return tracker

    @model_validator(mode="after")
    def _consistent(self) -> SoftArmProfile:
        if getattr(self, self.driver) is None:
            raise ValueError(f"driver {self.driver} needs its options under {self.driver}:")
        if self.tracker.get("record") != [self.markers.proximal, self.markers.distal]:
            raise ValueError(f"the tracker must record [{self.markers.proximal}, {self.markers.distal}] (the markers' "
                             f"tips, proximal first), not {self.tracker.get('record')}")
        return self

    def driver_instance(self):
        """The driver this profile names, not yet opened."""
        if self.driver == "modbus":
            from gaitctl.rigs.modbus_regulators import ModbusRegulators

            return ModbusRegulators(self.modbus, self.limits.max_kpa)
        from gaitctl.rigs.valve_board import ValveBoard

        return ValveBoard(valve_board_options().model_validate(self.valve_board))


def valve_board_options():
    """The valve board's options model; ValueError where this install has no valve board driver."""
    try:
        from gaitctl.rigs.valve_board import ValveBoardOptions
    except ImportError:
        raise ValueError("this install has no valve board driver (gaitctl.rigs.valve_board)") from None
    return ValveBoardOptions
