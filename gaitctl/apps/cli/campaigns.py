"""gaitctl campaign run | report."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Optional

import typer

from gaitctl.core.errors import InputError

from .app import campaign_app
from .common import At, Force, Quiet, errors_to_exit_codes, evaluations_at, folder_option, say_warnings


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
    cluster: Annotated[Optional[ClusterKind], typer.Option("--cluster", help="Run on a batch queue through "
                       "dask-jobqueue (shared file system), or `local` for the local pool whatever the file's "
                       "`cluster:` says.", rich_help_panel=QUEUE)] = None,
    queue: Annotated[Optional[str], typer.Option("--queue", "--partition", help="SLURM partition or PBS queue.",
                                                 rich_help_panel=QUEUE)] = None,
    account: Annotated[Optional[str], typer.Option("--account", help="Account the jobs are charged to.",
                                                   rich_help_panel=QUEUE)] = None,
    walltime: Annotated[Optional[str], typer.Option("--walltime", metavar="HH:MM:SS", help="Each job's time limit.",
                                                    rich_help_panel=QUEUE)] = None,
    cores: Annotated[Optional[int], typer.Option("--cores", help="Cores of each job: as many runs at once in it.",
                                                 rich_help_panel=QUEUE)] = None,
    memory: Annotated[Optional[str], typer.Option("--memory", metavar="SIZE", help="Memory of each job, e.g. 4GiB.",
                                                  rich_help_panel=QUEUE)] = None,
    jobs: Annotated[Optional[int], typer.Option("--jobs", help="Jobs to submit (default: enough for every run at "
                                                "once).", rich_help_panel=QUEUE)] = None,
    job_extra: Annotated[Optional[list[str]], typer.Option("--job-extra", metavar="DIRECTIVE", help="Another "
                         "#SBATCH / #PBS line, e.g. --job-extra=--qos=short; repeatable.", rich_help_panel=QUEUE)] = None,
    prologue: Annotated[Optional[list[str]], typer.Option("--prologue", metavar="LINE", help="A shell line run "
                        "before each worker starts, e.g. 'module load python'; repeatable.", rich_help_panel=QUEUE)] = None,
    interface: Annotated[Optional[str], typer.Option("--interface", help="Network interface the scheduler and the "
                                                     "workers talk over, e.g. ib0.", rich_help_panel=QUEUE)] = None,
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Run every run of a campaign that is not complete.

    Complete runs are skipped, killed ones resumed. Exit 0: every run complete; 1: a run did not complete; 130: interrupted.
    A queue option overrides the same field of the file's `cluster:` section."""
    from gaitctl.apps.campaign.execute import job_script, run_campaign
    from gaitctl.apps.campaign.expand import load_campaign
    from gaitctl.runs.identity import changes_in_brief, run_status
    from gaitctl.runs.state import read_state

    given = {"queue": queue, "account": account, "walltime": walltime, "cores": cores, "memory": memory,
             "jobs": jobs, "job_extra": job_extra or None, "prologue": prologue or None, "interface": interface}
    options = _queue_options(cluster, given)
    local = cluster is ClusterKind.local
    if scheduler is not None and (workers is not None or (cluster is not None and not local)):
        raise InputError("--scheduler names a running Dask cluster: drop --workers and --cluster")
    campaign = load_campaign(file, root, options, local or scheduler is not None)
    if campaign.spec.cluster is not None and workers is not None:
        raise InputError(f"--workers is for the local pool, but the campaign runs on {campaign.spec.cluster.kind} "
                         "(its cluster: section or --cluster); add --cluster local, or drop --workers")
    say_warnings(*(planned.experiment for planned in campaign.runs))
    if dry_run:
        if campaign.spec.cluster is not None:
            typer.echo(f"each {campaign.spec.cluster.kind} job runs:\n"
                       + job_script(campaign.spec.cluster, campaign.spec.name).rstrip("\n"))
        for planned in campaign.runs:
            status = run_status(planned.run_dir, planned.experiment)
            changed = "" if status != "changed" else (
                f": {changes_in_brief(read_state(planned.run_dir).state, planned.experiment)}; "
                + ("--force continues it (logged)" if force else "refused without --force"))
            typer.echo(f"{status:10} {planned.run_dir}  ({planned.experiment.recipe.optimiser.kind}, "
                       f"{planned.budget} trials){changed}")
        typer.echo(f"{len(campaign.runs)} runs; dry run: nothing written")
        return
    raise typer.Exit(run_campaign(campaign, workers=workers, scheduler=scheduler, force=force,
                                  say=(lambda line: None) if quiet else typer.echo))


QUEUE = "Batch queue (SLURM, PBS)"


class ClusterKind(str, Enum):
    slurm = "slurm"
    pbs = "pbs"
    local = "local"


def _queue_options(cluster: ClusterKind | None, given: dict) -> dict[str, tuple]:
    """The queue options given, as overrides of the file's `cluster:` section, each with the
    option that set it (a problem with its value names the option)."""
    flags = {"job_extra": "--job-extra", "prologue": "--prologue"}
    options = {key: (value, f"{flags.get(key, '--' + key)} {value}") for key, value in given.items()
               if value is not None}
    if cluster is ClusterKind.local and options:
        raise InputError(f"{' '.join(o for _, o in options.values())}: a batch queue's options, but --cluster local "
                         "runs the campaign in a local pool; drop them")
    if cluster is not None and cluster is not ClusterKind.local:
        options["kind"] = (cluster.value, f"--cluster {cluster.value}")
    return options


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

    folder_option(out, "--out")
    members, missing = members_of_campaign(root)
    found = members
    members, skipped = comparable(members, evaluations_at(at))
    if not members and at:  # a report of nothing would overwrite the last one: refused, nothing written
        budgets = ", ".join(str(b) for b in sorted({m.budget for m in found})) or "none"
        short = f"; {len(skipped)} unfinished short of it" if skipped else ""
        raise InputError(f"--at {at}: no run of {root} has {at} evaluations to compare (their budgets: "
                         f"{budgets}{short}); nothing was written")
    comparison = compare(members, missing + skipped)
    show = {"md": comparison_render.markdown, "csv": comparison_render.ranks_csv, "latex": comparison_render.latex}
    typer.echo(show[format.value](comparison), nl=False)
    written = comparison_render.write(comparison, out or root / "report")
    typer.echo("written: " + ", ".join(map(str, written)), err=True)
