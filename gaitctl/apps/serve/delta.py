"""What changed between two answers about one run, so that a page holding the first is sent
only that (for a growing run: its new trials and curve points and the facts that moved) and,
applying it (`patch` in static/app.js), holds exactly the second.

Hand-written: JSON Patch (RFC 6902, python's `jsonpatch`) diffs a list item by item, so a
trial that finished out of order (parallel trials) shifts every later row into an operation
of its own; here a list is one splice from its first item that differs."""

from __future__ import annotations

import math
from typing import Any


def changes(old: dict[str, Any], new: dict[str, Any]) -> dict[str, Any]:
    """{"set": {key: value}, "drop": [key], "splice": {key: [start, items]}, "within": {key: changes}},
    each part only when not empty: a list in both is cut at `start` (its first item that
    differs) and `items` appended; a dict in both is diffed inside; any other value that
    differs is set whole."""
    out: dict[str, Any] = {}
    for key, value in new.items():
        before = old.get(key)
        if key in old and isinstance(before, list) and isinstance(value, list):
            start = _common_prefix(before, value)
            if start < len(before) or start < len(value):
                out.setdefault("splice", {})[key] = [start, value[start:]]
        elif key in old and isinstance(before, dict) and isinstance(value, dict):
            if inner := changes(before, value):
                out.setdefault("within", {})[key] = inner
        elif key not in old or not same(before, value):
            out.setdefault("set", {})[key] = value
    if dropped := [key for key in old if key not in new]:
        out["drop"] = dropped
    return out


def _common_prefix(old: list[Any], new: list[Any]) -> int:
    for i, (a, b) in enumerate(zip(old, new)):
        if not same(a, b):
            return i
    return min(len(old), len(new))


def same(a: Any, b: Any) -> bool:
    """Equal as the page receives them: True is not 1 (Python says it is), 1 is 1.0, and two
    non-finite numbers are both null in the JSON served (Python says nan != nan)."""
    if type(a) is not type(b):
        return _number(a) and _number(b) and a == b
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(map(same, a, b))
    return a == b or (isinstance(a, float) and not math.isfinite(a) and not math.isfinite(b))


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)
