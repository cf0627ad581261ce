"""Safe YAML loading that remembers where every value came from.

Recipes, hardware profiles and session files all load through `load_yaml`, so every error
can name file, line, column and field. PyYAML's safe loader builds the node tree; the tree
is turned into plain data here because `safe_load` forgets positions and silently accepts
duplicate keys, aliases (the "billion laughs" bomb) and tags such as !!binary or !!set.
"""

from __future__ import annotations

import difflib
import functools
import math
import re
from dataclasses import dataclass, field
from itertools import islice
from pathlib import Path
from typing import Any

import yaml

from .errors import InputError, Problem

MAX_BYTES = 1 << 20
MAX_INTEGER = 2**64  # no option needs more, and every run log must be able to print it
MAX_DEPTH = 40  # mappings and lists inside each other; a recipe needs about six

_TAG = "tag:yaml.org,2002:"
_SCALAR_TAGS = {_TAG + t for t in ("str", "int", "float", "bool", "null")}


class _NoAliasLoader(yaml.SafeLoader):
    depth = 0

    def compose_node(self, parent, index):  # noqa: ANN001 - PyYAML's signature
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise _Located("YAML aliases (*name) are not allowed; write the value out", mark)
        self.depth += 1
        try:  # PyYAML composes recursively: a bound here, not Python's recursion limit
            if self.depth > MAX_DEPTH:
                raise _Located(f"nested more than {MAX_DEPTH} levels deep", self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1


# YAML 1.2 reads a plain 1e-3 as a number; PyYAML's YAML 1.1 rules need a dot (1.0e-3) and
# read it as text, which a number field would then take only by converting text. A resolver,
# so a quoted or !!str-tagged one stays text (PyYAML copies SafeLoader's table for the subclass).
_NoAliasLoader.add_implicit_resolver(_TAG + "float", re.compile(r"^[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)[eE][-+]?[0-9]+$"),
                                     list("-+.0123456789"))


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
    #: data paths set from elsewhere (a command-line option), with what set them
    origins: dict[tuple, str] = field(default_factory=dict)

    def copy(self) -> Document:
        """A copy whose data can be changed (`override`) without changing this one's; the
        positions are immutable tuples, so their dictionaries are copied shallowly."""
        return Document(self.path, _plain_copy(self.data), dict(self.values), dict(self.keys), dict(self.origins))

    def override(self, path: tuple, value: Any, origin: str) -> None:
        """Set data[a][b][c] = value for the path (a, b, c), making mappings on the way; problems
        found there name `origin` (such as "--set optimiser.xi=0.05") instead of a line."""
        data = self.data
        for cut, part in enumerate(path[:-1], 1):
            if not isinstance(data.get(part), dict):
                data[part] = {}
                self.origins.setdefault(path[:cut], origin)
            data = data[part]
        data[path[-1]] = value
        self.origins[path] = origin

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
        for cut in range(len(path), 0, -1):
            if path[:cut] in self.origins:
                return Problem(self.origins[path[:cut]], message, dotted(path))
        # a check of a whole mapping (a dimension's low < high) that an option set a part of:
        # the file's line (where the mapping is written) with the options that changed it
        inside = dict.fromkeys(o for p, o in self.origins.items() if path and len(p) > len(path) and p[:len(path)] == path)
        if inside:
            message += f" (with {' and '.join(inside)})"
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
    if not _exists(p):
        raise InputError(Problem(name, f"no such file (expected a {what}){_close_names(p)}"))
    if p.is_dir():
        raise InputError(Problem(name, f"is a directory, expected a {what}"))
    try:
        with p.open("rb") as fh:
            raw = fh.read(MAX_BYTES + 1)
    except OSError as exc:
        raise InputError(Problem(name, f"cannot be read: {exc.strerror or exc}")) from None
    if len(raw) > MAX_BYTES:
        raise InputError(Problem(name, f"file is larger than {MAX_BYTES // 1024} KiB; a {what} is small"))
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(Problem(name, f"not UTF-8 text (byte {exc.start})")) from None
    return load_text(text, name, what)


def load_text(text: str, name: str, what: str = "YAML value") -> Document:
    """Parse YAML text (a file's or a command-line value's) into a Document named `name`.

    Every failure is the input's, so every exception becomes a located InputError: the
    reader's, the parser's and anything else (a resource limit the checks here did not foresee).
    """
    # a campaign or session loads the same recipe and profile for each of its hundreds of runs,
    # and PyYAML's pure-Python parser took most of its start-up: the same text is parsed once
    return _parsed(text, name, what).copy()


@functools.lru_cache(maxsize=64)
def _parsed(text: str, name: str, what: str) -> Document:
    doc = Document(name, None)
    loader = None
    try:
        loader = _NoAliasLoader(text)  # its reader refuses characters YAML forbids, at once
        node = loader.get_single_node()
        if node is None:
            raise _Located(f"file is empty, expected a {what}", None)
        doc.data = _construct(loader, node, (), doc)
    except _Located as exc:
        raise InputError(_problem(name, exc.message, exc.mark)) from None
    except yaml.MarkedYAMLError as exc:
        raise InputError(_problem(name, f"not valid YAML: {_yaml_message(exc)}{_tab_hint(exc, text)}",
                                  exc.problem_mark or exc.context_mark)) from None
    except yaml.reader.ReaderError as exc:
        raise InputError(_problem(name, f"not valid YAML: character {_character(exc.character)} is not allowed",
                                  _mark_at(text, exc.position))) from None
    except yaml.YAMLError as exc:
        raise InputError(Problem(name, f"not valid YAML: {exc}")) from None
    except Exception as exc:  # noqa: BLE001 - see the docstring; --debug shows the cause
        raise InputError(_problem(name, f"cannot be read ({type(exc).__name__}: {exc})",
                                  loader.get_mark() if loader else None)) from exc
    finally:
        if loader is not None:
            loader.dispose()
    return doc


def _plain_copy(data: Any) -> Any:
    """Loaded YAML's data copied: only its mappings and lists can change, the rest is immutable."""
    if isinstance(data, dict):
        return {key: _plain_copy(value) for key, value in data.items()}
    if isinstance(data, list):
        return [_plain_copy(value) for value in data]
    return data


def _yaml_message(exc: yaml.MarkedYAMLError) -> str:
    """The parser's complaint, and where the construct it was inside began when that is on
    another line: an unclosed { or [ is found only at the next line's token."""
    if not exc.problem:
        return exc.context
    context, start, found = exc.context, exc.context_mark, exc.problem_mark
    if context and start and found and start.line != found.line:
        return f"{exc.problem} ({context} that starts at line {start.line + 1}, column {start.column + 1})"
    return exc.problem


def _tab_hint(exc: yaml.MarkedYAMLError, text: str) -> str:
    """What to do when a tab is the cause: the parser names it as a character, or stumbles on
    a line indented with one."""
    mark = exc.problem_mark or exc.context_mark
    lines = text.splitlines()
    line = lines[mark.line] if mark and mark.line < len(lines) else ""
    indent = line[:len(line) - len(line.lstrip())]
    problem = exc.problem or ""
    if "'\\t'" in problem or "tab character" in problem or "\t" in indent:
        return "; YAML allows no tabs in indentation or between tokens: indent with spaces"
    return ""


def _problem(name: str, message: str, mark: yaml.Mark | None) -> Problem:
    line, column = (mark.line + 1, mark.column + 1) if mark else (None, None)
    return Problem(name, message, line=line, column=column)


def _character(found: int | str) -> str:
    code = found if isinstance(found, int) else ord(found)
    return f"{chr(code)!r} (U+{code:04X})"


def _mark_at(text: str, position: int) -> yaml.Mark:
    before = text[:position]
    line = before.count("\n")
    return yaml.Mark("", position, line, position - (before.rfind("\n") + 1), None, None)


def _close_names(path: Path, most: int = 3) -> str:
    """"; did you mean ...?" with the files of the same folder whose names are close to a
    misspelt one's, written as the path was."""
    try:
        names = sorted(entry.name for entry in islice(path.parent.iterdir(), 10_000)
                       if entry.is_file())
    except (OSError, ValueError):
        return ""
    # names compared without their suffixes: a shared ".yaml" would make any two names close
    stems: dict[str, list[str]] = {}
    for name in names:
        stems.setdefault(Path(name).stem, []).append(name)
    close = [name for stem in difflib.get_close_matches(path.stem, list(stems), n=most, cutoff=0.6)
             for name in stems[stem]][:most]
    return f"; did you mean {' or '.join(str(path.with_name(c)) for c in close)}?" if close else ""


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except (OSError, ValueError):  # a name too long for the file system, or with a NUL in it
        return False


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
    try:
        value = loader.construct_object(node)
    except (ValueError, OverflowError) as exc:
        if node.tag == _TAG + "int":  # past Python's digit limit: far past ours, and its advice is not the user's
            raise _too_large(node) from None
        raise _Located(f"cannot read {_short(node.value)} as a number: {exc}", node.start_mark) from None
    if isinstance(value, int) and abs(value) >= MAX_INTEGER:  # hexadecimal escapes Python's digit limit
        raise _too_large(node)
    if isinstance(value, float) and not math.isfinite(value):
        raise _Located(f"numbers must be finite, but got {node.value} (quote it if it is text)", node.start_mark)
    return value


def _too_large(node: yaml.ScalarNode) -> _Located:
    return _Located(f"integer {_short(node.value)} is too large (its magnitude must be below {MAX_INTEGER:,})",
                    node.start_mark)


def _short(text: str, limit: int = 40) -> str:
    return repr(text) if len(text) <= limit else repr(text[:limit]) + f"... ({len(text)} characters)"
