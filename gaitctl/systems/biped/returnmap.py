"""The return map x(n) -> x(n+1) at theta_roll = 0, d theta_roll/dt > 0, its fixed points, and
the paper's eigenvalue estimate: from many trials, each trial's equilibrium x(inf) and a
least-squares A in x(n+1) - x(inf) = A (x(n) - x(inf)), with a bootstrap over trials."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .model import Terrain
from .tiles import TilePolicy
from .walker import State, Walker


def next_crossing(walker: Walker, policy: TilePolicy, terrain: Terrain, velocity: float,
                  rng: np.random.Generator) -> float:
    """The true roll velocity at the next crossing from a crossing at `velocity` (0 if the
    walker halts or falls on the way)."""
    step, _ = walker.step(State.crossing(velocity), policy, terrain, rng)
    return step.true_roll_velocity if step.outcome == "crossed" else 0.0


def fixed_point(walker: Walker, policy: TilePolicy, terrain: Terrain, low: float = 0.1,
                high: float = 2.0, points: int = 20) -> float | None:
    """The lowest stable walking fixed point of the noise-free map in [low, high] (where
    x(n+1) - x(n) turns from positive to negative), or None."""
    rng = np.random.default_rng(0)
    gap = lambda v: next_crossing(walker, policy, terrain, v, rng) - v
    grid = np.linspace(low, high, points)
    values = [gap(v) for v in grid]
    for i in range(points - 1):
        if values[i] > 0 >= values[i + 1]:
            return brentq(gap, grid[i], grid[i + 1], xtol=1e-5)
    return None


def slope(walker: Walker, policy: TilePolicy, terrain: Terrain, at: float, h: float = 0.02) -> float:
    rng = np.random.default_rng(0)
    return (next_crossing(walker, policy, terrain, at + h, rng) -
            next_crossing(walker, policy, terrain, at - h, rng)) / (2 * h)


@dataclass(frozen=True)
class Trials:
    """Return-map sequences x^i(0..N) of roll velocity, one row per trial."""

    crossings: np.ndarray

    @classmethod
    def run(cls, walker: Walker, policy: TilePolicy, terrain: Terrain, starts: np.ndarray, steps: int,
            seed: int) -> Trials:
        rows = []
        for i, start in enumerate(starts):
            rng = np.random.default_rng([seed, i])
            state, row = State.crossing(float(start)), [float(start)]
            for _ in range(steps):
                step, state = walker.step(state, policy, terrain, rng)
                if step.outcome != "crossed":
                    break
                row.append(step.roll_velocity)
            rows.append(row + [np.nan] * (steps + 1 - len(row)))
        return cls(np.array(rows))


def fit_eigenvalue(crossings: np.ndarray, tail: int = 10) -> float:
    """Least-squares A of x(n+1) - x(inf) = A (x(n) - x(inf)) over the trials given (rows),
    x(inf) being each trial's mean over its last `tail` crossings. Trials that stopped
    (NaN) are left out, as the paper's robot stopped producing points when it fell."""
    whole = crossings[~np.isnan(crossings).any(axis=1)]
    if len(whole) == 0:
        return float("nan")
    deviation = whole - whole[:, -tail:].mean(axis=1, keepdims=True)
    now, later = deviation[:, :-tail - 1].ravel(), deviation[:, 1:-tail].ravel()
    return float(np.dot(now, later) / np.dot(now, now))


def bootstrap(crossings: np.ndarray, draws: int = 1000, seed: int = 0, level: float = 0.95,
              tail: int = 10) -> tuple[float, float, float]:
    """The fitted eigenvalue and its percentile bootstrap interval, resampling trials."""
    rng = np.random.default_rng(seed)
    n = len(crossings)
    values = np.array([fit_eigenvalue(crossings[rng.integers(0, n, n)], tail) for _ in range(draws)])
    if np.isnan(values).all():  # no resample has a walk to fit: no interval (and no numpy warning)
        return fit_eigenvalue(crossings, tail), float("nan"), float("nan")
    low, high = np.nanpercentile(values, [50 * (1 - level), 50 * (1 + level)])
    return fit_eigenvalue(crossings, tail), float(low), float(high)
