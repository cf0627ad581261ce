"""Reads a simulator's ground truth and adds the measurement noise of a real tracker."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.tracker import Tracker
from gaitctl.core.trial import Execution, Measurement, TrialContext


class SimTrackerConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    noise_std: float = Field(0.0, ge=0.0, description="standard deviation of the measurement noise")


class SimTracker(Tracker):
    Config = SimTrackerConfig
    needs_truth = True

    @classmethod
    def score_unit(cls, config: SimTrackerConfig) -> None:
        return None  # it reads the simulator's truth, in the simulator's unit

    def measure(self, execution: Execution, context: TrialContext, rng: np.random.Generator) -> Measurement:
        noise = rng.normal(0.0, self.config.noise_std) if self.config.noise_std else 0.0
        observations = {**execution.observations, "truth": execution.truth}
        return Measurement(execution.truth + noise, observations, execution.artifacts)
