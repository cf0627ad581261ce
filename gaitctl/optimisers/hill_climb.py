"""Random hill climbing from the best gait so far (QuadraTot): change one parameter to a
uniform draw in its range, or all parameters by Gaussian noise."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from .strategy import Strategy, StrategyConfig


class UniformHillClimb(Strategy):
    """A neighbour of the best: one parameter replaced by a uniform draw over its range."""

    def propose(self, rng: np.random.Generator) -> dict[str, Any]:
        centre = self.space.encode(self.best())

        def neighbour(r: np.random.Generator) -> np.ndarray:
            u = centre.copy()
            u[r.integers(len(u))] = r.random()
            return u
        return self.draw(rng, neighbour)


class GaussianConfig(StrategyConfig):
    sigma: float = Field(0.05, gt=0, le=1, description="noise standard deviation, a fraction of each range")


class GaussianHillClimb(Strategy):
    """A neighbour of the best: every parameter moved by Gaussian noise, redrawn until inside."""

    Config = GaussianConfig

    def propose(self, rng: np.random.Generator) -> dict[str, Any]:
        centre = self.space.encode(self.best())
        return self.draw(rng, lambda r: centre + r.normal(0.0, self.config.sigma, len(centre)))
