"""Parameters as text, wherever they are shown (the console's trial and end lines, the
report's tables, the live view's trial table): numbers with their units, and a structured
value (a policy's weights, an evolved network) as a short summary of what it holds, such as
`policy=(35 weights within ±0.041, sd 0.0098)`. The log keeps every value whole."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np


def format_params(params: Mapping[str, Any], units: Mapping[str, str] | None = None, separator: str = ", ") -> str:
    """`name=value unit` for each parameter, joined by `separator`."""
    return separator.join(format_param(name, value, (units or {}).get(name, "")) for name, value in params.items())


def format_param(name: str, value: Any, unit: str = "") -> str:
    return f"{name}={format_value(value)}{' ' + unit if unit else ''}"


def format_value(value: Any) -> str:
    if isinstance(value, (dict, list)):
        return f"({summary(value)})"
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def summary(value: dict | list) -> str:
    """What a structured value holds: a list of numbers (or a table of them) by its size and
    spread; a mapping by its members that are collections (a policy's "35 weights", a
    network's "12 connections"), its settings left out."""
    if isinstance(value, list):
        return _collection(value, "values")
    parts = [_collection(member, key) for key, member in value.items() if _is_collection(member)]
    return "; ".join(parts) or f"{len(value)} fields"


def _is_collection(member: Any) -> bool:
    """A list, or a mapping of lists and mappings (a network's nodes), not one of settings."""
    return isinstance(member, list) or (isinstance(member, dict) and bool(member)
                                        and all(isinstance(v, (dict, list)) for v in member.values()))


def _collection(member: list | dict, noun: str) -> str:
    numbers = _numbers(member)
    if numbers is None:
        return f"{len(member)} {noun}"
    size = " x ".join(map(str, numbers.shape))
    largest = float(np.max(np.abs(numbers)))
    if largest == 0:
        return f"{size} {noun}, all 0"
    return f"{size} {noun} within ±{largest:.2g}, sd {float(np.std(numbers)):.2g}"


def _numbers(member: Any) -> np.ndarray | None:
    """A non-empty list of numbers, or of equal lists of them, as an array; None otherwise."""
    if not isinstance(member, list) or not member:
        return None
    try:
        numbers = np.asarray(member, dtype=float)
    except (TypeError, ValueError):
        return None
    return numbers if np.isfinite(numbers).all() else None
