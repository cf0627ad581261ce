"""Past measurements in a CSV table -> a run directory usable by report and as a prior.

Columns are the recipe's parameter names plus `score`; fixed dimensions may be left out.
Rows with identical parameters are repeats of one trial (as the papers' repeated hand-tuned
sets are), combined with the recipe's `measure.aggregate`. Other columns are kept as
observations of their row: numbers as numbers, anything else (a note, a date) as text. Every bad row is reported with its line number; with
`skip_bad` the good rows are imported and the skipped ones are listed in the header.
"""

from __future__ import annotations

import csv
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from gaitctl.core.errors import InputError, Problem, RunStateError
from gaitctl.core.recipe import Experiment
from gaitctl.core.space import Continuous, Fixed, ParameterSpace
from gaitctl.runs import provenance
from gaitctl.runs.log import LOG_NAME, RunLog

MAX_BYTES = 256 << 20


@dataclass(frozen=True)
class ImportResult:
    run_dir: Path
    rows: int
    trials: int
    skipped: list[Problem]


def import_csv(path: str | Path, experiment: Experiment, run_dir: str | Path, *, skip_bad: bool = False) -> ImportResult:
    path, run_dir = Path(path), Path(run_dir)
    raw = _read(path)
    rows, problems = _parse(path, raw.decode("utf-8-sig"), experiment.space)
    if problems and not skip_bad:
        raise InputError(problems)
    if not rows:
        raise InputError(problems or [Problem(str(path), "the table has no data rows")])
    if (run_dir / LOG_NAME).exists():
        raise RunStateError(f"{run_dir} already holds a run; choose another --output")
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault(tuple(row["params"].items()), []).append(row)
    source = {"file": str(path), "sha256": hashlib.sha256(raw).hexdigest(), "rows": len(rows),
              "skipped": [str(p) for p in problems]}
    log = RunLog.open(run_dir)
    try:
        if log.records:
            raise RunStateError(f"{run_dir} already holds a run; choose another --output")
        log.append("header", **provenance.header(experiment, run_dir, imported=source))
        for index, group in enumerate(groups.values()):
            repeats = [{"score": r["score"], "observations": r["observations"], "seconds": 0.0, "artifacts": []}
                       for r in group]
            log.append("trial", durable=False, trial=index, attempt=1, status="completed", params=group[0]["params"],
                       score=experiment.recipe.measure.combine([r["score"] for r in group]), repeats=repeats,
                       ask_seconds=0.0, run_seconds=0.0, source_lines=[r["line"] for r in group])
        best = max(log.records[1:], key=lambda r: r["score"])
        log.append("end", status="completed", reason=f"imported from {path.name}", finished=len(groups),
                   best={k: best[k] for k in ("trial", "params", "score")})
    finally:
        log.close()
    return ImportResult(run_dir, len(rows), len(groups), problems)


def _read(path: Path) -> bytes:
    if not path.is_file():
        raise InputError(Problem(str(path), "no such file (expected a CSV table)"))
    if path.stat().st_size > MAX_BYTES:
        raise InputError(Problem(str(path), f"larger than {MAX_BYTES >> 20} MiB"))
    return path.read_bytes()


def _parse(path: Path, text: str, space: ParameterSpace) -> tuple[list[dict[str, Any]], list[Problem]]:
    reader = csv.DictReader(text.splitlines())
    columns = [c.strip() for c in reader.fieldnames or []]
    reader.fieldnames = columns
    needed = [n for n in space.names if not isinstance(space.dimensions[n], Fixed)] + ["score"]
    missing = [n for n in needed if n not in columns]
    if missing:
        raise InputError(Problem(str(path), f"missing column(s) {', '.join(missing)}; the header has "
                                 f"{', '.join(columns) or 'nothing'}", line=1))
    extra = [c for c in columns if c not in space.names and c != "score"]
    rows, problems = [], []
    for row in reader:
        line = reader.line_num
        try:
            params = {n: _value(space, n, row.get(n)) for n in space.names}
            score = _number(row.get("score"), "score")
            violation = space.violation(params)
            if violation:
                raise _BadCell("", violation)
            observations = {c: _observation(row[c]) for c in extra if row.get(c) not in (None, "")}
        except _BadCell as bad:
            problems.append(Problem(str(path), bad.message, bad.column, line))
            continue
        rows.append({"line": line, "params": params, "score": score, "observations": observations})
    return rows, problems


class _BadCell(Exception):
    def __init__(self, column: str, message: str):
        super().__init__(message)
        self.column = column
        self.message = message


def _number(text: str | None, column: str) -> float:
    try:
        value = float((text or "").strip())
    except ValueError:
        raise _BadCell(column, f"expected a number, found {text!r}") from None
    if not math.isfinite(value):
        raise _BadCell(column, f"expected a finite number, found {text!r}")
    return value


def _observation(text: str) -> float | str:
    """An extra column's cell: a finite number as a number, anything else kept as its text."""
    try:
        value = float(text.strip())
    except ValueError:
        return text.strip()
    return value if math.isfinite(value) else text.strip()


def _value(space: ParameterSpace, name: str, text: str | None) -> Any:
    dim = space.dimensions[name]
    if isinstance(dim, Fixed) and text in (None, ""):
        return dim.value
    if not dim.is_numeric:
        return (text or "").strip()
    value = _number(text, name)
    if isinstance(dim, Continuous):
        return value
    for candidate in [*dim.values(), *getattr(dim, "extra_values", [])]:  # "10.0" -> the grid's own 10
        if isinstance(candidate, (int, float)) and math.isclose(candidate, value, rel_tol=0, abs_tol=1e-9):
            return candidate
    raise _BadCell(name, f"{text!r} is not a value of {name}")
