"""Objective functions for trying strategies in simulation, as QuadraTot did on a Gaussian
bump before going to the robot. Each takes {parameter name: value} and returns a score.

The standard test problems (Branin, Hartmann-6, Rosenbrock) are minimised by convention; as
function robots they score -f(x), so the best score is -optimum. Their noisy variants are the
recipes under recipes/functions/ that set the function robot's `noise_std`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from gaitctl.core.errors import GaitctlError


def gaussian_bump(params: dict[str, Any], centre: float = 0.7, width: float = 0.2) -> float:
    """exp(-|x - c|^2 / (2 w^2)) over the numeric parameters scaled to their own [0, 1]."""
    values = [float(v) for v in params.values() if isinstance(v, (int, float))]
    return math.exp(-sum((v - centre) ** 2 for v in values) / (2 * width**2))


def zero(params: dict[str, Any]) -> float:
    """Costs nothing and scores nothing: for measuring the runner's own overhead."""
    return 0.0


@dataclass(frozen=True)
class Problem:
    """A standard minimisation problem with its known optimum and argmin(s). Called with
    {parameter name: value}, it reads x from the parameters named x1, x2, ... xd, whatever the
    order the recipe lists them in, and returns the score -f(x)."""

    name: str
    f: Callable[[np.ndarray], float]
    optimum: float
    argmins: tuple[tuple[float, ...], ...]  # Rosenbrock's in 2 dimensions; argmins_in(d) for any
    bounds: tuple[tuple[float, float], ...]  # the usual search box (Rosenbrock's in 2 dimensions)
    dimensions: int | None  # None: any number from 2

    @property
    def best_score(self) -> float:
        """The best score a function robot can measure on it: -optimum (a campaign's regret)."""
        return -self.optimum

    def argmins_in(self, dimensions: int) -> tuple[tuple[float, ...], ...]:
        """The argmin(s) in `dimensions` dimensions."""
        self._check(dimensions)
        return self.argmins if self.dimensions else tuple(a[:1] * dimensions for a in self.argmins)

    def value(self, x: Any) -> float:
        """f(x), the value minimised."""
        x = np.asarray(x, dtype=float)
        self._check(x.size)
        return float(self.f(x))

    def __call__(self, params: dict[str, Any]) -> float:
        return 0.0 - self.value([float(params[f"x{i}"]) for i in range(1, (self.dimensions or len(params)) + 1)])

    def check_space(self, space: Any) -> list[str]:
        """Why `space` is not this problem's, or nothing: its dimensions must be the numbers
        x1 ... xd (d fixed by the problem, or any from 2), so a recipe cannot name them by
        position and the check is made before a run directory exists."""
        names = list(space.dimensions)
        d = self.dimensions or max(2, len(names))
        wanted = [f"x{i}" for i in range(1, d + 1)]
        problems = []
        if set(names) != set(wanted):
            missing = [n for n in wanted if n not in names]
            extra = [n for n in names if n not in wanted]
            problems.append(f"{self.name} takes {'the' if self.dimensions else 'at least 2'} numeric dimensions "
                            f"{', '.join(wanted) if self.dimensions else 'x1, x2, ...'}; space.dimensions has "
                            f"{', '.join(names)}" + (f", missing {', '.join(missing)}" if missing else "")
                            + (f", unexpected {', '.join(extra)}" if extra else ""))
        problems += [f"{self.name} takes a number for {n}; space.dimensions.{n} is not numeric"
                     for n in wanted if n in space.dimensions and not space.dimensions[n].is_numeric]
        return problems

    def _check(self, dimensions: int) -> None:
        if (self.dimensions or dimensions) != dimensions or dimensions < 2:
            wanted = self.dimensions or "at least 2"
            raise GaitctlError(f"{self.name} takes {wanted} numeric parameters, but got {dimensions}")


def _branin(x: np.ndarray) -> float:
    x1, x2 = x
    return (x2 - 5.1 / (4 * math.pi**2) * x1**2 + 5 / math.pi * x1 - 6) ** 2 + 10 * (1 - 1 / (8 * math.pi)) * math.cos(x1) + 10


_HARTMANN_A = np.array([[10, 3, 17, 3.5, 1.7, 8], [0.05, 10, 17, 0.1, 8, 14], [3, 3.5, 1.7, 10, 17, 8],
                        [17, 8, 0.05, 10, 0.1, 14]])
_HARTMANN_P = 1e-4 * np.array([[1312, 1696, 5569, 124, 8283, 5886], [2329, 4135, 8307, 3736, 1004, 9991],
                               [2348, 1451, 3522, 2883, 3047, 6650], [4047, 8828, 8732, 5743, 1091, 381]])
_HARTMANN_ALPHA = np.array([1.0, 1.2, 3.0, 3.2])


def _hartmann6(x: np.ndarray) -> float:
    return float(-np.sum(_HARTMANN_ALPHA * np.exp(-np.sum(_HARTMANN_A * (x - _HARTMANN_P) ** 2, axis=1))))


def _rosenbrock(x: np.ndarray) -> float:
    return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))


branin = Problem("branin", _branin, 0.397887, ((-math.pi, 12.275), (math.pi, 2.275), (9.42478, 2.475)),
                 ((-5.0, 10.0), (0.0, 15.0)), 2)
hartmann6 = Problem("hartmann6", _hartmann6, -3.32237,
                    ((0.20169, 0.150011, 0.476874, 0.275332, 0.311652, 0.6573),), ((0.0, 1.0),) * 6, 6)
rosenbrock = Problem("rosenbrock", _rosenbrock, 0.0, ((1.0, 1.0),), ((-5.0, 10.0),) * 2, None)
