"""`gaitctl report RUN_DIR --raw TRIAL`: the raw series of one trial, summarised and plotted.

The data object comes first (`RawTrial`: every repeat's series, loaded and checked against
their checksums), then the renderers: a short text summary and one PNG per repeat with a
panel per series, each column against time.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gaitctl.core.trial import Series
from gaitctl.runs.rawdata import load_raw, trial_repeats

from .run import Run

_MAX_LINES = 12  # columns drawn per panel; a legend beyond that is unreadable


@dataclass(frozen=True)
class RawRepeat:
    index: int
    score: float | None
    series: dict[str, Series]
    refs: list[dict[str, Any]]  # each series' log entry: rows recorded, stride kept


@dataclass(frozen=True)
class RawTrial:
    run: str
    trial: int
    status: str
    attempt: int
    repeats: list[RawRepeat]


def extract(run: Run, trial: int) -> RawTrial:
    """The raw series of the last logged attempt of `trial`; RunStateError when one fails its
    checksum, InputError when the log has no such trial."""
    record, repeats = trial_repeats(run.attempts, trial)
    return RawTrial(str(run.path), trial, record["status"], record.get("attempt", 0),
                    [RawRepeat(i, r.get("score"), load_raw(Path(run.path), r), r.get("raw", []))
                     for i, r in enumerate(repeats)])


def summary(raw: RawTrial) -> str:
    lines = [f"{raw.run}: trial {raw.trial}, attempt {raw.attempt}, {raw.status}, {len(raw.repeats)} repeats"]
    for repeat in raw.repeats:
        score = "no score" if repeat.score is None else f"score {repeat.score:.6g}"
        lines.append(f"  repeat {repeat.index}: {score}" + ("" if repeat.series else ", no raw data kept"))
        for ref in repeat.refs:
            name = ref["name"].split(":", 1)[-1]
            values = repeat.series[name].values
            t = values[:, 0]
            kept = f"{len(values)} of {ref['rows']} rows (every {ref['stride']})" if "stride" in ref else f"{len(values)} rows"
            finite = values[:, 1:][np.isfinite(values[:, 1:])]
            spread = f", {finite.min():.4g} to {finite.max():.4g}" if finite.size else ""
            lines.append(f"    {name}: {kept} over {t[-1] - t[0] if len(t) else 0:.3f} s, "
                         f"{', '.join(ref['columns'][1:])}{spread}")
    if not any(repeat.series for repeat in raw.repeats):
        lines.append("no figure written: no repeat of this trial kept raw data")
    return "\n".join(lines)


def figure_png(repeat: RawRepeat, title: str) -> bytes:
    """One panel per series of a repeat that kept some, its columns against time (NaN gaps, such
    as servos read in turn, are skipped per column), as PNG bytes; headless."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    panels = len(repeat.series)
    figure = Figure(figsize=(7.5, 2.2 * panels + 0.6), dpi=100, layout="constrained")
    figure.suptitle(title)
    axes = figure.subplots(panels, 1, squeeze=False)[:, 0]
    for ax, (name, series) in zip(axes, repeat.series.items()):
        t = series.values[:, 0]
        for column, label in list(enumerate(series.columns))[1:_MAX_LINES + 1]:
            y = series.values[:, column]
            seen = np.isfinite(y)
            ax.plot(t[seen], y[seen], ".-" if seen.sum() < 50 else "-", lw=0.8, ms=3, label=label)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(series.columns[0])
        ax.legend(fontsize=6, ncol=min(4, len(series.columns) - 1), loc="upper right")
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()


def figures(raw: RawTrial, folder: Path) -> list[Path]:
    """A PNG per repeat that kept raw data; nothing (not even the folder) when none did."""
    paths = []
    for repeat in (r for r in raw.repeats if r.series):
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"trial-{raw.trial}-repeat-{repeat.index}-raw.png"
        path.write_bytes(figure_png(repeat, f"trial {raw.trial}, repeat {repeat.index} ({raw.status})"))
        paths.append(path)
    return paths
