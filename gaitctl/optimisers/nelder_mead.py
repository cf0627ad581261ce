"""Nelder-Mead simplex (QuadraTot): d + 1 vertices, the starting vector and one tenth of each
range added to one dimension at a time (subtracted where adding would leave the range, as the
original code did, so every vertex is a full step away); reflection, expansion, contraction and shrink by the
standard rules, in the order scipy.optimize's Nelder-Mead applies them (checked against it in
the tests), in unit-cube coordinates with vertices kept inside the cube.

Written here because scipy's implementation is a closed loop that calls the objective itself;
an experiment needs the algorithm turned inside out into ask/tell. It runs as a generator that
yields the points to measure and receives their scores.
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from typing import Any

import numpy as np
from pydantic import Field

from gaitctl.core.trial import FinishedTrial

from .strategy import Strategy, StrategyConfig

REFLECT, EXPAND, CONTRACT, SHRINK = 1.0, 2.0, 0.5, 0.5

Steps = Generator[np.ndarray, float, None]


def simplex_steps(initial: np.ndarray, project: Callable[[np.ndarray], np.ndarray] = lambda x: x) -> Steps:
    """Minimise by Nelder-Mead: yields points, receives their values (send), forever."""
    sim = np.array([project(v) for v in initial], dtype=float)
    values = np.empty(len(sim))
    for i, vertex in enumerate(sim):
        values[i] = yield vertex
    while True:
        order = np.argsort(values, kind="stable")
        sim, values = sim[order], values[order]
        centroid = sim[:-1].mean(axis=0)
        reflected = project((1 + REFLECT) * centroid - REFLECT * sim[-1])
        f_reflected = yield reflected
        shrink = False
        if f_reflected < values[0]:
            expanded = project((1 + REFLECT * EXPAND) * centroid - REFLECT * EXPAND * sim[-1])
            f_expanded = yield expanded
            sim[-1], values[-1] = (expanded, f_expanded) if f_expanded < f_reflected else (reflected, f_reflected)
        elif f_reflected < values[-2]:
            sim[-1], values[-1] = reflected, f_reflected
        elif f_reflected < values[-1]:
            outside = project((1 + CONTRACT * REFLECT) * centroid - CONTRACT * REFLECT * sim[-1])
            f_outside = yield outside
            if f_outside <= f_reflected:
                sim[-1], values[-1] = outside, f_outside
            else:
                shrink = True
        else:
            inside = project((1 - CONTRACT) * centroid + CONTRACT * sim[-1])
            f_inside = yield inside
            if f_inside < values[-1]:
                sim[-1], values[-1] = inside, f_inside
            else:
                shrink = True
        if shrink:
            for j in range(1, len(sim)):
                sim[j] = project(sim[0] + SHRINK * (sim[j] - sim[0]))
                values[j] = yield sim[j]


class NelderMeadConfig(StrategyConfig):
    initial_step: float = Field(0.1, gt=0, le=1, description="vertex offsets, a fraction of each range")


class NelderMead(Strategy):
    Config = NelderMeadConfig

    def __init__(self, config=None, *, space, seed: int = 0):
        super().__init__(config, space=space, seed=seed)
        start = space.encode(self.start)
        step = np.where(start + self.config.initial_step < 1.0, self.config.initial_step, -self.config.initial_step)
        vertices = [start] + [start + step[i] * np.eye(len(start))[i] for i in range(len(start))]
        self._steps = simplex_steps(np.array(vertices), lambda x: np.clip(x, 0.0, 1.0))
        self._pending = self._next(None)

    def _next(self, value: float | None) -> dict[str, Any]:
        """Advance the simplex to its next feasible point; infeasible ones count as the worst."""
        point = next(self._steps) if value is None else self._steps.send(value)
        params = self.feasible(point)
        while params is None:
            point = self._steps.send(np.inf)
            params = self.feasible(point)
        return params

    def propose(self, rng: np.random.Generator) -> dict[str, Any]:
        return dict(self._pending)

    def tell(self, trial: FinishedTrial) -> None:
        super().tell(trial)
        self._pending = self._next(-trial.score if trial.score is not None else np.inf)
