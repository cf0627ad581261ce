"""The base class every robot (simulated or real) derives from."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel

from ..errors import InputError
from ..profiles import load_profile
from ..registry import Component
from ..space import ParameterSpace
from ..trial import Execution, FinishedTrial


class Robot(Component, ABC):
    """Executes gait parameters on a simulator or a rig.

    The runner drives every robot in the same order::

        robot = Cls(Cls.Config(**options), space=space, seed=seed)   # no I/O yet
        robot.replay(trial)                    # on resume, each logged final trial in order
        robot.connect()                        # open links, home; may raise
        execution = robot.execute(params, rng) # once per repeat; RobotFault fails the attempt
        robot.safe_state()                     # after a failed attempt and on every exit path
        robot.close()

    `safe_state` and `close` must be idempotent and safe to call after a failed `connect`.
    `provides_truth` says whether `execute` fills `Execution.truth` (simulators do), which
    the `sim` tracker reads. A robot never knows which optimiser is driving it.
    """

    provides_truth: ClassVar[bool] = False

    def __init__(self, config: BaseModel, *, space: ParameterSpace, seed: int = 0):
        self.config = config
        self.space = space
        self.seed = seed

    @classmethod
    def has_truth(cls, config: BaseModel) -> bool:
        """Whether executions with this configuration fill `Execution.truth`: a simulator that
        can also drive a rig does so only when its hardware profile is a simulated one."""
        path = cls.rig_profile(config)
        if not cls.provides_truth or not path:
            return cls.provides_truth
        try:
            return load_profile(path).simulated
        except InputError:
            return True  # reported by the robot's check()

    @classmethod
    def rig_profile(cls, config: BaseModel) -> str | None:
        """Path of the hardware profile of the rig this robot occupies (locked while it runs):
        the `profile` option of robots that have one."""
        return getattr(config, "profile", None)

    def replay(self, trial: FinishedTrial) -> None:
        """A final trial of this run from its log, before a resumed run goes on: a simulator
        whose state persists between trials (an online walker) restores it from the last
        trial's observations, so the run continues as if it had never stopped."""

    @classmethod
    def score_unit(cls, config: BaseModel) -> str:
        """The unit of the truth a simulator fills in (a report's score axis); "" if none."""
        return ""

    def connect(self) -> None:
        """Open links and bring the robot to its starting pose."""

    @abstractmethod
    def execute(self, params: dict[str, Any], rng: np.random.Generator) -> Execution:
        """Run one repeat of one trial."""

    def safe_state(self) -> None:
        """Drive every output to its safe value (zero current, torque off, vents open)."""

    def close(self) -> None:
        """Release links."""
