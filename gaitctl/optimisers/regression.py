"""QuadraTot's predictive strategies: a linear model stepped along its gradient, and support
vector regression choosing the best predicted of many candidates near the best gait."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from .strategy import Strategy, StrategyConfig


class LinearRegressionConfig(StrategyConfig):
    initial: int = Field(5, ge=2, description="random vectors evaluated before the first fit")
    step: float = Field(0.1, gt=0, le=1, description="step along the fitted gradient, a fraction of each range")


class LinearRegressionSearch(Strategy):
    """Fit score ~ a + b.u to every trial so far and step along b: the first step from the best
    of the random vectors, every later one from the point the last step reached, as the
    original code and its logs do (a chain of steps, not a restart from the best each time).
    A step never proposes a point already measured: dimensions pinned at a bound by the step
    are dropped from it, and if none is left free the next point is drawn at random."""

    Config = LinearRegressionConfig

    def propose(self, rng: np.random.Generator) -> dict[str, Any]:
        completed = self.completed
        if len(self.history) < self.config.initial or len(completed) < 2:
            return self.space.sample(rng)
        from sklearn.linear_model import LinearRegression

        u = np.array([self.space.encode(t.params) for t in completed])
        gradient = LinearRegression().fit(u, [t.score for t in completed]).coef_
        chained = len(self.history) > self.config.initial
        origin = self.space.encode(self.history[-1].params if chained else self.best())
        seen = np.array([self.space.encode(t.params) for t in self.history])
        for _ in range(len(gradient)):
            norm = np.linalg.norm(gradient)
            if norm == 0:
                break
            nxt = np.clip(origin + self.config.step * gradient / norm, 0, 1)
            params = self.feasible(nxt)
            if params is not None and not np.any(np.all(np.isclose(seen, self.space.encode(params)), axis=1)):
                return params
            pinned = np.isclose(nxt, np.where(gradient > 0, 1.0, 0.0)) & (gradient != 0)
            if not pinned.any():
                break
            gradient = np.where(pinned, 0.0, gradient)
        return self.space.sample(rng)


class SVRConfig(StrategyConfig):
    initial: int = Field(8, ge=2, description="vectors evaluated near the start before the first fit")
    neighbourhood: float = Field(0.1, gt=0, le=1, description="spread of the initial and candidate vectors")
    candidates: int = Field(100, ge=1, description="vectors near the best, ranked by the model")
    bump_by: float = Field(0.02, ge=0, le=1, description="noise added to the chosen vector (exploration)")
    C: float = Field(10.0, gt=0, description="SVR regularisation")
    gamma: float = Field(10.0, gt=0, description="RBF kernel width, in unit-cube coordinates")


class SVRSearch(Strategy):
    """scikit-learn SVR fitted to every trial; the best predicted of `candidates` near the best
    gait, bumped by a little noise so the search does not follow one narrow subspace."""

    Config = SVRConfig

    def propose(self, rng: np.random.Generator) -> dict[str, Any]:
        c = self.config
        start = self.space.encode(self.start)
        if len(self.history) < c.initial:
            return self.draw(rng, lambda r: start + r.normal(0.0, c.neighbourhood, len(start)))
        from sklearn.svm import SVR

        completed = self.completed
        u = np.array([self.space.encode(t.params) for t in completed])
        model = SVR(C=c.C, gamma=c.gamma).fit(u, [t.score for t in completed])
        best = self.space.encode(self.best())
        candidates = np.clip(best + rng.normal(0.0, c.neighbourhood, (c.candidates, len(best))), 0, 1)
        chosen = candidates[int(np.argmax(model.predict(candidates)))]
        return self.draw(rng, lambda r: chosen + r.normal(0.0, c.bump_by, len(chosen)))
