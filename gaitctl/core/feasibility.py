"""Whether the constraints of a space leave anything to search, decided by a mixed-integer
linear program rather than by sampling.

A grid small enough to list is filtered point by point (space.py). Everything else (continuous
dimensions, or grids too large to list) is written as one program for scipy's HiGHS: a
continuous dimension is a variable on [0, 1] scaled to its range, a stepped one an integer
number of steps, a piecewise one a chosen segment plus its steps, numeric choices one binary per
choice. The program maximises a margin t by which every constraint holds in the continuous
dimensions (scaled by the norm of their coefficients): no solution means no point satisfies the
constraints; t = 0 means only a boundary does, which sampling cannot hit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog

from .space import Choices, Continuous, Fixed, ParameterSpace, Piecewise, Stepped

_TOLERANCE = 1e-9  # as LinearConstraint.satisfied
_TIME_LIMIT = 20.0


@dataclass
class _Program:
    """Variables w (bounds, integrality) and rows sum(a * w) <= b (`upper`) or = b (`equal`)."""

    bounds: list[tuple[float, float]] = field(default_factory=list)
    integer: list[int] = field(default_factory=list)
    upper: list[tuple[dict[int, float], float]] = field(default_factory=list)
    equal: list[tuple[dict[int, float], float]] = field(default_factory=list)

    def variable(self, low: float, high: float, integer: bool = False) -> int:
        self.bounds.append((low, high))
        self.integer.append(int(integer))
        return len(self.bounds) - 1

    def one_of(self, count: int) -> list[int]:
        """`count` binaries of which exactly one is 1."""
        chosen = [self.variable(0, 1, integer=True) for _ in range(count)]
        self.equal.append(({b: 1.0 for b in chosen}, 1.0))
        return chosen


def _dimension(program: _Program, dim) -> tuple[float, dict[int, float], float]:
    """(offset, {variable: coefficient}, width of a continuous dimension) of one numeric dimension."""
    if isinstance(dim, Fixed):
        return float(dim.value), {}, 0.0
    if isinstance(dim, Continuous):
        width = dim.high - dim.low
        return dim.low, {program.variable(0.0, 1.0): width}, width
    if isinstance(dim, Stepped):
        return dim.low, {program.variable(0, len(dim.values()) - 1, integer=True): dim.step}, 0.0
    if isinstance(dim, Piecewise):  # segment s chosen (y_s = 1), k_s of its steps taken (0 unless chosen)
        terms: dict[int, float] = {}
        for y, segment in zip(program.one_of(len(dim.segments)), dim.segments):
            steps = round((segment.high - segment.low) / segment.step)
            k = program.variable(0, steps, integer=True)
            program.upper.append(({k: 1.0, y: -float(steps)}, 0.0))
            terms.update({y: segment.low, k: segment.step})
        return 0.0, terms, 0.0
    if isinstance(dim, Choices):
        return 0.0, dict(zip(program.one_of(len(dim.choices)), map(float, dim.choices))), 0.0
    raise TypeError(f"{type(dim).__name__} cannot appear in a constraint")


def room_problem(space: ParameterSpace) -> str | None:
    """Why no point of `space` can be searched (nothing, or only a boundary, meets the
    constraints), or None when there is room (or the solver could not decide in time)."""
    if not space.constraints:
        return None
    if space.is_discrete and space.enumeration_problem() is None:
        return "no parameter set satisfies the constraints" if space.grid_size() == 0 else None
    program = _Program()
    used = {n for c in space.constraints for n in c.coefficients}
    parts = {n: _dimension(program, space.dimensions[n]) for n in space.names if n in used}
    margin = program.variable(0.0, 1.0)
    has_width = False
    for constraint in space.constraints:
        sign = 1.0 if constraint.op in ("<=", "<") else -1.0
        row: dict[int, float] = {}
        bound = sign * constraint.bound + (-_TOLERANCE if constraint.op in ("<", ">") else _TOLERANCE)
        widths = []
        for name, a in constraint.coefficients.items():
            offset, terms, width = parts[name]
            bound -= sign * a * offset
            for w, coefficient in terms.items():
                row[w] = row.get(w, 0.0) + sign * a * coefficient
            widths.append(a * width)
        row[margin] = float(np.linalg.norm(widths))
        has_width |= row[margin] > 0
        program.upper.append((row, bound))
    if not has_width:
        program.bounds[margin] = (0.0, 0.0)
    result = linprog(-np.eye(len(program.bounds))[margin], A_ub=_matrix(program.upper, program),
                     b_ub=[b for _, b in program.upper], A_eq=_matrix(program.equal, program),
                     b_eq=[b for _, b in program.equal] or None, bounds=program.bounds,
                     integrality=program.integer, method="highs", options={"time_limit": _TIME_LIMIT})
    if result.status == 2:
        return "no parameter set satisfies the constraints"
    if result.status == 0 and has_width and result.x[margin] <= _TOLERANCE:
        return ("the constraints leave only a boundary of the continuous dimensions (no volume), "
                "where sampling never lands; loosen them or make a dimension fixed")
    return None


def _matrix(rows: list[tuple[dict[int, float], float]], program: _Program) -> np.ndarray | None:
    if not rows:
        return None
    matrix = np.zeros((len(rows), len(program.bounds)))
    for i, (row, _) in enumerate(rows):
        for j, value in row.items():
            matrix[i, j] = value
    return matrix
