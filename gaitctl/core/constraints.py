"""Linear constraints between parameters, written as strings such as "alpha2 - alpha1 >= 3".

Parsed with Python's own `ast` parser and reduced to coefficients here; nothing is ever
evaluated, and only numbers, dimension names, + - * / and one comparison are accepted.
"""

from __future__ import annotations

import ast
import difflib
import math
import operator
from dataclasses import dataclass

import numpy as np

MAX_LENGTH = 500
_TOLERANCE = 1e-9
_OPS = {ast.GtE: ">=", ast.Gt: ">", ast.LtE: "<=", ast.Lt: "<"}


class ConstraintSyntaxError(ValueError):
    """The text is not a linear constraint over known dimensions."""


@dataclass(frozen=True)
class LinearConstraint:
    """sum(coefficients[name] * value[name]) <op> bound."""

    text: str
    coefficients: dict[str, float]
    op: str
    bound: float

    def satisfied(self, columns: dict[str, np.ndarray]) -> np.ndarray:
        """Vectorised check over columns of values (one array per dimension name)."""
        total = sum(c * np.asarray(columns[n], dtype=float) for n, c in self.coefficients.items())
        slack = total - self.bound
        if self.op == ">=":
            return slack >= -_TOLERANCE
        if self.op == ">":
            return slack > _TOLERANCE
        if self.op == "<=":
            return slack <= _TOLERANCE
        return slack < -_TOLERANCE


def parse_constraint(text: str, names: list[str], non_numeric: list[str] = ()) -> LinearConstraint:
    """Parse `text` into a LinearConstraint over the numeric dimensions `names`; `non_numeric`
    names the space's other dimensions, which a constraint cannot use."""
    if len(text) > MAX_LENGTH:
        raise ConstraintSyntaxError(f"constraint is longer than {MAX_LENGTH} characters")
    try:
        tree = ast.parse(text.strip(), mode="eval").body
    except SyntaxError:
        raise ConstraintSyntaxError(f"cannot parse {text!r}; write e.g. \"alpha2 - alpha1 >= 3\"") from None
    if not isinstance(tree, ast.Compare) or len(tree.ops) != 1 or type(tree.ops[0]) not in _OPS:
        raise ConstraintSyntaxError(f"{text!r} must be one comparison with >=, >, <= or <")
    left = _linear(tree.left, names, non_numeric)
    right = _linear(tree.comparators[0], names, non_numeric)
    coefficients = {n: left[0].get(n, 0.0) - right[0].get(n, 0.0) for n in names}
    coefficients = {n: c for n, c in coefficients.items() if c != 0.0}
    bound = right[1] - left[1]
    if not all(math.isfinite(v) for v in (*coefficients.values(), bound)):
        raise ConstraintSyntaxError(f"{text!r} overflows: its coefficients and bound must be finite numbers")
    if not coefficients:
        raise ConstraintSyntaxError(f"{text!r} does not involve any dimension")
    return LinearConstraint(text, coefficients, _OPS[type(tree.ops[0])], bound)


_Linear = tuple[dict[str, float], float]


def _linear(node: ast.AST, names: list[str], non_numeric: list[str]) -> _Linear:
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        value = float(node.value) if isinstance(node.value, float) or abs(node.value) < 1e300 else math.inf
        if not math.isfinite(value):
            raise ConstraintSyntaxError("a number in the constraint is too large for a float (it must be finite)")
        return {}, value
    if isinstance(node, ast.Name):
        if node.id in non_numeric:
            raise ConstraintSyntaxError(f"dimension {node.id!r} is not numeric (its values are not all numbers); "
                                        "a constraint can use only numeric dimensions")
        if node.id not in names:
            close = difflib.get_close_matches(node.id, names, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else f"; known: {', '.join(names)}"
            raise ConstraintSyntaxError(f"unknown dimension {node.id!r}{hint}")
        return {node.id: 1.0}, 0.0
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.UAdd, ast.USub)):
        sign = -1.0 if isinstance(node.op, ast.USub) else 1.0
        return _scale(_linear(node.operand, names, non_numeric), sign)
    if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Add, ast.Sub)):
        a, b = _linear(node.left, names, non_numeric), _linear(node.right, names, non_numeric)
        combine = operator.add if isinstance(node.op, ast.Add) else operator.sub
        keys = a[0].keys() | b[0].keys()
        return {k: combine(a[0].get(k, 0.0), b[0].get(k, 0.0)) for k in keys}, combine(a[1], b[1])
    if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Mult, ast.Div)):
        a, b = _linear(node.left, names, non_numeric), _linear(node.right, names, non_numeric)
        if isinstance(node.op, ast.Div):
            if b[0] or b[1] == 0.0:
                raise ConstraintSyntaxError(f"{ast.unparse(node)!r}: divide only by a non-zero number")
            return _scale(a, 1.0 / b[1])
        if a[0] and b[0]:
            raise ConstraintSyntaxError(f"{ast.unparse(node)!r} is not linear")
        return _scale(b, a[1]) if not a[0] else _scale(a, b[1])
    raise ConstraintSyntaxError(f"{ast.unparse(node)!r} is not allowed; use numbers, names, + - * /")


def _scale(term: _Linear, factor: float) -> _Linear:
    return {k: v * factor for k, v in term[0].items()}, term[1] * factor
