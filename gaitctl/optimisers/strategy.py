"""What the QuadraTot strategies share: a starting vector, a feasible-point helper, and the
stopping rule "no improvement for a fraction of the policies seen so far"."""

from __future__ import annotations

from abc import abstractmethod
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.optimiser import Optimiser, structured_problem
from gaitctl.core.space import ParameterSpace, Value
from gaitctl.core.trial import FinishedTrial

from .explore import middle

MAX_DRAWS = 1000


class StrategyConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    start: dict[str, Value] | None = Field(None, description="starting vector (default: the middle of the space)")
    start_vector: str | None = Field(None, description="a label for reports, e.g. 'a' for QuadraTot's vector (a)")
    patience: float | None = Field(0.5, gt=0, le=1, description="stop after no improvement for this fraction of "
                                                                  "the trials so far (QuadraTot: 1/3); null: never")
    min_trials: int = Field(20, ge=1, description="trials before the stopping rule applies")


class Strategy(Optimiser):
    """Base of the strategies: subclasses implement `propose(rng)` in unit-cube coordinates."""

    Config = StrategyConfig

    @classmethod
    def check(cls, config: StrategyConfig, space: ParameterSpace) -> list[tuple[tuple, str]]:
        if not space.is_vector:
            return [((), structured_problem(space))]
        if config.start is None:
            return []
        problem = space.violation({**middle(space, 0), **config.start})
        return [(("start",), problem)] if problem else []

    def __init__(self, config: BaseModel | None = None, *, space: ParameterSpace, seed: int = 0):
        super().__init__(config, space=space, seed=seed)
        self.start = {**middle(space, seed), **(self.config.start or {})}
        self._top: float | None = None  # the highest score told, and where it first came among
        self._top_at = -1  # the completed trials (for the stopping rule)

    def tell(self, trial: FinishedTrial) -> None:
        super().tell(trial)
        if trial.score is not None and (self._top is None or trial.score > self._top):
            self._top, self._top_at = trial.score, len(self.completed) - 1

    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        if not self.history:
            return dict(self.start)
        return self.propose(rng)

    @abstractmethod
    def propose(self, rng: np.random.Generator) -> dict[str, Any]:
        """The next point after the first (which is the starting vector)."""

    # -- helpers ---------------------------------------------------------------------------
    def best(self) -> dict[str, Any]:
        best = self.best_trial
        return dict(best.params if best is not None else self.start)

    def feasible(self, u: np.ndarray) -> dict[str, Any] | None:
        params = self.space.decode(u)
        return params if self.space.violation(params) is None else None

    def draw(self, rng: np.random.Generator, make) -> dict[str, Any]:
        """`make(rng)` -> unit vector, redrawn until its point is feasible (then any feasible point)."""
        for _ in range(MAX_DRAWS):
            u = make(rng)
            if np.all((u >= 0) & (u <= 1)):
                params = self.feasible(u)
                if params is not None:
                    return params
        return self.space.sample(rng)

    def stop_reason(self) -> str | None:
        patience, seen = self.config.patience, len(self.completed)
        if patience is None or seen < self.config.min_trials:
            return None
        since = seen - 1 - self._top_at
        if since > patience * seen:
            return f"no improvement in the last {since} of {seen} trials"
        return None
