"""Uniform random search over the feasible set."""

from __future__ import annotations

from typing import Any

import numpy as np

from .base import Optimiser


class RandomSearch(Optimiser):
    """Each ask is an independent uniform draw from the feasible points of the space."""

    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        return self.space.sample(rng)
