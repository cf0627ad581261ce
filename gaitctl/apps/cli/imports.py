"""gaitctl import csv | quadratot."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from .app import import_app
from .common import errors_to_exit_codes


@import_app.command("csv")
@errors_to_exit_codes
def import_csv(
    file: Annotated[Path, typer.Argument(metavar="FILE", help="CSV table: parameter columns and score.")],
    recipe: Annotated[Path, typer.Option(help="Recipe whose space and measure the table follows.")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Run directory to create.")],
    skip_bad: Annotated[bool, typer.Option("--skip-bad", help="Import the good rows; list the bad ones.")] = False,
) -> None:
    """Import a table of past measurements as a run."""
    from gaitctl.apps.csv_import import import_csv as run_import
    from gaitctl.core.recipe import load_recipe

    result = run_import(file, load_recipe(recipe), output, skip_bad=skip_bad)
    for problem in result.skipped:
        typer.echo(f"skipped: {problem}", err=True)
    typer.echo(f"imported {result.rows} rows as {result.trials} trials into {result.run_dir}")


@import_app.command("quadratot")
@errors_to_exit_codes
def import_quadratot(
    logs: Annotated[list[Path], typer.Argument(metavar="LOG", help="log_<strategy>_<vector>.txt files of the QuadraTot robot.")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for the runs (one per log).")],
) -> None:
    """Import the original QuadraTot logs as runs.

    Their quirks are accepted, with warnings."""
    from gaitctl.systems.quadratot.logs import import_logs

    for imported in import_logs(logs, output):
        for warning in imported.warnings:
            typer.echo(f"warning: {warning}", err=True)
        typer.echo(f"imported {imported.trials} trials into {imported.run_dir}")


