"""Objective functions for trying strategies in simulation, as QuadraTot did on a Gaussian
bump before going to the robot. Each takes {parameter name: value} and returns a score.
"""

from __future__ import annotations

import math
from typing import Any


def gaussian_bump(params: dict[str, Any], centre: float = 0.7, width: float = 0.2) -> float:
    """exp(-|x - c|^2 / (2 w^2)) over the numeric parameters scaled to their own [0, 1]."""
    values = [float(v) for v in params.values() if isinstance(v, (int, float))]
    return math.exp(-sum((v - centre) ** 2 for v in values) / (2 * width**2))


def zero(params: dict[str, Any]) -> float:
    """Costs nothing and scores nothing: for measuring the runner's own overhead."""
    return 0.0
