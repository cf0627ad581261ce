"""QuadraTot's simulated fitness for trying strategies before the robot: a Gaussian bump over
SineModel5's ranges (a function robot's target: `gaitctl.systems.quadratot.bump:RandomBump`)."""

from __future__ import annotations

import math
import random
from typing import Any


class RandomBump:
    """The simulated fitness QuadraTot tuned its SVR strategy on: a Gaussian of height `peak`
    whose width is `width` of each range, centred at a random point drawn from `centre_seed`
    (default: the run's seed, so every seed meets another bump). Ranges default to SineModel5's."""

    def __init__(self, peak: float = 100.0, width: float = 0.2, centre_seed: int | None = None, seed: int = 0,
                 ranges: dict[str, tuple[float, float]] | None = None):
        from .space import SINE5_DIMENSIONS

        self.ranges = ranges or {n: (d["low"], d["high"]) for n, d in SINE5_DIMENSIONS.items()}
        rng = random.Random(seed if centre_seed is None else centre_seed)
        self.centre = {n: rng.random() for n in self.ranges}
        self.peak, self.width = peak, width

    def __call__(self, params: dict[str, Any]) -> float:
        total = 0.0
        for name, (low, high) in self.ranges.items():
            total += ((float(params[name]) - low) / (high - low) - self.centre[name]) ** 2
        return self.peak * math.exp(-total / (2 * self.width**2))
