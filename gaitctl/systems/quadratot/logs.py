"""The original QuadraTot measurement logs -> run directories (one per log).

Learning-run logs are `log_<strategy>_<vector>.txt`, one trial per data line:
"p1 p2 p3 p4 p5, fitness". Explore-dimensions logs are `log_explore_<vector>.txt`:
"dimension, point, duplicate, p1 p2 p3 p4 p5, fitness"; the duplicates of a point become the
repeats of one trial. Fitness is in pixels per 10 s run; scores are body lengths per minute
(x 0.0838) and the raw value is kept as an observation.

The real files have quirks. Each accepted one is a warning naming the file and its lines:
a stray backslash after the fitness; a sixth value in the parameters that repeats the
fitness; values outside SineModel5's original ranges. Anything else is an error naming the
file and line, and nothing is imported; nothing is ever dropped silently.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gaitctl.core.errors import InputError, Problem, RunStateError
from gaitctl.runs import provenance
from gaitctl.runs.log import LOG_NAME, RunLog

from .space import PIXELS_PER_10S_TO_BODY_LENGTHS_PER_MIN, SINE5, SINE5_DIMENSIONS, STRATEGIES

_NAME = re.compile(r"^log_(?P<strategy>[a-z_]+?)_(?P<vector>[a-z])\.txt$")


@dataclass
class Row:
    line: int
    params: list[float]
    fitness: float
    point: tuple[int, int] | None = None  # (dimension, point) in explore logs


@dataclass
class ParsedLog:
    path: Path
    strategy: str  # an optimiser kind, or "explore"
    vector: str
    rows: list[Row] = field(default_factory=list)
    comments: list[str] = field(default_factory=list)
    quirks: dict[str, list[int]] = field(default_factory=dict)

    def note(self, quirk: str, line: int) -> None:
        self.quirks.setdefault(quirk, []).append(line)

    def warnings(self) -> list[str]:
        return [f"{self.path}: {_lines(lines)}: {quirk}; accepted" for quirk, lines in self.quirks.items()]


def parse(path: str | Path) -> ParsedLog:
    path = Path(path)
    match = _NAME.match(path.name)
    known = sorted(STRATEGIES) + ["explore"]
    if not match or match["strategy"] not in known:
        raise InputError(Problem(str(path), f"expected a file named log_<strategy>_<vector>.txt with strategy one of "
                                            f"{', '.join(known)}"))
    if not path.is_file():
        raise InputError(Problem(str(path), "no such file"))
    strategy = match["strategy"]
    log = ParsedLog(path, "explore" if strategy == "explore" else STRATEGIES[strategy], match["vector"])
    problems = []
    for number, raw in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        text = raw.strip()
        if not text:
            continue
        if text.startswith("#"):
            log.comments.append(text.lstrip("# ").strip())
            continue
        try:
            log.rows.append(_row(log, number, text))
        except ValueError as exc:
            problems.append(Problem(str(path), str(exc), line=number))
    if problems:
        raise InputError(problems)
    if not log.rows:
        raise InputError(Problem(str(path), "no data lines"))
    return log


def _row(log: ParsedLog, number: int, text: str) -> Row:
    parts = [p.strip() for p in text.split(",")]
    expected = 5 if log.strategy == "explore" else 2
    if len(parts) != expected:
        raise ValueError(f"expected {expected} comma-separated fields, found {len(parts)}: {text[:60]!r}")
    fitness_text = parts[-1]
    if fitness_text.endswith("\\"):
        log.note("stray backslash after the fitness", number)
        fitness_text = fitness_text.rstrip("\\").strip()
    fitness = _number(fitness_text, "fitness")
    values = [_number(v, "parameter") for v in parts[-2].split()]
    if len(values) == 6 and math.isclose(values[5], fitness, rel_tol=1e-9, abs_tol=1e-9):
        log.note("a sixth parameter value repeats the fitness (ignored)", number)
        values = values[:5]
    if len(values) != 5:
        raise ValueError(f"expected 5 SineModel5 parameters, found {len(values)}")
    for name, value in zip(SINE5, values):
        dim = SINE5_DIMENSIONS[name]
        if not dim["low"] - 1e-9 <= value <= dim["high"] + 1e-9:
            log.note(f"{name} outside its original range {dim['low']}..{dim['high']}", number)
    point = None
    if log.strategy == "explore":
        point = (int(_number(parts[0], "dimension index")), int(_number(parts[1], "point index")))
    return Row(number, values, fitness, point)


def _number(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{what} {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{what} {text!r} is not finite")
    return value


def _lines(lines: list[int]) -> str:
    spans, start = [], lines[0]
    for before, after in zip(lines, lines[1:] + [None]):
        if after != before + 1:
            spans.append(f"{start}" if start == before else f"{start}-{before}")
            start = after
    return ("line " if len(lines) == 1 else "lines ") + ", ".join(spans)


@dataclass(frozen=True)
class Imported:
    run_dir: Path
    trials: int
    warnings: list[str]


def import_logs(paths: list[str | Path], output: str | Path) -> list[Imported]:
    """Parse every log first (any error: nothing is written), then write one run each."""
    logs = [parse(p) for p in paths]
    targets = [Path(output) / log.strategy / log.vector for log in logs]
    taken = [t for t in targets if (t / LOG_NAME).exists()]
    if taken or len(set(targets)) != len(targets):
        raise RunStateError(f"{taken[0] if taken else 'two logs'} would overwrite a run; choose another --output")
    return [_write(log, target) for log, target in zip(logs, targets)]


def _write(log: ParsedLog, run_dir: Path) -> Imported:
    trials = _trials(log)
    explore = log.strategy == "explore"
    recipe = {
        "name": f"quadratot-{log.strategy.replace('_', '-')}-{log.vector}",
        "description": "; ".join(log.comments[:3]),
        "seed": 0,
        "robot": {"kind": "quadratot", "rig": "the physical QuadraTot (Cornell, 2010)"},
        "tracker": {"kind": "wiitrack"},
        "space": {"dimensions": SINE5_DIMENSIONS, "constraints": []},
        "optimiser": ({"kind": "explore", "centre": _centre(log)}
                      if explore else {"kind": log.strategy, "start": trials[0]["params"]}),
        "budget": {"trials": len(trials), "wall_clock": None},
        "measure": {"repeats": max(len(t["repeats"]) for t in trials), "aggregate": "mean", "max_retry": 0},
        "confirm": {"repeats": 0},
        "output": str(run_dir),
    }
    data = log.path.read_bytes()
    source = {"file": str(log.path), "sha256": hashlib.sha256(data).hexdigest(), "lines": len(log.rows),
              "starting_vector": log.vector, "warnings": log.warnings(), "comments": log.comments}
    log_file = RunLog.open(run_dir)
    try:
        log_file.append("header", **provenance.header_fields(recipe, str(log.path), run_dir, imported=source))
        for trial in trials:
            log_file.append("trial", durable=False, **trial)
        best = max(trials, key=lambda t: t["score"])
        log_file.append("end", status="completed", reason=f"imported from {log.path.name}", finished=len(trials),
                        best={k: best[k] for k in ("trial", "params", "score")})
    finally:
        log_file.close()
    return Imported(run_dir, len(trials), log.warnings())


def _centre(log: ParsedLog) -> dict[str, float]:
    """Each dimension's most frequent value: the centre, exact (the comment rounds it)."""
    return {name: Counter(row.params[i] for row in log.rows).most_common(1)[0][0] for i, name in enumerate(SINE5)}


def _trials(log: ParsedLog) -> list[dict[str, Any]]:
    groups: list[list[Row]] = []
    for row in log.rows:
        if groups and row.point is not None and groups[-1][0].point == row.point:
            groups[-1].append(row)
        else:
            groups.append([row])
    trials = []
    for index, rows in enumerate(groups):
        scores = [r.fitness * PIXELS_PER_10S_TO_BODY_LENGTHS_PER_MIN for r in rows]
        observations = [{"fitness_px_per_10s": r.fitness} for r in rows]
        if rows[0].point is not None:
            for o in observations:
                o.update(dimension=SINE5[rows[0].point[0]], point=rows[0].point[1])
        trials.append({"trial": index, "attempt": 1, "status": "completed",
                       "params": dict(zip(SINE5, rows[0].params)), "score": sum(scores) / len(scores),
                       "repeats": [{"score": s, "observations": o, "seconds": 0.0, "artifacts": []}
                                   for s, o in zip(scores, observations)],
                       "ask_seconds": 0.0, "run_seconds": 0.0, "source_lines": [r.line for r in rows]})
    return trials
