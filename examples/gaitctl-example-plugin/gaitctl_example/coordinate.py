"""Cyclic coordinate search: from the middle of the space, try a step up and down each
dimension in turn, keep whatever improves, halve the step after a cycle without gain."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.optimiser import Optimiser
from gaitctl.core.trial import FinishedTrial


class CoordinateConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)  # unknown recipe keys are errors
    step: float = Field(0.25, gt=0, le=0.5, description="first step, as a fraction of each dimension's range")
    min_step: float = Field(0.01, gt=0, description="stop when the step is smaller than this")


class CoordinateSearch(Optimiser):
    """Needs numbers and choices only, so it keeps the base class's check(), which refuses
    spaces with structured dimensions."""

    Config = CoordinateConfig

    def __init__(self, config: CoordinateConfig | None = None, *, space, seed: int = 0):
        super().__init__(config, space=space, seed=seed)
        self.centre: np.ndarray | None = None  # unit-cube coordinates of the best point so far
        self.best: float | None = None
        self.step = self.config.step
        self.queue: list[np.ndarray] = []
        self.improved = False

    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        # the state changes in tell() only, so a resumed run, told the logged trials again,
        # asks what the uninterrupted run asked (the contract suite checks this)
        if self.centre is None:
            return self.space.decode(np.full(len(self.space.free), 0.5))
        self._prepare()
        return self.space.decode(self.queue[0]) if self.queue else self.space.sample(rng)

    def tell(self, trial: FinishedTrial) -> None:
        super().tell(trial)
        if self.centre is None:
            self.centre = self.space.encode(trial.params)
        elif self.queue:
            self.queue.pop(0)  # the neighbour just tried
        if trial.score is not None and (self.best is None or trial.score > self.best):
            self.best, self.centre, self.improved = trial.score, self.space.encode(trial.params), True
            self.queue = []
        self._prepare()

    def _prepare(self) -> None:
        """The queue's head made a feasible neighbour (constraints may rule some out)."""
        for _ in range(4 * len(self.space.free) + 64):
            if not self.queue:
                self._refill()
            if self.space.violation(self.space.decode(self.queue[0])) is None:
                return
            self.queue.pop(0)
        self.queue = []  # every neighbour infeasible: ask() draws a feasible point instead

    def stop_reason(self) -> str | None:
        return f"step below {self.config.min_step}" if self.step < self.config.min_step else None

    def _refill(self) -> None:
        if not self.improved:
            self.step /= 2
        self.improved = False
        for i in range(len(self.centre)):
            for sign in (1, -1):
                point = self.centre.copy()
                point[i] = np.clip(point[i] + sign * self.step, 0, 1)
                self.queue.append(point)
