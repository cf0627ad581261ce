"""Each dimension on its own through its range, around a centre (QuadraTot's
explore_dimensions; the millirobot's frequency sweep): shows which dimensions matter and,
with repeats, how noisy each point is. Every sweep measures the centre itself too, in its
place among the swept values (as the original RunManager did), so the sweeps cross at a
measured point."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.optimiser import Optimiser, structured_problem
from gaitctl.core.space import Continuous, Fixed, ParameterSpace, Value


class ExploreConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    centre: dict[str, Value] | None = Field(None, description="the point the sweeps cross (default: the middle)")
    points: int = Field(11, ge=2, le=1000, description="values per dimension (a discrete one: at most its own)")
    dimensions: list[str] | None = Field(None, min_length=1, description="which to vary (default: every free one)")


def middle(space: ParameterSpace, seed: int) -> dict[str, Value]:
    """The middle of every range (middle value of a grid), or a seeded feasible point if that
    breaks a constraint."""
    params: dict[str, Value] = {}
    for name, dim in space.dimensions.items():
        if isinstance(dim, Continuous):
            params[name] = (dim.low + dim.high) / 2
        else:
            values = dim.values()
            params[name] = values[len(values) // 2]
    if space.violation(params) is None:
        return params
    return space.sample(np.random.default_rng(np.random.SeedSequence([seed, 5])))


def _with_centre(values: list, centre: Value) -> list:
    """The swept values with the centre's own value in its place (unless already among them)."""
    numeric = isinstance(centre, (int, float))
    if any(v == centre or (numeric and isinstance(v, float) and np.isclose(v, centre)) for v in values):
        return values
    after = next((i for i, v in enumerate(values) if numeric and isinstance(v, (int, float)) and v > centre),
                 len(values))
    return values[:after] + [centre] + values[after:]


def sweep_points(space: ParameterSpace, config: ExploreConfig, seed: int = 0) -> list[dict[str, Value]]:
    """The points to measure, dimension after dimension; those breaking a constraint are left out."""
    centre = {**middle(space, seed), **(config.centre or {})}
    names = config.dimensions or [n for n in space.names if not isinstance(space.dimensions[n], Fixed)]
    points = []
    for name in names:
        dim = space.dimensions[name]
        if isinstance(dim, Continuous):
            values = [float(v) for v in np.linspace(dim.low, dim.high, config.points)]
        else:
            grid = dim.values()
            picks = np.unique(np.round(np.linspace(0, len(grid) - 1, min(config.points, len(grid)))).astype(int))
            values = [grid[i] for i in picks]
        for value in _with_centre(values, centre[name]):
            params = {**centre, name: value}
            if space.violation(params) is None:
                points.append(params)
    return points


class Explore(Optimiser):
    Config = ExploreConfig

    @classmethod
    def check(cls, config: ExploreConfig, space: ParameterSpace) -> list[tuple[tuple, str]]:
        if not space.is_vector:
            return [((), structured_problem(space))]
        problems = []
        if config.centre is not None:
            full = {**middle(space, 0), **config.centre}
            problem = space.violation(full) if set(config.centre) <= set(space.names) else \
                f"unknown dimensions {sorted(set(config.centre) - set(space.names))}"
            if problem:
                problems.append((("centre",), problem))
        for name in config.dimensions or []:
            if name not in space.dimensions or isinstance(space.dimensions[name], Fixed):
                problems.append((("dimensions",), f"{name!r} is not a free dimension of the space"))
        return problems

    def __init__(self, config: ExploreConfig | None = None, *, space: ParameterSpace, seed: int = 0):
        super().__init__(config, space=space, seed=seed)
        self.centre = {**middle(space, seed), **(self.config.centre or {})}
        self._points = sweep_points(space, self.config, seed)

    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        return dict(self._points[len(self.history) % len(self._points)])

    def describe(self) -> dict[str, Any]:
        return {"centre": self.centre, "points": len(self._points)}

    def stop_reason(self) -> str | None:
        if len(self.history) >= len(self._points):
            return f"all {len(self._points)} points of the sweep measured"
        return None
