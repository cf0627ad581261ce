"""Global-best particle swarm optimisation, vectorised over the swarm.

Written here rather than taken from pyswarms (the paper's choice): pyswarms 1.3.0 (2021, no
release since) draws from NumPy's global random state, which would make a gait depend on
whatever else ran in the process and break the rule that an ask draws only from the generator
it is given; what remains of it is these twenty lines. Constriction coefficients of Clerc and
Kennedy (2002): w = 0.7298, c1 = c2 = 1.49618. Positions leaving the box are put back on its
face and lose that velocity component.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class SwarmResult:
    best: np.ndarray
    cost: float
    history: np.ndarray  # best cost after each iteration


def minimise(cost: Callable[[np.ndarray], np.ndarray], low: np.ndarray, high: np.ndarray, *, particles: int,
             iterations: int, rng: np.random.Generator, inertia: float = 0.7298, cognitive: float = 1.49618,
             social: float = 1.49618, max_speed: float = 0.2) -> SwarmResult:
    """Minimise `cost` (maps (P, D) positions to (P,) costs) over the box [low, high]."""
    low, high = np.asarray(low, float), np.asarray(high, float)
    span = high - low
    x = low + rng.random((particles, low.size)) * span
    v = (rng.random(x.shape) - 0.5) * span * max_speed
    f = cost(x)
    own_x, own_f = x.copy(), f.copy()
    g = int(np.argmin(f))
    best_x, best_f = x[g].copy(), float(f[g])
    history = np.empty(iterations)
    for i in range(iterations):
        r1, r2 = rng.random(x.shape), rng.random(x.shape)
        v = inertia * v + cognitive * r1 * (own_x - x) + social * r2 * (best_x - x)
        v = np.clip(v, -max_speed * span, max_speed * span)
        x = x + v
        outside = (x < low) | (x > high)
        x = np.clip(x, low, high)
        v[outside] = 0.0
        f = cost(x)
        better = f < own_f
        own_x[better], own_f[better] = x[better], f[better]
        g = int(np.argmin(own_f))
        if own_f[g] < best_f:
            best_x, best_f = own_x[g].copy(), float(own_f[g])
        history[i] = best_f
    return SwarmResult(best_x, best_f, history)
