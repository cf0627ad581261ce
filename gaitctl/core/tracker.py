"""The base class every tracker derives from."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np
from pydantic import BaseModel

from .registry import Component
from .space import ParameterSpace
from .trial import Execution, Measurement, TrialContext


class Tracker(Component, ABC):
    """Turns what a robot did into a score.

    Driven like a robot: constructed without I/O, `connect()` once, `begin(...)` before and
    `measure(...)` after each execution, `close()` on every exit path. `needs_truth` trackers read `Execution.truth`
    and so only work with robots whose `provides_truth` is set. A tracker that cannot see
    the robot raises RobotFault; one that needs a person who is not there raises
    InterventionRequired.
    """

    needs_truth: ClassVar[bool] = False

    def __init__(self, config: BaseModel, *, space: ParameterSpace):
        self.config = config
        self.space = space

    @classmethod
    def score_unit(cls, config: BaseModel) -> str | None:
        """The unit of the scores it measures ("" if it has none); None: the robot's own."""
        return ""

    def connect(self) -> None:
        """Open the camera, socket or prompt."""

    def begin(self, context: TrialContext) -> None:
        """Called just before each execution (a tracker that needs a start position takes it)."""

    @abstractmethod
    def measure(self, execution: Execution, context: TrialContext, rng: np.random.Generator) -> Measurement:
        """The score of one execution."""

    def close(self) -> None:
        """Release the device."""
