"""The one hash of source and data files: what a simulator, a function robot's target, a
hardware profile or a cached result depends on."""

from __future__ import annotations

import hashlib
import io
import tokenize
from collections.abc import Iterable
from pathlib import Path


def source_files(paths: Iterable[Path]) -> list[Path]:
    """The files `paths` name, a folder standing for its .py and .json files (a package's code
    and the calibration it loads)."""
    files: list[Path] = []
    for path in paths:
        files += [*path.glob("*.py"), *path.glob("*.json")] if path.is_dir() else [path]
    return files


def source_sha256(files: Iterable[Path], root: Path) -> str:
    """The SHA-256 of source or data files: each file's path relative to `root` and its content
    (a .py file's code without its comments and docstrings, `code_text`; any other file's
    bytes), in path order, so the same files give the same hash wherever they are installed, a
    file renamed, added or removed changes it, and a comment corrected does not. Each part is
    length-prefixed: no two file sets can hash the same bytes."""
    digest = hashlib.sha256()
    for name, path in sorted((Path(f).relative_to(root).as_posix(), Path(f)) for f in files):
        data = path.read_bytes()
        for part in (name.encode(), code_text(data) if path.suffix == ".py" else data):
            digest.update(len(part).to_bytes(8, "big") + part)
    return digest.hexdigest()


def code_text(source: bytes) -> bytes:
    """A Python file's text less its comments, docstrings and blank lines, and each line's
    trailing space: what it computes, not what it says of itself. Comments and docstrings are
    cut out of the text where the tokenizer finds them (not rebuilt from tokens, whose form
    changes between Python versions), so the same file gives the same bytes on every Python.
    A file that does not tokenize is hashed as it is."""
    try:
        tokens = list(tokenize.tokenize(io.BytesIO(source).readline))
    except (tokenize.TokenError, SyntaxError):
        return source
    lines = source.decode(tokens[0].string if tokens and tokens[0].type == tokenize.ENCODING else "utf-8")
    lines = lines.splitlines(keepends=True)
    cuts, before = [], None  # before: the last token that is not a comment or a line break
    for i, token in enumerate(tokens):
        if token.type == tokenize.COMMENT or _is_docstring(tokens, i, before):
            cuts.append((token.start, token.end))
        if token.type not in (tokenize.NL, tokenize.COMMENT):
            before = token
    for (row0, col0), (row1, col1) in reversed(cuts):  # from the end: earlier positions stay valid
        head, tail = lines[row0 - 1][:col0], lines[row1 - 1][col1:]
        lines[row0 - 1:row1] = [head + tail]
    kept = [line.rstrip() for line in lines if line.strip()]
    return "\n".join(kept).encode()


_STATEMENT_START = (tokenize.NEWLINE, tokenize.NL, tokenize.INDENT, tokenize.DEDENT, tokenize.ENCODING, tokenize.COMMENT)


def _is_docstring(tokens: list[tokenize.TokenInfo], i: int, before: tokenize.TokenInfo | None) -> bool:
    """A string that is a statement of its own (a module's, class's or function's docstring, or
    any bare string, which computes nothing): it starts a logical line and ends it."""
    if tokens[i].type != tokenize.STRING or not (before is None or before.type in _STATEMENT_START):
        return False
    after = next((t for t in tokens[i + 1:i + 3] if t.type != tokenize.COMMENT), None)
    return after is None or after.type in (tokenize.NEWLINE, tokenize.ENDMARKER)
