"""Kohl & Stone's policy gradient (QuadraTot's N-dimensional policy gradient descent).

Each iteration evaluates `policies` vectors around the current one, every dimension moved by
-epsilon, 0 or +epsilon at random; per dimension the gradient is the mean score of the +epsilon
group minus that of the -epsilon group (zero where the unmoved group beats both); the vector
then moves a fixed step along the normalised gradient. Coordinates are the unit cube.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from ..trial import FinishedTrial
from .base import ask_rng
from .strategy import Strategy, StrategyConfig


class PolicyGradientConfig(StrategyConfig):
    policies: int = Field(10, ge=2, description="perturbed vectors per gradient estimate")
    epsilon: float = Field(0.05, gt=0, le=0.5, description="perturbation, a fraction of each range")
    step: float = Field(0.1, gt=0, le=1, description="step along the normalised gradient, a fraction of each range")


class PolicyGradient(Strategy):
    Config = PolicyGradientConfig

    def __init__(self, config=None, *, space, seed: int = 0):
        super().__init__(config, space=space, seed=seed)
        self.centre = space.encode(self.start)
        self._batch: list[tuple[np.ndarray, float]] = []

    def _signs(self, index: int) -> np.ndarray:
        # drawn first from ask number `index`'s own generator, so tell can re-derive it on replay
        return ask_rng(self.seed, index).integers(-1, 2, len(self.centre))

    def propose(self, rng: np.random.Generator) -> dict[str, Any]:
        index = len(self.history)
        signs = self._signs(index)
        params = self.feasible(np.clip(self.centre + self.config.epsilon * signs, 0, 1))
        return params if params is not None else self.draw(rng, lambda r: self.centre + self.config.epsilon *
                                                           r.integers(-1, 2, len(self.centre)))

    def tell(self, trial: FinishedTrial) -> None:
        super().tell(trial)
        if trial.index == 0 or trial.score is None:
            return
        self._batch.append((self._signs(trial.index), trial.score))
        if len(self._batch) == self.config.policies:
            self.centre = np.clip(self.centre + self.config.step * self._direction(), 0, 1)
            self._batch = []

    def _direction(self) -> np.ndarray:
        signs = np.array([s for s, _ in self._batch])
        scores = np.array([v for _, v in self._batch])
        gradient = np.zeros(signs.shape[1])
        for d in range(signs.shape[1]):
            groups = {g: scores[signs[:, d] == g] for g in (-1, 0, 1)}
            means = {g: v.mean() for g, v in groups.items() if len(v)}
            if 1 in means and -1 in means and not (0 in means and means[0] > max(means[1], means[-1])):
                gradient[d] = means[1] - means[-1]
        norm = np.linalg.norm(gradient)
        return gradient / norm if norm > 0 else gradient
