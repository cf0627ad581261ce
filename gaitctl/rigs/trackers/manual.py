"""The operator measures (a ruler, a stopwatch) and types the score at a prompt."""

from __future__ import annotations

import math
import sys
from typing import TextIO

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.errors import InterventionRequired, RobotFault
from gaitctl.core.paramtext import format_params
from gaitctl.core.tracker import Tracker
from gaitctl.core.trial import Execution, Measurement, TrialContext

_FAIL_WORDS = {"f", "fail", "failed"}


class ManualTrackerConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    quantity: str = Field("score", description="what the operator measures, e.g. 'stride'")
    unit: str = Field("", description="its unit, e.g. 'mm'")
    max_attempts: int = Field(5, ge=1, description="unreadable answers allowed before giving up")


class ManualTracker(Tracker):
    Config = ManualTrackerConfig

    @classmethod
    def score_unit(cls, config: ManualTrackerConfig) -> str:
        return config.unit

    def __init__(self, config: ManualTrackerConfig, *, space, stdin: TextIO | None = None,
                 stdout: TextIO | None = None):
        super().__init__(config, space=space)
        self.stdin = stdin or sys.stdin
        self.stdout = stdout or sys.stderr

    def connect(self) -> None:
        if not self.stdin.isatty():
            raise InterventionRequired(
                "the manual tracker needs an operator typing at a terminal, but standard input "
                "is not a terminal; run interactively or choose another tracker")

    def measure(self, execution: Execution, context: TrialContext, rng: np.random.Generator) -> Measurement:
        unit = f" ({self.config.unit})" if self.config.unit else ""
        shown = format_params(context.params, self.space.units())
        prompt = (f"trial {context.trial} repeat {context.repeat + 1}/{context.repeats} [{shown}]\n"
                  f"  measured {self.config.quantity}{unit}, or 'fail': ")
        for _ in range(self.config.max_attempts):
            self.stdout.write(prompt)
            self.stdout.flush()
            line = self.stdin.readline()
            if not line:
                raise InterventionRequired("the operator closed the prompt (end of input)")
            answer = line.strip().lower()
            if answer in _FAIL_WORDS:
                raise RobotFault("the operator marked the repeat as failed")
            try:
                value = float(answer)
            except ValueError:
                value = math.nan
            if math.isfinite(value):
                return Measurement(value, dict(execution.observations), execution.artifacts)
            self.stdout.write(f"  {line.strip()!r} is not a number\n")
        raise InterventionRequired(f"no readable measurement after {self.config.max_attempts} answers")
