"""The base class every robot (simulated or real) derives from."""

from __future__ import annotations

import sys
from abc import ABC, abstractmethod
from functools import cache
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel

from gaitctl.core import sourcehash

from .errors import InputError
from .profiles import load_profile
from .registry import Component
from .space import ParameterSpace
from .trial import Execution, FinishedTrial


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
    #: The simulator's code and data, as paths inside the robot's top-level package (gaitctl's
    #: own: "systems/quadratot/simulator.py", ...); a folder stands for its .py and .json files,
    #: a model package and the calibration it loads. Part of a simulated run's identity.
    simulator: ClassVar[tuple[str, ...]] = ()
    #: Units of the numbers in this robot's event fields ({"roll_velocity": "rad/s"}): the
    #: console writes each beside its value.
    units: ClassVar[dict[str, str]] = {}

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
    def identity(cls, config: BaseModel) -> dict[str, Any]:
        """A simulated run measures its simulator as much as its options: the hash of the
        simulator's code and data, and of the simulated rig's hardware profile, so a run resumed
        after either changed is refused like one whose recipe changed. A run on a real rig (a
        profile that is not simulated) has none: the physical robot, seen by its tracker, is
        what it measures, and has no source. An emulated board (the coil board of the tests,
        rigs/ax12_emulator.py) counts as such a rig: it stands in for the serial link, and a
        tracker measures, not a simulator."""
        if not cls.simulator or not cls.has_truth(config):
            return {}
        found = {"simulator_sha256": simulator_sha256(cls.__module__.partition(".")[0], cls.simulator)}
        profile = cls.rig_profile(config)
        try:
            if profile:
                found["profile_sha256"] = sourcehash.source_sha256([Path(profile)], Path(profile).parent)
        except OSError:
            pass  # a profile that cannot be read is reported by check()
        return found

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
    def summary(cls, observations: dict[str, Any]) -> str:
        """What one execution did, in a few words from the observations it reported, for its
        trial's console line (the biped: the crossing velocity it reached or how it stopped,
        and the clearance); "" adds nothing, the default. Observations a tracker left out
        (a rig's tracker need not pass the robot's on) leave it "" too."""
        return ""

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


@cache
def simulator_sha256(package: str, paths: tuple[str, ...]) -> str:
    """The hash of a simulator's files (`Robot.simulator`), once per process: plans hash many
    recipes, and a process's simulator is the one it imported."""
    return sourcehash.source_sha256(simulator_files(package, paths), _folder(package))


def simulator_files(package: str, paths: tuple[str, ...]) -> list[Path]:
    """The files `Robot.simulator` names, inside the top-level package `package`."""
    return sourcehash.source_files(_folder(package) / name for name in paths)


def _folder(package: str) -> Path:
    return Path(sys.modules[package].__file__).parent
