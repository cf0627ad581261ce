"""gaitctl report."""

from __future__ import annotations

import json
import sys
from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from .app import app
from .common import At, errors_to_exit_codes, evaluations_at, folder_option


class Format(str, Enum):
    table = "table"
    md = "md"
    csv = "csv"
    json = "json"


@app.command()
@errors_to_exit_codes
def report(
    paths: Annotated[list[Path], typer.Argument(metavar="PATH", help="Run directories, or folders holding run directories.")],
    format: Annotated[Format, typer.Option("--format", "-f", help="Output format.")] = Format.table,
    out: Annotated[Optional[Path], typer.Option(help="Write tables and figures here (default: RUN_DIR/report/, "
                                                     "and report/ beside the runs for paper figures).")] = None,
    trials: Annotated[bool, typer.Option("--trials", help="With --format csv: one row per trial of every run "
                                                          "(parameters, score, status, durations, the robot's "
                                                          "observations as obs_NAME), nothing else.")] = False,
    raw: Annotated[Optional[int], typer.Option("--raw", metavar="TRIAL", help="The raw data of one trial of one run "
                                                                               "(coil duties, servo positions, tracker "
                                                                               "samples): a summary, and a figure per "
                                                                               "repeat, nothing else.")] = None,
    compare: Annotated[bool, typer.Option("--compare", help="Compare optimisers over seeds: runs grouped by problem "
                                                            "(recipe name), optimiser and budget; median and IQR of "
                                                            "best so far (an online learner's: the mean of its "
                                                            "last 100 trials), ranks, Mann-Whitney U.")] = False,
    at: At = None,
) -> None:
    """Summarise runs and their learning curves.

    Best parameters, confirmation and learning curves; the papers' tables and figures when the
    runs are a paper's."""
    from gaitctl.report.progress import shown_by
    from gaitctl.runs.progress import counted, status

    folder_option(out, "--out")
    with shown_by(status, counted):  # long computations say so on standard error
        _report(paths, format, out, trials, raw, compare, at)


def _report(paths: list[Path], format: Format, out: Path | None, trials: bool, raw: int | None, compare: bool,
            at: str | None) -> None:
    from gaitctl.core import registry
    from gaitctl.core.errors import InputError
    from gaitctl.report import explore, find_runs, render
    from gaitctl.report.progress import each, working
    from gaitctl.report.run import load_run

    if trials and format is not Format.csv:
        raise InputError("--trials goes with --format csv")
    run_dirs = list(dict.fromkeys(d for p in paths for d in find_runs(p)))  # a run named twice is one run
    if at is not None and not compare:
        raise InputError("--at goes with --compare")
    if compare:
        if trials or raw is not None:
            raise InputError("--compare is a report of its own; drop --trials and --raw")
        _compare(run_dirs, format, out, evaluations_at(at))
        return
    if raw is not None:
        _raw_report(run_dirs, raw, out)
        return
    loaded = [load_run(d) for d in each(run_dirs, "reading the runs' logs")]
    reports = [run.summary for run in loaded]
    for r in reports:
        if r.damaged:
            typer.echo(f"warning: {r.run}: {r.damaged}", err=True)
        if r.repaired:
            typer.echo(f"note: {r.run}: {r.repaired}", err=True)
    if trials:
        sys.stdout.write(render.trials_csv(loaded))
        return
    runs = loaded  # read once, for the table, every paper and the explore plots
    papers = {}
    for name in registry.names("reports"):  # each system's paper report, registered as a plugin's would be
        module = registry.resolve("reports", name)
        with working(f"computing the {name} paper's tables"):
            papers[name] = (module, module.extract(runs))
    papers = {name: pair for name, pair in papers.items() if pair[1] is not None}
    explored = [run for run in runs if explore.has_points(run)]
    texts = {"md": render.markdown, "csv": render.csv_text, "json": render.json_text}
    if format is Format.json:
        data = json.loads(render.json_text(reports))
        data.update({name: module.as_json(paper) for name, (module, paper) in papers.items()})
        if explored:
            data["explore"] = [explore.as_json(run) for run in explored]
        typer.echo(json.dumps(data, indent=2))
    elif format is Format.table:
        from rich.console import Console
        from rich.markdown import Markdown
        console = Console()
        console.print(render.rich_table(reports, console.width), crop=False)  # wider than the terminal rather than cut
        for module, paper in papers.values():
            console.print(Markdown(render.with_short_names(module.markdown(paper), [r.run for r in reports])))
    else:
        sys.stdout.write(texts[format.value](reports))
        if format is Format.md:
            for module, paper in papers.values():
                sys.stdout.write("\n" + module.markdown(paper))
    stems = render.figure_stems([r.name for r in reports], [r.run for r in reports])
    curves = [(r, d) for r, d, run in zip(reports, run_dirs, runs) if not explore.is_explore(run)]
    figures = [render.learning_curve(r, (out or d / "report") / f"{stems[r.run]}-learning-curve.png")
               for r, d in each(curves, "drawing the learning curves")]
    figures += [explore.figure(run, (out or Path(run.path) / "report") / f"{stems[run.path]}-explore.png",
                               render.score_label(report.score_unit, "score (mean ± std)"))
                for run, report in each([(run, r) for run, r in zip(runs, reports) if explore.has_points(run)],
                                        "drawing the explore plots")]
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        for suffix, make in texts.items():
            (out / f"report.{suffix}").write_text(make(reports))
    for name, (module, paper) in papers.items():
        folder = out if out is not None else _common_parent(run_dirs) / "report"
        folder.mkdir(parents=True, exist_ok=True)  # a paper's tables may come without a figure
        with working(f"drawing the {name} paper's figures"):
            figures += module.figures(paper, folder)
        for file, text in {**module.csv_files(paper), f"{name}.md": module.markdown(paper)}.items():
            (folder / file).write_text(text)
    typer.echo("figures: " + ", ".join(str(f) for f in figures), err=True)


def _raw_report(run_dirs: list[Path], trial: int, out: Path | None) -> None:
    from gaitctl.core.errors import InputError
    from gaitctl.report import raw as raw_report
    from gaitctl.report.run import load_run

    if len(run_dirs) != 1:
        raise InputError(f"--raw {trial} reads one run, but {len(run_dirs)} were given: "
                         + ", ".join(map(str, run_dirs)))
    found = raw_report.extract(load_run(run_dirs[0]), trial)
    typer.echo(raw_report.summary(found))
    figures = raw_report.figures(found, out or run_dirs[0] / "report")
    if figures:
        typer.echo("figures: " + ", ".join(str(f) for f in figures), err=True)


def _compare(run_dirs: list[Path], format: Format, out: Path | None, at: list[int]) -> None:
    from gaitctl.apps.campaign.report import members_of
    from gaitctl.report import comparison_render
    from gaitctl.report.comparison import comparable, compare

    comparison = compare(*comparable(members_of(run_dirs), at))
    if format is Format.json:
        typer.echo(json.dumps(comparison.as_json(), indent=2))
    else:
        sys.stdout.write(comparison_render.ranks_csv(comparison) if format is Format.csv
                         else comparison_render.markdown(comparison))
    written = comparison_render.write(comparison, out or _common_parent(run_dirs) / "report")
    typer.echo("written: " + ", ".join(str(f) for f in written), err=True)


def _common_parent(paths: list[Path]) -> Path:
    """The folder holding every run, written as the runs were: relative when they all were."""
    import os
    parent = os.path.commonpath([os.path.abspath(p) for p in paths])
    return Path(parent if any(p.is_absolute() for p in paths) else os.path.relpath(parent))
