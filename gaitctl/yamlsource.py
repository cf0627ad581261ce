"""Safe YAML loading that remembers where every value came from.

Recipes, hardware profiles and session files all load through `load_yaml`, so every error
can name file, line, column and field. PyYAML's safe loader builds the node tree; the tree
is turned into plain data here because `safe_load` forgets positions and silently accepts
duplicate keys, aliases (the "billion laughs" bomb) and tags such as !!binary or !!set.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from .errors import InputError, Problem

MAX_BYTES = 1 << 20

_TAG = "tag:yaml.org,2002:"
_SCALAR_TAGS = {_TAG + t for t in ("str", "int", "float", "bool", "null")}


class _NoAliasLoader(yaml.SafeLoader):
    def compose_node(self, parent, index):  # noqa: ANN001 - PyYAML's signature
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise _Located("YAML aliases (*name) are not allowed; write the value out", mark)
        return super().compose_node(parent, index)


class _Located(Exception):
    def __init__(self, message: str, mark: yaml.Mark | None):
        super().__init__(message)
        self.message = message
        self.mark = mark


@dataclass
class Document:
    """Plain data loaded from YAML plus the position of each value and mapping key."""

    path: str
    data: Any
    values: dict[tuple, tuple[int, int]] = field(default_factory=dict)
    keys: dict[tuple, tuple[int, int]] = field(default_factory=dict)

    def locate(self, loc: tuple, *, key: bool = False) -> tuple[tuple, int | None, int | None]:
        """Map a validator's location to (data path, line, column).

        Location parts that are not in the data (union tags, model names) are skipped; the
        deepest part that exists gives the position.
        """
        path: tuple = ()
        node = self.data
        for part in loc:
            if isinstance(node, dict) and part in node:
                node = node[part]
            elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
                node = node[part]
            else:
                if key and isinstance(node, dict):
                    path += (part,)
                continue
            path += (part,)
        table = self.keys if key and path in self.keys else self.values
        for cut in range(len(path), -1, -1):
            if path[:cut] in table:
                line, column = table[path[:cut]]
                return path, line, column
        return path, None, None

    def problem(self, loc: tuple, message: str, *, key: bool = False) -> Problem:
        path, line, column = self.locate(loc, key=key)
        return Problem(self.path, message, dotted(path), line, column)


def dotted(path: tuple) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def load_yaml(path: str | Path, what: str = "YAML file") -> Document:
    """Load one YAML document safely; raise InputError naming file and line on any problem."""
    name = str(path)
    p = Path(path)
    if not p.exists():
        raise InputError(Problem(name, f"no such file (expected a {what})"))
    if p.is_dir():
        raise InputError(Problem(name, f"is a directory, expected a {what}"))
    with p.open("rb") as fh:
        raw = fh.read(MAX_BYTES + 1)
    if len(raw) > MAX_BYTES:
        raise InputError(Problem(name, f"file is larger than {MAX_BYTES // 1024} KiB; a {what} is small"))
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(Problem(name, f"not UTF-8 text (byte {exc.start})")) from None
    doc = Document(name, None)
    loader = _NoAliasLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            raise _Located(f"file is empty, expected a {what}", None)
        doc.data = _construct(loader, node, (), doc)
    except _Located as exc:
        line, column = (exc.mark.line + 1, exc.mark.column + 1) if exc.mark else (None, None)
        raise InputError(Problem(name, exc.message, line=line, column=column)) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        message = f"not valid YAML: {exc.problem or exc.context}"
        line, column = (mark.line + 1, mark.column + 1) if mark else (None, None)
        raise InputError(Problem(name, message, line=line, column=column)) from None
    except yaml.YAMLError as exc:
        raise InputError(Problem(name, f"not valid YAML: {exc}")) from None
    finally:
        loader.dispose()
    return doc


def _position(node: yaml.Node) -> tuple[int, int]:
    return node.start_mark.line + 1, node.start_mark.column + 1


def _construct(loader: yaml.SafeLoader, node: yaml.Node, path: tuple, doc: Document) -> Any:
    doc.values[path] = _position(node)
    if isinstance(node, yaml.ScalarNode):
        return _scalar(loader, node)
    if isinstance(node, yaml.SequenceNode):
        if node.tag != _TAG + "seq":
            raise _Located(f"YAML tag {node.tag!r} is not allowed", node.start_mark)
        return [_construct(loader, item, path + (i,), doc) for i, item in enumerate(node.value)]
    if node.tag != _TAG + "map":
        raise _Located(f"YAML tag {node.tag!r} is not allowed", node.start_mark)
    out: dict[Any, Any] = {}
    for key_node, value_node in node.value:
        if not isinstance(key_node, yaml.ScalarNode) or key_node.tag == _TAG + "merge":
            raise _Located("mapping keys must be plain scalars (no merge keys or nested keys)", key_node.start_mark)
        key = _scalar(loader, key_node)
        if key in out:
            first = doc.keys[path + (key,)][0]
            raise _Located(f"duplicate key {key!r} (first defined on line {first})", key_node.start_mark)
        doc.keys[path + (key,)] = _position(key_node)
        out[key] = _construct(loader, value_node, path + (key,), doc)
    return out


def _scalar(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> Any:
    if node.tag == _TAG + "timestamp":
        return node.value  # dates stay text; nothing in gaitctl wants datetime objects
    if node.tag not in _SCALAR_TAGS:
        raise _Located(f"YAML tag {node.tag!r} is not allowed", node.start_mark)
    return loader.construct_object(node)
