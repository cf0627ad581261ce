"""Kohl & Stone's policy gradient (QuadraTot's N-dimensional policy gradient descent).

Each iteration measures the current vector and `policies` vectors around it, every dimension
moved by -epsilon, 0 or +epsilon at random (8 by default, as the original code used: with 5
dimensions each of the three groups then holds about 8/3 vectors per dimension, a noisy but
cheap estimate at 9 runs an iteration). Per dimension, vectors are grouped by the offset
actually applied, so a perturbation clipped to nothing at a bound counts as unmoved; the
gradient is the mean score of the +epsilon group minus that of the -epsilon group (zero where
the unmoved group beats both), and the vector moves a fixed step along the normalised
gradient. Coordinates are the unit cube.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from gaitctl.core.trial import FinishedTrial

from .strategy import Strategy, StrategyConfig


class PolicyGradientConfig(StrategyConfig):
    policies: int = Field(8, ge=2, description="perturbed vectors per gradient estimate, besides the current one")
    epsilon: float = Field(0.05, gt=0, le=0.5, description="perturbation, a fraction of each range")
    step: float = Field(0.1, gt=0, le=1, description="step along the normalised gradient, a fraction of each range")


class PolicyGradient(Strategy):
    Config = PolicyGradientConfig

    def __init__(self, config=None, *, space, seed: int = 0):
        super().__init__(config, space=space, seed=seed)
        self.centre = space.encode(self.start)
        self._batch: list[tuple[np.ndarray, float | None]] = []

    def propose(self, rng: np.random.Generator) -> dict[str, Any]:
        if not self._batch:  # each iteration measures its current vector first
            params = self.feasible(self.centre)
            if params is not None and not any(t.score is None and t.params == params for t in self.history):
                return params
        signs = rng.integers(-1, 2, len(self.centre))
        params = self.feasible(np.clip(self.centre + self.config.epsilon * signs, 0, 1))
        return params if params is not None else self.draw(rng, lambda r: self.centre + self.config.epsilon *
                                                           r.integers(-1, 2, len(self.centre)))

    def tell(self, trial: FinishedTrial) -> None:
        super().tell(trial)
        offset = self.space.encode(trial.params) - self.centre
        self._batch.append((np.where(np.abs(offset) > 1e-9, np.sign(offset), 0.0), trial.score))
        if len(self._batch) == self.config.policies + 1:
            self.centre = np.clip(self.centre + self.config.step * self._direction(), 0, 1)
            self._batch = []

    def _direction(self) -> np.ndarray:
        measured = [(s, v) for s, v in self._batch if v is not None]
        if not measured:
            return np.zeros_like(self.centre)
        signs = np.array([s for s, _ in measured])
        scores = np.array([v for _, v in measured])
        gradient = np.zeros(signs.shape[1])
        for d in range(signs.shape[1]):
            groups = {g: scores[signs[:, d] == g] for g in (-1, 0, 1)}
            means = {g: v.mean() for g, v in groups.items() if len(v)}
            if 1 in means and -1 in means and not (0 in means and means[0] > max(means[1], means[-1])):
                gradient[d] = means[1] - means[-1]
        norm = np.linalg.norm(gradient)
        return gradient / norm if norm > 0 else gradient
