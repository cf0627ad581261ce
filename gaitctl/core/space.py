"""Parameter spaces: named dimensions with units, linear constraints, grids, unit-cube maps.

Dimensions are written in recipes as mappings whose keys say what they are:

    B_max: {low: 5, high: 12, step: 1, unit: mT}                  # stepped
    f: {unit: Hz, segments: [{low: 0.5, high: 2, step: 0.25},
                             {low: 2, high: 20, step: 2}]}         # piecewise grid
    phase: {low: 0, high: 6.283, unit: rad}                       # continuous
    gait: {choices: [trot, pace]}                                 # explicit choices
    alpha1: {value: 30, unit: deg}                                # fixed

Optimisers that work in normalised coordinates use `encode`/`decode`: each free dimension maps
to [0, 1]; a discrete dimension's values share the interval equally, so every grid point is
as easy to reach as any other, whatever the spacing of the grid.
"""

from __future__ import annotations

import math
from functools import cached_property
from typing import Annotated, Any, ClassVar, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, model_validator

from .constraints import LinearConstraint, parse_constraint

#: most values one grid dimension may have (its values are held as a list)
MAX_LEVELS = 1_000_000
#: most points of a whole grid that are listed (sweeps, grid GPs, constraint filtering);
#: larger grids are counted arithmetically and sampled without being listed
MAX_ENUMERATION = 50_000_000
_CHUNK = 1 << 20
_DECIMALS = 12
#: unit-cube coordinates this close to a face are on it: a gradient search that stops at a bound
#: returns it with float noise (1e-14, not 0), which would be logged as phase=1.063e-14
ON_FACE = 1e-9

Value = Union[int, float, str]


class _Dimension(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    unit: str = ""
    description: str = ""

    is_discrete: ClassVar[bool] = True
    is_numeric: ClassVar[bool] = True

    def values(self) -> list[Value]:
        """Every value of a discrete dimension, ascending for numeric grids (cached)."""
        return self._values

    def contains(self, value: Any) -> bool:
        return not isinstance(value, bool) and value in self._value_set

    @cached_property
    def _values(self) -> list[Value]:
        return self._compute_values()

    @cached_property
    def _value_set(self) -> set:
        return set(self._values)

    def _compute_values(self) -> list[Value]:
        raise TypeError(f"{type(self).__name__} has no finite list of values")


def _grid(low: float, high: float, step: float) -> list[Value]:
    count = round((high - low) / step)
    values = np.round(low + step * np.arange(count + 1), _DECIMALS)
    if all(float(x).is_integer() for x in (low, high, step)):
        return [int(v) for v in values]
    return [float(v) for v in values]


def _check_multiple(low: float, high: float, step: float) -> int:
    """Number of grid values from low to high in steps of step (checked to be few enough)."""
    if not all(math.isfinite(x) for x in (low, high, step)):
        raise ValueError(f"low, high and step must be finite, but got low={low}, high={high}, step={step}")
    if step <= 0:
        raise ValueError(f"`step > 0` must hold, but got step={step}")
    if high <= low:
        raise ValueError(f"`low < high` must hold, but got low={low}, high={high}")
    count = (high - low) / step
    if not count < MAX_LEVELS:
        values = f"{count + 1:,.0f}" if math.isfinite(count) else "too many"
        raise ValueError(f"step={step} gives {values} values from {low} to {high}, more than the {MAX_LEVELS:,} "
                         "a grid dimension may have; use a coarser step, or no step for a continuous dimension")
    if abs(count - round(count)) > 1e-9 * max(1.0, count):
        raise ValueError(f"high - low must be a whole number of steps, but got low={low}, high={high}, step={step}")
    return round(count) + 1


class Continuous(_Dimension):
    low: float
    high: float
    is_discrete: ClassVar[bool] = False

    @model_validator(mode="after")
    def _check(self) -> Continuous:
        if not math.isfinite(self.high - self.low) or self.high <= self.low:  # the width too: it scales the unit cube
            raise ValueError(f"`low < high` must hold with finite bounds and width, but got low={self.low}, "
                             f"high={self.high}")
        return self

    def contains(self, value: Any) -> bool:
        return isinstance(value, (int, float)) and self.low <= value <= self.high


def from_unit(u: float, low: float, high: float) -> float:
    """The value at unit coordinate `u` of [low, high]: clipped into it, and exactly low or high
    within ON_FACE of either end."""
    if u <= ON_FACE:
        return float(low)
    if u >= 1.0 - ON_FACE:
        return float(high)
    return float(low + u * (high - low))


class _Grid(_Dimension):
    """A numeric grid; `extra_values` may be evaluated (a hand-tuned 11 Hz) but are not grid points."""

    extra_values: list[float] = []

    def contains(self, value: Any) -> bool:
        return super().contains(value) or (not isinstance(value, bool) and value in self.extra_values)

    def _check_extra(self) -> None:
        values = self.values()
        for extra in self.extra_values:
            if not values[0] <= extra <= values[-1] or extra in self._value_set:
                raise ValueError(f"extra value {extra} must lie inside {values[0]} .. {values[-1]} and off the grid")


class Stepped(_Grid):
    low: float
    high: float
    step: float

    @model_validator(mode="after")
    def _check(self) -> Stepped:
        _check_multiple(self.low, self.high, self.step)
        self._check_extra()
        return self

    def _compute_values(self) -> list[Value]:
        return _grid(self.low, self.high, self.step)


class Segment(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    low: float
    high: float
    step: float

    @model_validator(mode="after")
    def _check(self) -> Segment:
        _check_multiple(self.low, self.high, self.step)
        return self


class Piecewise(_Grid):
    """Closed segments, each with its own step, joined in ascending order."""

    segments: list[Segment] = Field(min_length=1)

    @model_validator(mode="after")
    def _check(self) -> Piecewise:
        count = sum(_check_multiple(s.low, s.high, s.step) for s in self.segments)
        if count > MAX_LEVELS:
            raise ValueError(f"the segments have {count:,} values, more than the {MAX_LEVELS:,} a grid dimension may have")
        for before, after in zip(self.segments, self.segments[1:]):
            if after.low < before.high:
                raise ValueError(f"segments must ascend without overlap, but {after.low} < {before.high}")
        self._check_extra()
        return self

    def _compute_values(self) -> list[Value]:
        out: list[Value] = []
        for segment in self.segments:
            out.extend(v for v in _grid(segment.low, segment.high, segment.step) if not out or v > out[-1])
        if any(isinstance(v, float) for v in out):
            out = [float(v) for v in out]
        return out


class Choices(_Dimension):
    choices: list[Value] = Field(min_length=1)

    @model_validator(mode="after")
    def _check(self) -> Choices:
        if len(set(self.choices)) != len(self.choices):
            raise ValueError(f"choices must be distinct, but got {self.choices}")
        return self

    @property
    def is_numeric(self) -> bool:  # type: ignore[override]
        return all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in self.choices)

    def _compute_values(self) -> list[Value]:
        return list(self.choices)


class Fixed(_Dimension):
    value: Value

    @property
    def is_numeric(self) -> bool:  # type: ignore[override]
        return isinstance(self.value, (int, float)) and not isinstance(self.value, bool)

    def _compute_values(self) -> list[Value]:
        return [self.value]


class Structured(_Dimension):
    """A JSON value (mapping or list) proposed whole, such as an evolved controller network.
    Only optimisers that build such values (hyperneat) can search a space that has one."""

    structured: bool = Field(description="true")
    is_discrete: ClassVar[bool] = False
    is_numeric: ClassVar[bool] = False

    def contains(self, value: Any) -> bool:
        return isinstance(value, (dict, list))


def _dimension_kind(raw: Any) -> str:
    if isinstance(raw, _Dimension):
        return type(raw).__name__.lower()
    if not isinstance(raw, dict):
        return "fixed"
    for key, kind in (("structured", "structured"), ("value", "fixed"), ("choices", "choices"),
                      ("segments", "piecewise"), ("step", "stepped")):
        if key in raw:
            return kind
    return "continuous"


def _shorthand(raw: Any) -> Any:
    """`alpha1: 30` means a fixed value and `gait: [trot, pace]` a list of choices."""
    if isinstance(raw, list):
        return {"choices": raw}
    if isinstance(raw, (int, float, str)) and not isinstance(raw, bool):
        return {"value": raw}
    return raw


Dimension = Annotated[
    Union[
        Annotated[Continuous, Tag("continuous")],
        Annotated[Stepped, Tag("stepped")],
        Annotated[Piecewise, Tag("piecewise")],
        Annotated[Choices, Tag("choices")],
        Annotated[Fixed, Tag("fixed")],
        Annotated[Structured, Tag("structured")],
    ],
    Discriminator(_dimension_kind),
]


class SpaceSpec(BaseModel):
    """The `space:` section of a recipe."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    dimensions: dict[Annotated[str, Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")], Dimension] = Field(min_length=1)
    constraints: list[str] = []

    @model_validator(mode="before")
    @classmethod
    def _expand_shorthand(cls, raw: Any) -> Any:
        if isinstance(raw, dict) and isinstance(raw.get("dimensions"), dict):
            raw = {**raw, "dimensions": {k: _shorthand(v) for k, v in raw["dimensions"].items()}}
        return raw


class ParameterSpace:
    """A validated space: the one object optimisers use to sample, enumerate and convert."""

    def __init__(self, dimensions: dict[str, _Dimension], constraints: list[LinearConstraint] = ()):
        self.dimensions = dict(dimensions)
        self.constraints = list(constraints)
        self.names = list(self.dimensions)
        self.free = [n for n, d in self.dimensions.items() if not isinstance(d, (Fixed, Structured))]
        self.is_discrete = all(d.is_discrete for d in self.dimensions.values())
        #: every dimension a number or a choice: what sampling and the unit cube need
        self.is_vector = not any(isinstance(d, Structured) for d in self.dimensions.values())

    @classmethod
    def from_spec(cls, spec: SpaceSpec) -> ParameterSpace:
        """Build from a recipe section; raises ValueError(index, message) for a bad constraint."""
        numeric = [n for n, d in spec.dimensions.items() if d.is_numeric]
        constraints = []
        for index, text in enumerate(spec.constraints):
            try:
                constraints.append(parse_constraint(text, numeric, [n for n in spec.dimensions if n not in numeric]))
            except ValueError as exc:
                raise ConstraintError(index, str(exc)) from None
        return cls(spec.dimensions, constraints)

    def unit(self, name: str) -> str:
        return self.dimensions[name].unit

    def units(self) -> dict[str, str]:
        return {name: dim.unit for name, dim in self.dimensions.items()}

    def label(self, name: str) -> str:
        unit = self.unit(name)
        return f"{name} ({unit})" if unit else name

    # -- membership ------------------------------------------------------------------------
    def violation(self, params: dict[str, Any]) -> str | None:
        """Why `params` is not a point of this space, or None when it is."""
        if set(params) != set(self.names):
            missing = sorted(set(self.names) - set(params))
            extra = sorted(set(params) - set(self.names))
            return f"parameters must be exactly {self.names}; missing {missing}, unexpected {extra}"
        for name, dim in self.dimensions.items():
            if not dim.contains(params[name]):
                return f"{name}={params[name]!r} is not a value of that dimension"
        for constraint in self.constraints:
            if not constraint.satisfied({n: [params[n]] for n in constraint.coefficients})[0]:
                return f"{params} violates constraint {constraint.text!r}"
        return None

    # -- grids -----------------------------------------------------------------------------
    @cached_property
    def _levels(self) -> list[list[Value]]:
        if not self.is_discrete:
            raise TypeError("the space has continuous dimensions and no finite grid")
        return [self.dimensions[n].values() for n in self.names]

    @cached_property
    def _shape(self) -> tuple[int, ...]:
        return tuple(len(level) for level in self._levels)

    def grid_total(self) -> int:
        """Points of the full Cartesian grid, before constraints (counted, never listed)."""
        return math.prod(self._shape)

    def enumeration_problem(self) -> str | None:
        """Why the feasible grid points cannot be listed (too many of them), or None."""
        if self.grid_total() > MAX_ENUMERATION:
            return (f"the grid has {self.grid_total():,} points, more than the {MAX_ENUMERATION:,} that can be "
                    "listed; use coarser steps or fewer dimensions, or an optimiser that samples")
        return None

    @cached_property
    def _feasible(self) -> np.ndarray:
        """Flat indices (into the full Cartesian grid) of the points meeting all constraints."""
        problem = self.enumeration_problem()
        if problem:
            raise ValueError(problem)
        total = self.grid_total()
        if not self.constraints:
            return np.arange(total, dtype=np.int64)
        numeric = [np.asarray(level, dtype=float) if self.dimensions[n].is_numeric else None
                   for n, level in zip(self.names, self._levels)]
        kept = []
        for start in range(0, total, _CHUNK):
            flat = np.arange(start, min(total, start + _CHUNK), dtype=np.int64)
            index = np.unravel_index(flat, self._shape)
            columns = {n: numeric[i][index[i]] for i, n in enumerate(self.names) if numeric[i] is not None}
            mask = np.ones(len(flat), dtype=bool)
            for constraint in self.constraints:
                mask &= constraint.satisfied(columns)
            kept.append(flat[mask])
        return np.concatenate(kept)

    def flat_indices(self) -> np.ndarray:
        """C-order indices of the feasible points into the full Cartesian grid of the levels."""
        return self._feasible

    def grid_size(self) -> int:
        """Number of feasible points of a discrete space (without constraints: counted, not listed)."""
        return self.grid_total() if not self.constraints else int(self._feasible.size)

    def grid_indices(self) -> np.ndarray:
        """(n_points, n_dims) level indices of every feasible point, in a fixed order."""
        return np.stack(np.unravel_index(self._feasible, self._shape), axis=1)

    def grid(self) -> np.ndarray:
        """(n_points, n_dims) float values of every feasible point of a numeric grid."""
        index = self.grid_indices()
        levels = [np.asarray(level, dtype=float) for level in self._levels]
        return np.stack([levels[i][index[:, i]] for i in range(len(self.names))], axis=1)

    def levels(self) -> list[np.ndarray]:
        """Values of each dimension as floats, in dimension order (numeric grids only)."""
        return [np.asarray(level, dtype=float) for level in self._levels]

    def row(self, params: dict[str, Any]) -> int | None:
        """Index of `params` among the feasible grid points, or None if it is not one."""
        try:
            index = [self.dimensions[n].values().index(params[n]) for n in self.names]
        except (KeyError, ValueError):
            return None
        flat = _ravel(index, self._shape)
        if not self.constraints:
            return flat
        position = int(np.searchsorted(self._feasible, flat))
        return position if position < self._feasible.size and self._feasible[position] == flat else None

    def point(self, row: int) -> dict[str, Value]:
        """Parameters of feasible grid point number `row`."""
        flat = row if not self.constraints else int(self._feasible[row])
        index = _unravel(flat, self._shape)
        return {n: self._levels[i][index[i]] for i, n in enumerate(self.names)}

    # -- sampling --------------------------------------------------------------------------
    def sample(self, rng: np.random.Generator, max_tries: int = 10_000) -> dict[str, Value]:
        """One point drawn uniformly from the feasible set."""
        if not self.is_vector:
            raise TypeError("a space with structured dimensions cannot be sampled")
        if self.is_discrete and self.enumeration_problem() is None:
            return self.point(int(rng.integers(self.grid_size())))
        for _ in range(max_tries):  # a large grid or a continuous space: uniform draws, rejected if infeasible
            params = self.decode(rng.random(len(self.free)))
            if self.violation(params) is None:
                return params
        raise ValueError(f"no feasible point in {max_tries} draws; the constraints leave almost no room")

    # -- unit cube -------------------------------------------------------------------------
    def encode(self, params: dict[str, Any]) -> np.ndarray:
        """Free dimensions of `params` as a vector in [0, 1]."""
        out = np.empty(len(self.free))
        for i, name in enumerate(self.free):
            dim, value = self.dimensions[name], params[name]
            if isinstance(dim, Continuous):
                out[i] = (value - dim.low) / (dim.high - dim.low)
            else:
                values = dim.values()
                out[i] = (values.index(value) + 0.5) / len(values)
        return out

    def decode(self, u: np.ndarray) -> dict[str, Value]:
        """Parameters for a unit-cube vector; clips into the cube (onto a face within ON_FACE of
        it) and snaps to the grid."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        params: dict[str, Value] = {}
        free = iter(u)
        for name, dim in self.dimensions.items():
            if isinstance(dim, Fixed):
                params[name] = dim.value
            elif isinstance(dim, Continuous):
                params[name] = from_unit(next(free), dim.low, dim.high)
            else:
                values = dim.values()
                params[name] = values[min(int(next(free) * len(values)), len(values) - 1)]
        return params


def _ravel(index: list[int], shape: tuple[int, ...]) -> int:
    """C-order flat index in Python integers: numpy's overflows int64 on grids of many dimensions."""
    flat = 0
    for i, size in zip(index, shape):
        flat = flat * size + i
    return flat


def _unravel(flat: int, shape: tuple[int, ...]) -> list[int]:
    index = []
    for size in reversed(shape):
        flat, i = divmod(flat, size)
        index.append(i)
    return index[::-1]


class ConstraintError(ValueError):
    def __init__(self, index: int, message: str):
        super().__init__(message)
        self.index = index
        self.message = message

