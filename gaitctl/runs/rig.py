"""A robot and its tracker driven as one, with the safe state applied on every exit path."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from gaitctl.core.robot import Robot
from gaitctl.core.tracker import Tracker
from gaitctl.core.trial import Measurement, TrialContext


class Rig:
    """Use as a context manager: connect on entry; safe state, then close, on any exit."""

    def __init__(self, robot: Robot, tracker: Tracker):
        self.robot = robot
        self.tracker = tracker

    def __enter__(self) -> Rig:
        try:
            self.robot.connect()
            self.tracker.connect()
        except BaseException as exc:
            self._shut_down(exc)
            raise
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self._shut_down(exc)

    def safe_state(self) -> None:
        self.robot.safe_state()

    def repeat(self, params: dict[str, Any], context: TrialContext, robot_rng: np.random.Generator,
               tracker_rng: np.random.Generator) -> tuple[Measurement, list[dict[str, Any]]]:
        """Execute and measure once; returns the measurement and the robot's events."""
        start = time.perf_counter()
        self.tracker.begin(context)
        execution = self.robot.execute(params, robot_rng)
        measured = self.tracker.measure(execution, context, tracker_rng)
        seconds = time.perf_counter() - start
        raw = {**execution.raw, **measured.raw}
        return Measurement(measured.score, measured.observations, measured.artifacts, seconds, raw), execution.events

    def _shut_down(self, pending: BaseException | None) -> None:
        # Every step runs even when an earlier one raises, as Bluesky stops every device.
        failures = []
        for step in (self.robot.safe_state, self.tracker.close, self.robot.close):
            try:
                step()
            except Exception as exc:  # noqa: BLE001 - collected and re-raised below
                failures.append(exc)
        if not failures:
            return
        if pending is not None:
            for failure in failures:
                pending.add_note(f"while shutting the rig down: {failure!r}")
            return
        raise failures[0]
