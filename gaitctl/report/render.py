"""Renderers: each turns RunReports into text or a figure and nothing more."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from .extract import RunReport

COLUMNS = ("run", "optimiser", "status", "trials", "best score", "confirmed", "best parameters")


def _params(report: RunReport) -> str:
    if not report.best:
        return ""
    parts = []
    for name, value in report.best["params"].items():
        unit = report.units.get(name, "")
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        parts.append(f"{name}={shown}{' ' + unit if unit else ''}")
    return ", ".join(parts)


def _confirmed(report: RunReport) -> str:
    c = report.confirm
    if not c or not c["n"]:
        return ""
    return f"{c['mean']:.4g} ± {c['std']:.2g} (n={c['n']})"


def rows(reports: list[RunReport]) -> list[tuple[str, ...]]:
    return [(r.run, r.optimiser, r.status, f"{r.completed}/{r.budget}",
             f"{r.best['score']:.4g}" if r.best else "", _confirmed(r), _params(r)) for r in reports]


def markdown(reports: list[RunReport]) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in rows(reports)]
    return "\n".join(lines) + "\n"


def csv_text(reports: list[RunReport]) -> str:
    names = sorted({n for r in reports for n in (r.best["params"] if r.best else {})})
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["run", "name", "optimiser", "status", "trials", "completed", "best_trial", "best_score",
                     "confirm_mean", "confirm_std", "confirm_n", *names])
    for r in reports:
        best, c = r.best or {}, r.confirm or {}
        writer.writerow([r.run, r.name, r.optimiser, r.status, r.trials, r.completed, best.get("trial", ""),
                         best.get("score", ""), c.get("mean", ""), c.get("std", ""), c.get("n", ""),
                         *[best.get("params", {}).get(n, "") for n in names]])
    return out.getvalue()


def json_text(reports: list[RunReport]) -> str:
    return json.dumps({"runs": [r.as_json() for r in reports]}, indent=2) + "\n"


def rich_table(reports: list[RunReport]):
    from rich.table import Table

    table = Table(*COLUMNS, title="gaitctl report")
    for row in rows(reports):
        table.add_row(*row)
    return table


def learning_curve_png(report: RunReport) -> bytes:
    """Score per trial and best so far, as PNG bytes; headless."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 4.0), dpi=100, layout="constrained")
    axes = figure.subplots()
    axes.plot(report.trial_index, report.scores, "o", markersize=3, alpha=0.6, label="score per trial")
    axes.plot(report.trial_index, report.best_so_far, "-", linewidth=2, label="best so far")
    axes.set_xlabel("trial")
    axes.set_ylabel("score")
    axes.set_title(f"{report.name} ({report.optimiser})")
    axes.grid(alpha=0.3)
    axes.legend(loc="lower right")
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()


def learning_curve(report: RunReport, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(learning_curve_png(report))
    return path
