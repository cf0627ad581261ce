"""Objective functions for trying strategies in simulation, as QuadraTot did on a Gaussian
bump before going to the robot. Each takes {parameter name: value} and returns a score.
"""

from __future__ import annotations

import math
import random
from typing import Any


def gaussian_bump(params: dict[str, Any], centre: float = 0.7, width: float = 0.2) -> float:
    """exp(-|x - c|^2 / (2 w^2)) over the numeric parameters scaled to their own [0, 1]."""
    values = [float(v) for v in params.values() if isinstance(v, (int, float))]
    return math.exp(-sum((v - centre) ** 2 for v in values) / (2 * width**2))


def zero(params: dict[str, Any]) -> float:
    """Costs nothing and scores nothing: for measuring the runner's own overhead."""
    return 0.0


class RandomBump:
    """The simulated fitness QuadraTot tuned its SVR strategy on: a Gaussian of height `peak`
    whose width is `width` of each range, centred at a random point drawn from `centre_seed`
    (default: the run's seed, so every seed meets another bump). Ranges default to SineModel5's."""

    def __init__(self, peak: float = 100.0, width: float = 0.2, centre_seed: int | None = None, seed: int = 0,
                 ranges: dict[str, tuple[float, float]] | None = None):
        from .quadratot.space import SINE5_DIMENSIONS

        self.ranges = ranges or {n: (d["low"], d["high"]) for n, d in SINE5_DIMENSIONS.items()}
        rng = random.Random(seed if centre_seed is None else centre_seed)
        self.centre = {n: rng.random() for n in self.ranges}
        self.peak, self.width = peak, width

    def __call__(self, params: dict[str, Any]) -> float:
        total = 0.0
        for name, (low, high) in self.ranges.items():
            total += ((float(params[name]) - low) / (high - low) - self.centre[name]) ** 2
        return self.peak * math.exp(-total / (2 * self.width**2))
