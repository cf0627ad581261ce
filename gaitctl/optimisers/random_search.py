"""Uniform random search over the feasible set (QuadraTot's baseline)."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from .strategy import Strategy, StrategyConfig


class RandomConfig(StrategyConfig):
    patience: float | None = Field(None, gt=0, le=1, description="stopping rule as for the strategies; "
                                                                  "default: never, the budget decides")


class RandomSearch(Strategy):
    """Independent uniform draws from the feasible points; the starting vector first, if given."""

    Config = RandomConfig

    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        if not self.history and self.config.start is not None:
            return dict(self.start)
        return self.space.sample(rng)

    def propose(self, rng: np.random.Generator) -> dict[str, Any]:
        return self.space.sample(rng)
