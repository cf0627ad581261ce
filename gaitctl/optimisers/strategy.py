"""What the QuadraTot strategies share: a starting vector, a feasible-point helper, and the
stopping rule "no improvement for a fraction of the policies seen so far"."""

from __future__ import annotations

from abc import abstractmethod
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..space import ParameterSpace, Value
from .base import Optimiser
from .explore import middle

MAX_DRAWS = 1000
VECTOR_ONLY = "needs a space of numbers and choices; this one has structured dimensions (use hyperneat)"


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
            return [((), VECTOR_ONLY)]
        if config.start is None:
            return []
        problem = space.violation({**middle(space, 0), **config.start})
        return [(("start",), problem)] if problem else []

    def __init__(self, config: BaseModel | None = None, *, space: ParameterSpace, seed: int = 0):
        super().__init__(config, space=space, seed=seed)
        self.start = {**middle(space, seed), **(self.config.start or {})}

    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        if not self.history:
            return dict(self.start)
        return self.propose(rng)

    @abstractmethod
    def propose(self, rng: np.random.Generator) -> dict[str, Any]:
        """The next point after the first (which is the starting vector)."""

    # -- helpers ---------------------------------------------------------------------------
    def best(self) -> dict[str, Any]:
        completed = self.completed
        if not completed:
            return dict(self.start)
        return dict(max(completed, key=lambda t: (t.score, -t.index)).params)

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
        patience = self.config.patience
        scores = [t.score for t in self.completed]
        if patience is None or len(scores) < self.config.min_trials:
            return None
        since = len(scores) - 1 - int(np.argmax(scores))
        if since > patience * len(scores):
            return f"no improvement in the last {since} of {len(scores)} trials"
        return None
