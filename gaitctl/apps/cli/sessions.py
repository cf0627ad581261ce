"""gaitctl session run | install | list | uninstall."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from gaitctl.core.errors import InputError

from .app import session_app
from .common import Force, Quiet, errors_to_exit_codes, say_warnings


@session_app.command("run")
@errors_to_exit_codes
def session_run(
    file: Annotated[Path, typer.Argument(metavar="SESSION", help="Session YAML file.")],
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Print the plan; touch nothing.")] = False,
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Run a session's queue on its rig, inside its window.

    Unfinished runs are resumed first, then the rest are run. Exit 0: nothing needs attention; 1: a run failed or is paused; 75: the rig is busy."""
    import datetime as dt

    from gaitctl.apps.session.execute import run_session
    from gaitctl.apps.session.model import load_session
    from gaitctl.apps.session.plan import describe

    session = load_session(file)
    say_warnings(*session.experiments)
    if dry_run:
        typer.echo("\n".join(describe(session, dt.datetime.now(), force)))
        return
    raise typer.Exit(run_session(session, quiet=quiet, force=force).exit_code)


@session_app.command("install")
@errors_to_exit_codes
def session_install(
    file: Annotated[Path, typer.Argument(metavar="SESSION", help="Session YAML file.")],
    cron: Annotated[str, typer.Option("--cron", help='Cron schedule, e.g. "0 22 * * *".')],
    print_only: Annotated[bool, typer.Option("--print", help="Show the crontab entry; install nothing.")] = False,
) -> None:
    """Install a crontab entry that runs the session on a schedule."""
    from gaitctl.apps.session import cron as crontab
    from gaitctl.apps.session.model import load_session

    session = load_session(file)
    if print_only:
        typer.echo(crontab.entry(session, cron))
        return
    typer.echo(f"installed: {crontab.install(session, cron)}")


@session_app.command("list")
@errors_to_exit_codes
def session_list() -> None:
    """List installed sessions, their next run and last outcome."""
    from gaitctl.apps.session import cron as crontab

    entries = crontab.installed()
    if not entries:
        typer.echo("no sessions installed")
    for e in entries:
        typer.echo(f"{e.name}: '{e.schedule}', next {e.next_run:%Y-%m-%d %H:%M}, last: {e.last_outcome}")


@session_app.command("uninstall")
@errors_to_exit_codes
def session_uninstall(name: Annotated[str, typer.Argument(metavar="NAME", help="Session name.")]) -> None:
    """Remove a session's crontab entry."""
    from gaitctl.apps.session import cron as crontab

    removed = crontab.uninstall(name)
    if not removed:
        raise InputError(f"no installed session named {name!r}; see gaitctl session list")
    typer.echo(f"removed {removed} entr{'y' if removed == 1 else 'ies'} of {name}")


