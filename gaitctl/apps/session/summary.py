"""The morning summary: summary.json, summary.md and one self-contained report.html."""

from __future__ import annotations

import base64
import datetime as dt
import html
import json
from pathlib import Path
from typing import Any

from gaitctl.core.errors import EXIT_OK, GaitctlError
from gaitctl.report import extract, render

ATTENTION = ("failed", "paused")
START = "started.json"


def write_start(folder: Path, session: dict[str, Any]) -> None:
    """What a session says as it begins, so that one killed outright (SIGKILL, a power cut),
    which writes no summary, is still listed with its start."""
    folder.mkdir(parents=True, exist_ok=True)
    partial = folder / (START + ".part")
    partial.write_text(json.dumps(session, indent=2) + "\n")
    partial.replace(folder / START)  # whole or absent, whenever the process dies


def needs_attention(outcomes: list[dict[str, Any]], exit_code: int = EXIT_OK) -> bool:
    """A run failed or paused, or the night itself ended early: the rig was busy or a signal ended it."""
    return exit_code != EXIT_OK or any(o["outcome"] in ATTENTION for o in outcomes)


def write(folder: Path, session: dict[str, Any], outcomes: list[dict[str, Any]]) -> list[Path]:
    """The summary's three files in `folder`; those of an earlier session of the same name and
    date (the session run again that day) are first moved into `earlier/<its start>/`."""
    folder.mkdir(parents=True, exist_ok=True)
    data = {**session, "needs_attention": needs_attention(outcomes, session["exit_code"]), "runs": outcomes}
    paths = [folder / "summary.json", folder / "summary.md", folder / "report.html"]
    keep_earlier(paths, session["started"])
    reports = _reports(data)  # each run's log read once, for both pages
    for path, text in zip(paths, (json.dumps(data, indent=2) + "\n", _markdown(data, reports), _html(data, reports))):
        partial = path.with_name(path.name + ".part")
        partial.write_text(text)
        partial.replace(path)  # whole or absent, whenever the process dies
    return paths


def keep_earlier(paths: list[Path], started: str) -> Path | None:
    """Move an earlier session's summary files (its summary.json names another start) into
    `earlier/<that start>/` beside them: a session run twice in a day keeps both summaries.
    The folder they went to, or None when there were none."""
    there = [p for p in paths if p.exists()]
    if not there:
        return None
    try:
        before = json.loads(paths[0].read_text()).get("started")
    except (OSError, ValueError, AttributeError):  # missing or unreadable: named by its files' time
        before = None
    if before == started:
        return None
    if not isinstance(before, str):
        when = dt.datetime.fromtimestamp(max(p.stat().st_mtime for p in there))
        before = when.isoformat(timespec="seconds")
    name = before.replace(":", "")
    kept, n = paths[0].parent / "earlier" / name, 1
    while kept.exists():  # never over an earlier one kept before
        n += 1
        kept = paths[0].parent / "earlier" / f"{name}-{n}"
    kept.mkdir(parents=True)
    for path in there:
        path.replace(kept / path.name)
    return kept


def _reports(data: dict[str, Any]) -> dict[str, Any]:
    """Each run's report, for the runs that have a readable log: one another process is just
    beginning, or one damaged, leaves its row to the outcome's own best, never the summary unwritten."""
    reports = {}
    for o in data["runs"]:
        if not Path(o["run_dir"], "log.jsonl").exists():
            continue
        try:
            reports[o["run_dir"]] = extract(o["run_dir"])
        except GaitctlError:
            continue  # its row shows the outcome's own best and reason
    return reports


def _rows(data: dict[str, Any], reports: dict[str, Any]) -> list[list[str]]:
    """A row per run; its score is the report's (an online learner's recent mean, not its best step)."""
    rows = []
    for o in data["runs"]:
        best, report = o.get("best"), reports.get(o["run_dir"])
        score = render.score_cell(report) if report is not None else f"{best['score']:.4g}" if best else ""
        rows.append([o["job"], o["outcome"], o.get("reason", ""), f"{o.get('trials', 0)}/{o.get('budget', '?')}",
                     score, o["run_dir"]])
    return rows


def _head(reports: dict[str, Any]) -> list[str]:
    score = render.columns(list(reports.values()))[4] if reports else "best score"
    return ["run", "outcome", "why", "trials", score, "run directory"]


def _markdown(data: dict[str, Any], reports: dict[str, Any]) -> str:
    verdict = "**needs attention**" if data["needs_attention"] else "nothing needs attention"
    head = _head(reports)
    lines = [f"# Session {data['name']}: {verdict}", "",
             f"Rig {data['rig']}; started {data['started']}, ended {data['ended']}; window {data['window']}.", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in _rows(data, reports)]
    failures = [o for o in data["runs"] if o.get("errors")]
    if failures:
        lines += ["", "## What failed"]
        lines += [f"- {o['job']}: " + "; ".join(o["errors"]) for o in failures]
    return "\n".join(lines) + "\n"


def _html(data: dict[str, Any], reports: dict[str, Any]) -> str:
    """Tables and learning curves in one file: figures are embedded as data URIs."""
    cells = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in _rows(data, reports))
    figures = []
    for o in data["runs"]:
        report = reports.get(o["run_dir"])
        if report is not None and report.scores:
            png = base64.b64encode(render.learning_curve_png(report)).decode()
            figures.append(f'<figure><img alt="learning curve" src="data:image/png;base64,{png}">'
                           f"<figcaption>{html.escape(o['job'])}</figcaption></figure>")
    errors = "".join(f"<li>{html.escape(o['job'])}: {html.escape('; '.join(o['errors']))}</li>"
                     for o in data["runs"] if o.get("errors"))
    verdict = "needs attention" if data["needs_attention"] else "nothing needs attention"
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>gaitctl session {html.escape(data['name'])}</title>
<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}
td,th{{border:1px solid #bbb;padding:4px 8px}}.attention{{color:#b00}}img{{max-width:640px}}</style></head>
<body><h1>Session {html.escape(data['name'])}: <span class="{'attention' if data['needs_attention'] else ''}">{verdict}</span></h1>
<p>Rig {html.escape(data['rig'])}; started {html.escape(data['started'])}, ended {html.escape(data['ended'])};
window {html.escape(data['window'])}.</p>
<table><tr>{''.join(f'<th>{h}</th>' for h in _head(reports))}</tr>{cells}</table>
{'<h2>What failed</h2><ul>' + errors + '</ul>' if errors else ''}
{''.join(figures)}
</body></html>
"""
