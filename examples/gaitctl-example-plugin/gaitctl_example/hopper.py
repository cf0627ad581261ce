"""A simulated spring-legged hopper: forward speed from leg stiffness and touchdown angle.

A robot executes one parameter set per call; this one is a closed-form model with
hop-to-hop variation, so it provides the truth a `sim` tracker reads. With a `profile` (a
`hopper_bench` profile, `bench.py`) the leg stiffness is clamped to the springs fitted."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.errors import InputError
from gaitctl.core.profiles import load_profile
from gaitctl.core.robot import Robot
from gaitctl.core.trial import Execution

from .bench import HopperBenchProfile

PARAMETERS = {"stiffness": "N/m", "angle": "deg"}


class HopperConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    mass: float = Field(2.0, gt=0, description="body mass (kg)")
    variation: float = Field(0.03, ge=0, description="hop-to-hop variation of the speed (m/s)")
    profile: str | None = Field(None, description="the bench's hopper_bench hardware profile (the springs fitted)")


class SpringHopper(Robot):
    Config = HopperConfig
    provides_truth: ClassVar[bool] = True

    @classmethod
    def check(cls, config: HopperConfig, space) -> list[tuple[tuple, str]]:
        # checked when the recipe is loaded: the error names the recipe file and line
        problems = [((), f"the spring hopper needs a dimension {name!r} ({unit})")
                    for name, unit in PARAMETERS.items() if name not in space.dimensions]
        if config.profile is not None:
            try:
                load_profile(config.profile, HopperBenchProfile)
            except InputError as exc:
                problems.append((("profile",), f"{config.profile}: {exc.problems[0].message}"))
        return problems

    def connect(self) -> None:
        self.springs = (0.0, math.inf)
        if self.config.profile is not None:
            bench = load_profile(self.config.profile, HopperBenchProfile)
            self.springs = (bench.spring_min_n_per_m, bench.spring_max_n_per_m)

    @classmethod
    def score_unit(cls, config: HopperConfig) -> str:
        return "m/s"

    def execute(self, params: dict[str, Any], rng: np.random.Generator) -> Execution:
        stiffness = min(max(float(params["stiffness"]), self.springs[0]), self.springs[1])
        angle = math.radians(float(params["angle"]))
        # natural frequency of the leg spring against the body, and the best touchdown angle for it
        frequency = math.sqrt(stiffness / self.config.mass) / (2 * math.pi)
        best_angle = math.radians(18 + 4 * math.tanh((frequency - 3) / 2))
        speed = 1.2 * math.exp(-((angle - best_angle) / 0.12) ** 2) * frequency / (1 + 0.15 * frequency ** 2)
        noisy = speed + (rng.normal(0, self.config.variation) if self.config.variation else 0.0)
        return Execution(truth=float(noisy), observations={"leg_frequency_hz": frequency, "stiffness_n_per_m": stiffness})
