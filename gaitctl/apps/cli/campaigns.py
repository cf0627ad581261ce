"""gaitctl campaign run | report."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from gaitctl.core.errors import InputError

from .app import campaign_app
from .common import At, Force, Quiet, errors_to_exit_codes, evaluations_at, say_warnings


@campaign_app.command("run")
@errors_to_exit_codes
def campaign_run(
    file: Annotated[Path, typer.Argument(metavar="CAMPAIGN", help="Campaign YAML file.")],
    root: Annotated[Optional[Path], typer.Option("--root", help="Folder of the runs (default: the file's `root`).")] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="List the runs and their state; write nothing.")] = False,
    workers: Annotated[Optional[int], typer.Option("--workers", min=1, help="Runs at a time in a local process pool "
                                                                            "(default: every core).")] = None,
    scheduler: Annotated[Optional[str], typer.Option("--scheduler", metavar="ADDRESS", help="Run on an existing Dask "
                                                     "cluster, e.g. tcp://HOST:8786 (shared file system).")] = None,
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Run every run of a campaign that is not complete.

    Complete runs are skipped, killed ones resumed. Exit 0: every run complete; 1: a run did not complete; 130: interrupted."""
    from gaitctl.apps.campaign.execute import run_campaign
    from gaitctl.apps.campaign.expand import load_campaign
    from gaitctl.runs.identity import changes_in_brief, run_status
    from gaitctl.runs.state import read_state

    if scheduler is not None and workers is not None:
        raise InputError("--workers is for the local pool; a Dask cluster has its own workers (drop one option)")
    campaign = load_campaign(file, root)
    say_warnings(*(planned.experiment for planned in campaign.runs))
    if dry_run:
        for planned in campaign.runs:
            status = run_status(planned.run_dir, planned.experiment)
            changed = "" if status != "changed" else (
                f": {changes_in_brief(read_state(planned.run_dir), planned.experiment)}; "
                + ("--force continues it (logged)" if force else "refused without --force"))
            typer.echo(f"{status:10} {planned.run_dir}  ({planned.experiment.recipe.optimiser.kind}, "
                       f"{planned.budget} trials){changed}")
        typer.echo(f"{len(campaign.runs)} runs; dry run: nothing written")
        return
    raise typer.Exit(run_campaign(campaign, workers=workers, scheduler=scheduler, force=force,
                                  say=(lambda line: None) if quiet else typer.echo))


class Format(str, Enum):
    md = "md"
    csv = "csv"
    latex = "latex"


@campaign_app.command("report")
@errors_to_exit_codes
def campaign_report(
    root: Annotated[Path, typer.Argument(metavar="ROOT", help="The campaign's folder of runs.")],
    format: Annotated[Format, typer.Option("--format", "-f", help="What to print.")] = Format.md,
    out: Annotated[Optional[Path], typer.Option(help="Write every table and figure here (default: ROOT/report/).")] = None,
    at: At = None,
) -> None:
    """Compare a campaign's optimisers per problem and budget.

    Over seeds: median and IQR of best so far,
    regret, P_LR, ranks and Mann-Whitney U tests; Markdown, CSV, LaTeX and PNG."""
    from gaitctl.apps.campaign.report import members_of_campaign
    from gaitctl.report import comparison_render
    from gaitctl.report.comparison import comparable, compare

    members, missing = members_of_campaign(root)
    members, skipped = comparable(members, evaluations_at(at))
    comparison = compare(members, missing + skipped)
    show = {"md": comparison_render.markdown, "csv": comparison_render.ranks_csv, "latex": comparison_render.latex}
    typer.echo(show[format.value](comparison), nl=False)
    written = comparison_render.write(comparison, out or root / "report")
    typer.echo("written: " + ", ".join(map(str, written)), err=True)
