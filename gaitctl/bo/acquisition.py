"""Where to measure next: the GP inputs of a space and the search for the best acquisition value.

`Encoding` maps parameters to the unit cube the GP sees: a numeric dimension (continuous,
stepped, piecewise, numeric choices) by its value, so that the kernel measures real distances;
a dimension of other choices one-hot; fixed dimensions not at all. Linear constraints become
linear constraints on those coordinates.

`maximise` finds the point of the space with the highest acquisition value: on a discrete space
it ranks every feasible point (exact); otherwise it starts a gradient search (L-BFGS-B within
the cube, SLSQP when there are constraints, which it keeps as linear constraints) from the best
of many quasi-random and local candidates, then snaps discrete coordinates to their values.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from scipy.optimize import LinearConstraint, minimize
from scipy.stats import qmc

from gaitctl.core.space import Continuous, Fixed, ParameterSpace, from_unit

#: at most this many feasible points are ranked exhaustively; larger grids use the gradient search
MAX_EXACT = 4_000_000
_CHUNK = 262_144


@dataclass(frozen=True)
class _Numeric:
    name: str
    column: int
    low: float
    high: float
    values: np.ndarray | None  # the grid, or None for a continuous dimension


@dataclass(frozen=True)
class _Categorical:
    name: str
    column: int
    choices: list


class Encoding:
    """Parameters <-> GP inputs in [0, 1]^width."""

    def __init__(self, space: ParameterSpace):
        self.space = space
        self.numeric: list[_Numeric] = []
        self.categorical: list[_Categorical] = []
        column = 0
        for name, dim in space.dimensions.items():
            if isinstance(dim, Fixed):
                continue
            if isinstance(dim, Continuous):
                self.numeric.append(_Numeric(name, column, dim.low, dim.high, None))
                column += 1
            elif dim.is_numeric:
                values = np.array(sorted(dim.values()), dtype=float)
                if values[-1] > values[0]:
                    self.numeric.append(_Numeric(name, column, values[0], values[-1], values))
                    column += 1
            else:
                self.categorical.append(_Categorical(name, column, list(dim.values())))
                column += len(dim.values())
        self.width = column
        self.numeric_columns = np.array([n.column for n in self.numeric], dtype=int)

    def encode(self, params: dict[str, Any]) -> np.ndarray:
        u = np.zeros(self.width)
        for n in self.numeric:
            u[n.column] = (float(params[n.name]) - n.low) / (n.high - n.low)
        for c in self.categorical:
            u[c.column + c.choices.index(params[c.name])] = 1.0
        return u

    def decode(self, u: np.ndarray) -> dict[str, Any]:
        """The point of the space nearest `u`: numbers clipped (onto a bound within ON_FACE of
        it) and snapped to their grid, the largest one-hot coordinate's choice."""
        params: dict[str, Any] = {n: d.value for n, d in self.space.dimensions.items() if isinstance(d, Fixed)}
        for name, dim in self.space.dimensions.items():
            if name not in params and not isinstance(dim, Continuous) and dim.is_numeric and len(dim.values()) == 1:
                params[name] = dim.values()[0]
        for n in self.numeric:
            value = from_unit(float(u[n.column]), n.low, n.high)
            if n.values is None:
                params[n.name] = value
            else:
                params[n.name] = _as_value(self.space.dimensions[n.name].values(), n.values, value)
        for c in self.categorical:
            params[c.name] = c.choices[int(np.argmax(u[c.column:c.column + len(c.choices)]))]
        return {name: params[name] for name in self.space.names}

    def encode_grid(self, rows: slice) -> np.ndarray:
        """Encoded feasible grid points `rows` of a discrete space."""
        index = self.space.grid_indices()[rows]
        out = np.zeros((len(index), self.width))
        for name_index, name in enumerate(self.space.names):
            dim = self.space.dimensions[name]
            for n in self.numeric:
                if n.name == name:
                    levels = np.asarray(dim.values(), dtype=float)
                    out[:, n.column] = (levels[index[:, name_index]] - n.low) / (n.high - n.low)
            for c in self.categorical:
                if c.name == name:
                    out[np.arange(len(index)), c.column + index[:, name_index]] = 1.0
        return out

    def linear_constraints(self) -> LinearConstraint | None:
        """The space's constraints on the encoded coordinates (numeric columns only)."""
        if not self.space.constraints:
            return None
        fixed = {n: float(d.value) for n, d in self.space.dimensions.items() if isinstance(d, Fixed)}
        fixed.update(self._single_valued())
        by_name = {n.name: n for n in self.numeric}
        rows, lower, upper = [], [], []
        for constraint in self.space.constraints:
            row = np.zeros(self.width)
            rhs = constraint.bound
            for name, coefficient in constraint.coefficients.items():
                if name in by_name:
                    n = by_name[name]
                    row[n.column] = coefficient * (n.high - n.low)
                    rhs -= coefficient * n.low
                else:
                    rhs -= coefficient * fixed[name]
            margin = 1e-9 * max(1.0, abs(rhs)) if constraint.op in ("<", ">") else 0.0
            rows.append(row)
            if constraint.op in ("<=", "<"):
                lower.append(-np.inf), upper.append(rhs - margin)
            else:
                lower.append(rhs + margin), upper.append(np.inf)
        return LinearConstraint(np.array(rows), np.array(lower), np.array(upper))

    def nearest_feasible(self, u: np.ndarray, rng: np.random.Generator) -> dict[str, Any]:
        """The point of the space nearest `u` that meets the constraints: `u` moved to the
        nearest point of the constrained cube (SLSQP on the squared distance), then decoded; if
        snapping a discrete coordinate left the constraints, a uniform feasible draw from `rng`."""
        params = self.decode(self._into_constraints(np.asarray(u, dtype=float)))
        return params if self.space.violation(params) is None else self.space.sample(rng)

    def _into_constraints(self, u: np.ndarray) -> np.ndarray:
        constraint = self.linear_constraints()
        if constraint is None:
            return u
        columns = self.numeric_columns
        lhs = constraint.A @ u
        if np.all((lhs >= constraint.lb - 1e-12) & (lhs <= constraint.ub + 1e-12)):
            return u
        a = constraint.A[:, columns]
        offset = lhs - a @ u[columns]
        target = u[columns]
        result = minimize(lambda v: (float(((v - target) ** 2).sum()), 2 * (v - target)), target, jac=True,
                          method="SLSQP", bounds=[(0.0, 1.0)] * columns.size,
                          constraints=[LinearConstraint(a, constraint.lb - offset, constraint.ub - offset)])
        out = u.copy()
        out[columns] = np.clip(result.x, 0.0, 1.0)
        return out

    def _single_valued(self) -> dict[str, float]:
        return {n: float(d.values()[0]) for n, d in self.space.dimensions.items()
                if not isinstance(d, (Fixed, Continuous)) and d.is_numeric and len(d.values()) == 1}


def _as_value(values: list, as_float: np.ndarray, x: float):
    i = int(np.searchsorted(as_float, x))
    if i == len(as_float) or (i > 0 and x - as_float[i - 1] <= as_float[i] - x):
        i -= 1
    target = as_float[i]
    return next(v for v in values if float(v) == target)


# -- the search ----------------------------------------------------------------------------
def ranked_exactly(space: ParameterSpace) -> bool:
    """Whether every feasible point of `space` is scored (a grid small enough to list)."""
    return space.is_discrete and space.enumeration_problem() is None and space.grid_size() <= MAX_EXACT


Acquisition = Callable[[np.ndarray], np.ndarray]
WithGradient = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def maximise(encoding: Encoding, value: Acquisition, value_and_gradient: WithGradient, rng: np.random.Generator,
             observed: np.ndarray, excluded: set, raw: int = 1024, starts: int = 6) -> dict[str, Any]:
    """Parameters of the highest acquisition value in the space; never a point of `excluded`
    (tuples of parameter values in dimension order)."""
    space = encoding.space
    if ranked_exactly(space):
        return _best_grid_point(encoding, value, excluded)
    candidates = _raw_candidates(encoding, rng, observed, raw)
    scores = value(candidates)
    constraint = encoding.linear_constraints()
    feasible = _within(constraint, candidates)
    order = np.lexsort((-scores, ~feasible))  # feasible first, then by value
    optimised = _gradient_search(encoding, value_and_gradient, candidates[order[:starts]], constraint)
    pool = np.vstack([optimised, candidates[order]])
    pool_scores = value(pool)
    for i in np.argsort(-pool_scores, kind="stable"):
        params = encoding.decode(pool[i])
        if space.violation(params) is None and tuple(params.values()) not in excluded:
            return params
    return space.sample(rng)  # every candidate excluded or infeasible: any feasible point


def _best_grid_point(encoding: Encoding, value: Acquisition, excluded: set) -> dict[str, Any]:
    space = encoding.space
    best_row, best_score = -1, -np.inf
    skip = {space.row(dict(zip(space.names, key))) for key in excluded}
    for start in range(0, space.grid_size(), _CHUNK):
        rows = slice(start, min(space.grid_size(), start + _CHUNK))
        scores = value(encoding.encode_grid(rows), rows)
        for row in skip:
            if row is not None and start <= row < rows.stop:
                scores[row - start] = -np.inf
        i = int(np.argmax(scores))
        if scores[i] > best_score:
            best_row, best_score = start + i, float(scores[i])
    return space.point(best_row if best_row >= 0 else 0)


def _raw_candidates(encoding: Encoding, rng: np.random.Generator, observed: np.ndarray, raw: int) -> np.ndarray:
    """Scrambled Sobol points of the cube, one-hot blocks made one-hot, and Gaussian steps
    around the observed points."""
    sobol = qmc.Sobol(encoding.width, scramble=True, seed=rng).random_base2(int(np.ceil(np.log2(raw))))
    local = []
    if len(observed):
        centres = observed[rng.integers(len(observed), size=raw // 4)]
        steps = rng.normal(0.0, 1.0, centres.shape) * rng.choice([0.01, 0.05, 0.2], size=(len(centres), 1))
        mask = np.zeros(encoding.width, dtype=bool)
        mask[encoding.numeric_columns] = True
        local.append(np.clip(centres + steps * mask, 0.0, 1.0))
    candidates = np.vstack([sobol, *local])
    for c in encoding.categorical:
        block = slice(c.column, c.column + len(c.choices))
        chosen = np.argmax(candidates[:, block], axis=1)
        candidates[:, block] = 0.0
        candidates[np.arange(len(candidates)), c.column + chosen] = 1.0
    return candidates


def _within(constraint: LinearConstraint | None, points: np.ndarray) -> np.ndarray:
    if constraint is None:
        return np.ones(len(points), dtype=bool)
    lhs = points @ constraint.A.T
    return np.all((lhs >= constraint.lb - 1e-9) & (lhs <= constraint.ub + 1e-9), axis=1)


def _gradient_search(encoding: Encoding, value_and_gradient: WithGradient, starts: np.ndarray,
                     constraint: LinearConstraint | None) -> np.ndarray:
    """Climb from every start at once: the starts are independent, so minimising the sum of their
    negative values with one joint L-BFGS-B climbs each (as BoTorch's gen_candidates_scipy)."""
    columns = encoding.numeric_columns
    if columns.size == 0 or len(starts) == 0:
        return starts
    k, d = len(starts), columns.size

    def objective(flat: np.ndarray) -> tuple[float, np.ndarray]:
        points = starts.copy()
        points[:, columns] = flat.reshape(k, d)
        values, gradients = value_and_gradient(points)
        return -float(values.sum()), -gradients[:, columns].ravel()

    x0 = starts[:, columns].ravel()
    bounds = [(0.0, 1.0)] * (k * d)
    if constraint is None:
        result = minimize(objective, x0, jac=True, method="L-BFGS-B", bounds=bounds, options={"maxiter": 200})
        best = result.x
    else:
        best = np.empty_like(x0)
        a = constraint.A[:, columns]
        for i in range(k):  # SLSQP per start: its cost grows with the cube of the variables
            part = slice(i * d, (i + 1) * d)

            def single(x, i=i):
                points = starts[i:i + 1].copy()
                points[0, columns] = x
                values, gradients = value_and_gradient(points)
                return -float(values[0]), -gradients[0, columns]

            offset = constraint.A @ starts[i] - a @ starts[i, columns]  # the one-hot part, held
            result = minimize(single, x0[part], jac=True, method="SLSQP", bounds=bounds[:d],
                              constraints=[LinearConstraint(a, constraint.lb - offset, constraint.ub - offset)],
                              options={"maxiter": 200})
            best[part] = result.x
    out = starts.copy()
    out[:, columns] = np.clip(best.reshape(k, d), 0.0, 1.0)
    return out
