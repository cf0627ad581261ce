"""The coil rig's hardware profile: an Arduino running firmware/coil_controller and six SyRen25s."""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from gaitctl.core.profiles import SerialRig, _Strict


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
