"""Pydantic validation errors turned into located problems (file, line, column, field)."""

from __future__ import annotations

import difflib
import typing
from typing import Annotated, Any

from pydantic import BaseModel, ValidationError

from .errors import Problem
from .yamlsource import Document


def validation_problems(doc: Document, exc: ValidationError, model: type[BaseModel], prefix: tuple = ()) -> list[Problem]:
    problems = []
    for error in exc.errors():
        loc = prefix + tuple(error["loc"])
        kind = error["type"]
        if kind == "extra_forbidden":
            field = loc[-1]
            allowed = _fields_at(model, tuple(error["loc"])[:-1])
            close = difflib.get_close_matches(str(field), allowed, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else (f"; allowed: {', '.join(allowed)}" if allowed else "")
            problems.append(doc.problem(loc, f"unknown field {field!r}{hint}", key=True))
        elif kind == "union_tag_invalid" and error.get("ctx", {}).get("discriminator", "").startswith("'"):
            ctx = error["ctx"]
            field = ctx["discriminator"].strip("'")
            problems.append(doc.problem(loc + (field,), f"unknown {field} {ctx['tag']!r}; expected one of "
                                                        f"{ctx['expected_tags']}"))
        elif kind == "missing":
            problems.append(doc.problem(loc, f"missing required field {loc[-1]!r}"))
        else:
            message = error["msg"].removeprefix("Value error, ")
            if "input" in error and "got" not in message and kind != "union_tag_invalid":
                message += f"; found {_short(error['input'])}"
            problems.append(doc.problem(loc, message))
    return problems


def _fields_at(model: Any, loc: tuple) -> list[str]:
    """Field names of the model reached by walking `loc` (dict keys and list indices skipped)."""
    current: Any = model
    for part in loc:
        current = _unwrap(current)
        if isinstance(current, type) and issubclass(current, BaseModel):
            if part in current.model_fields:
                current = current.model_fields[part].annotation
            continue
        args = typing.get_args(current)
        current = args[-1] if args else None
    current = _unwrap(current)
    if isinstance(current, type) and issubclass(current, BaseModel):
        return list(current.model_fields)
    return []


def _unwrap(annotation: Any) -> Any:
    while typing.get_origin(annotation) in (Annotated, typing.Union):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        annotation = args[0]
    return annotation


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


