"""Pydantic validation errors turned into located problems (file, line, column, field)."""

from __future__ import annotations

import difflib
import math
import os
import typing
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, Tag, ValidationError

from .errors import InputError, Problem
from .yamlsource import Document


class Checks:
    """Every problem found while checking one document. Anything raised while checking a part
    is a problem of that part: an input must never be an "internal error"."""

    def __init__(self, doc: Document):
        self.doc = doc
        self.problems: list[Problem] = []
        self._cause: BaseException | None = None

    @contextmanager
    def part(self, *loc: Any):
        try:
            yield
        except InputError as exc:
            self.problems.extend(exc.problems)
        except Exception as exc:  # noqa: BLE001 - see the class docstring; --debug shows the cause
            self._cause = self._cause or exc
            self.problems.append(self.doc.problem(loc, f"cannot be checked ({type(exc).__name__}: {exc})"))

    def raise_any(self) -> None:
        """InputError with every problem, each once, in file order."""
        if self.problems:
            unique = {str(p): p for p in self.problems}
            raise InputError(sorted(unique.values(), key=lambda p: (p.line or 0, p.column or 0))) from self._cause


def validation_problems(doc: Document, exc: ValidationError, model: type[BaseModel], prefix: tuple = ()) -> list[Problem]:
    problems = []
    for error in exc.errors():
        loc = prefix + tuple(error["loc"])
        kind = error["type"]
        if kind == "extra_forbidden":
            field = loc[-1]
            allowed = _fields_at(model, tuple(error["loc"])[:-1])
            close = difflib.get_close_matches(str(field), [a for a in allowed if a != field], n=1)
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
            if kind == "string_type" and isinstance(error.get("input"), (int, float, bool)):
                message += " (YAML reads it as a number or true/false: quote it to give text)"
            problems.append(doc.problem(loc, message))
    return problems


def _fields_at(model: Any, loc: tuple) -> list[str]:
    """Field names of the model reached by walking `loc` (dict keys and list indices skipped)."""
    current: Any = model
    for part in loc:
        tagged = _tagged(current, part)
        if tagged is not None:  # the member of a tagged union that the location names
            current = tagged
            continue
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


def _tagged(annotation: Any, tag: Any) -> Any:
    while typing.get_origin(annotation) is Annotated:
        annotation = typing.get_args(annotation)[0]
    if typing.get_origin(annotation) is not typing.Union:
        return None
    for member in typing.get_args(annotation):
        if typing.get_origin(member) is Annotated and any(isinstance(m, Tag) and m.tag == tag
                                                          for m in member.__metadata__):
            return typing.get_args(member)[0]
    return None


def non_finite_problems(doc: Document, data: Any, prefix: tuple = ()) -> list[Problem]:
    """A problem for every infinite or NaN number in validated data, wherever it is: text such
    as "inf" or "1e400" reaches a float field as a number that no run can use or record."""
    if isinstance(data, BaseModel):
        data = data.model_dump()
    if isinstance(data, dict):
        return [p for key, value in data.items() for p in non_finite_problems(doc, value, prefix + (key,))]
    if isinstance(data, (list, tuple)):
        return [p for i, value in enumerate(data) for p in non_finite_problems(doc, value, prefix + (i,))]
    if isinstance(data, float) and not math.isfinite(data):
        return [doc.problem(prefix, f"must be a finite number, but got {data}")]
    return []


def folder_problem(folder: Path) -> str | None:
    """Why runs or reports cannot be written into `folder` (made if missing), or None: the
    nearest part of it that exists is a file or a folder not writable, or the system refuses
    the path (a name too long). Found before anything is written."""
    try:
        existing = next(p for p in (folder, *folder.absolute().parents) if p.exists() or p == Path(p.anchor))
        is_folder, writable = existing.is_dir(), os.access(existing, os.W_OK | os.X_OK)
    except OSError as exc:
        return f"{folder}: {exc.strerror or exc}"
    if not is_folder:
        return f"{folder} is a file, not a folder" if existing is folder else \
            f"{folder} is under {existing}, a file, not a folder"
    return None if writable else f"{folder}: {existing} is not writable"


def coerced_problems(doc: Document, raw: Any, validated: Any, prefix: tuple = ()) -> list[Problem]:
    """A problem for every value pydantic's lax mode converted between kinds: true or false
    read as a number, quoted text as a number, or anything but true or false as one. The
    recipe's JSON Schema (`gaitctl schema`) refuses each of these, and a `trials: true` that
    runs one trial is a mistake, not a value; a field that parses text on purpose (a
    duration such as "8h") is left alone."""
    if isinstance(validated, BaseModel) and isinstance(raw, dict):
        fields = type(validated).model_fields
        return [p for key, value in raw.items() if key in fields and not _parses_text(fields[key].annotation,
                                                                                       fields[key].metadata)
                for p in coerced_problems(doc, value, getattr(validated, key), prefix + (key,))]
    if isinstance(raw, dict) and isinstance(validated, dict):
        return [p for key, value in raw.items() if key in validated
                for p in coerced_problems(doc, value, validated[key], prefix + (key,))]
    if isinstance(raw, list) and isinstance(validated, (list, tuple)) and len(raw) == len(validated):
        return [p for i, (r, v) in enumerate(zip(raw, validated)) for p in coerced_problems(doc, r, v, prefix + (i,))]
    number = isinstance(validated, (int, float)) and not isinstance(validated, bool)
    if isinstance(raw, bool) and number:
        return [doc.problem(prefix, f"expected a number, not {str(raw).lower()} (true and false are not numbers)")]
    if isinstance(raw, str) and number:
        return [doc.problem(prefix, f"expected a number, not the text {raw!r}: write the number without quotes")]
    if isinstance(validated, bool) and not isinstance(raw, bool):
        return [doc.problem(prefix, f"expected true or false, not {raw!r}")]
    return []


def _parses_text(annotation: Any, metadata: list[Any]) -> bool:
    """Whether a field's type has a validator of its own before or instead of pydantic's (it
    reads text such as "8h" into a number on purpose)."""
    from pydantic.functional_validators import BeforeValidator, PlainValidator, WrapValidator

    if any(isinstance(m, (BeforeValidator, PlainValidator, WrapValidator)) for m in metadata):
        return True
    if typing.get_origin(annotation) is Annotated:
        return _parses_text(typing.get_args(annotation)[0], list(annotation.__metadata__))
    return any(_parses_text(arg, []) for arg in typing.get_args(annotation))


def _unwrap(annotation: Any) -> Any:
    while typing.get_origin(annotation) in (Annotated, typing.Union):
        args = [a for a in typing.get_args(annotation) if a is not type(None)]
        annotation = args[0]
    return annotation


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def load_model(path, model: type[BaseModel], what: str, shape: str,
               overrides: dict[str, tuple[Any, str]] | None = None) -> tuple[Document, BaseModel]:
    """A YAML file of a mapping (`what`, e.g. "session file") validated as `model`; InputError
    naming file, line and field otherwise. `shape` says what the mapping holds. `overrides` set
    values by dotted path, each with its origin (a command-line option), which a problem names."""
    from .yamlsource import load_yaml

    doc = load_yaml(path, f"{what} (YAML)")
    if not isinstance(doc.data, dict):
        raise InputError(doc.problem((), f"a {what} is a mapping with {shape}"))
    for key, (value, origin) in (overrides or {}).items():
        doc.override(tuple(key.split(".")), value, origin)
    try:
        validated = model.model_validate(doc.data)
    except ValidationError as exc:
        raise InputError(validation_problems(doc, exc, model)) from None
    coerced = coerced_problems(doc, doc.data, validated)
    if coerced:
        raise InputError(coerced)
    return doc, validated
