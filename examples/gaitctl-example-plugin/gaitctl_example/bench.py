"""The hopper's test bench as a hardware-profile kind: `kind: hopper_bench` in a profile file.

A profile kind is a `gaitctl.core.profiles.RigProfile` subclass (here a `SerialRig`, which brings
`port` and its timeouts) whose `kind` is the entry point's name. gaitctl validates a profile
file with it (a bad one names its file, line and field, exit 2) and runs its `rig_check`
section in `gaitctl rig check` before checking the profile's tracker.
"""

from __future__ import annotations

from typing import Literal

import serial
from pydantic import Field, model_validator

from gaitctl.core.profiles import SerialRig
from gaitctl.rigs.check import Check


class HopperBenchProfile(SerialRig):
    """A spring-legged hopper on its bench: the springs fitted, reached over a serial link."""

    kind: Literal["hopper_bench"]
    baud: int = Field(115200, gt=0, description="the bench controller's serial rate")
    spring_min_n_per_m: float = Field(100.0, gt=0, description="softest leg spring fitted to the bench")
    spring_max_n_per_m: float = Field(2000.0, gt=0, description="stiffest leg spring fitted to the bench")

    @model_validator(mode="after")
    def _ordered(self) -> HopperBenchProfile:
        if not self.spring_min_n_per_m < self.spring_max_n_per_m:
            raise ValueError(f"spring_min_n_per_m < spring_max_n_per_m must hold, but got "
                             f"{self.spring_min_n_per_m:g} and {self.spring_max_n_per_m:g}")
        return self

    def rig_check(self, actuate: bool) -> list[Check]:
        """Open the link and say which springs the profile allows; nothing moves (this bench
        has no gentle move to offer, so `actuate` changes nothing)."""
        try:
            link = serial.serial_for_url(self.port, baudrate=self.baud, timeout=self.read_timeout_s,
                                         write_timeout=self.write_timeout_s, exclusive=True)
        except (OSError, ValueError, serial.SerialException) as exc:
            return [Check("bench link", False, f"cannot open {self.port}: {exc}")]
        link.close()
        return [Check("bench link", True, f"{self.port} at {self.baud} baud"),
                Check("springs", True, f"{self.spring_min_n_per_m:g}-{self.spring_max_n_per_m:g} N/m fitted; "
                                       "stiffer or softer proposals are clamped")]
