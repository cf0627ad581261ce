"""The gaitctl command line. Commands are thin: they parse, call the library, and turn its
errors into messages and exit codes (0 ok, 1 runtime failure, 2 bad input, 75 busy,
130 interrupted, 143 terminated). `--debug` shows the traceback behind an error."""

from __future__ import annotations

import functools
import json
import sys
import traceback
from enum import Enum
from pathlib import Path
from typing import Annotated, Callable, Optional

import typer

from .errors import EXIT_FAILURE, GaitctlError, InputError

app = typer.Typer(name="gaitctl", no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  help="Learn gait controllers on robots and their simulators, from YAML recipes.")
import_app = typer.Typer(no_args_is_help=True, help="Turn measurements made elsewhere into run directories.")
app.add_typer(import_app, name="import")
session_app = typer.Typer(no_args_is_help=True, help="Unattended sessions: a queue of recipes on one rig, in a "
                                                     "time window, from cron.")
app.add_typer(session_app, name="session")

_state = {"debug": False}
_MAX_PROBLEMS = 20


def _fail(message: str, code: int) -> typer.Exit:
    typer.echo(message, err=True)
    return typer.Exit(code)


def _errors_to_exit_codes(command: Callable) -> Callable:
    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except GaitctlError as exc:
            if _state["debug"]:
                traceback.print_exc()
            raise _fail(_describe(exc), exc.exit_code) from None
        except (typer.Exit, typer.Abort, KeyboardInterrupt):
            raise
        except Exception as exc:  # noqa: BLE001 - the one place unexpected errors become messages
            if _state["debug"]:
                traceback.print_exc()
                raise _fail(f"internal error: {type(exc).__name__}: {exc}", EXIT_FAILURE) from None
            raise _fail(f"internal error: {type(exc).__name__}: {exc}\n(run with --debug for the traceback)",
                        EXIT_FAILURE) from None
    return wrapper


def _describe(exc: GaitctlError) -> str:
    if isinstance(exc, InputError):
        lines = [f"error: {p}" for p in exc.problems[:_MAX_PROBLEMS]]
        if len(exc.problems) > _MAX_PROBLEMS:
            lines.append(f"... and {len(exc.problems) - _MAX_PROBLEMS} more problems")
        return "\n".join(lines)
    notes = "".join(f"\n  {note}" for note in getattr(exc, "__notes__", []))
    return f"error: {exc}{notes}"


def _version(value: bool) -> None:
    if value:
        from . import __version__
        typer.echo(f"gaitctl {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks behind errors.")] = False,
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Show the version and exit.")] = False,
) -> None:
    _state["debug"] = debug


Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")]
Force = Annotated[bool, typer.Option("--force", help="Resume even though the recipe changed (logged).")]


@app.command()
@_errors_to_exit_codes
def run(
    recipe: Annotated[Path, typer.Argument(help="Recipe YAML file.")],
    output: Annotated[Optional[Path], typer.Option("--output", "-o", help="Run directory (default: the recipe's `output`).")] = None,
    seed: Annotated[Optional[int], typer.Option(help="Override the recipe's seed.")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the run in the directory if there is one.")] = False,
    force: Force = False,
    quiet: Quiet = False,
    rig_wait: Annotated[float, typer.Option("--rig-wait", help="Seconds to wait for a rig in use.")] = 0.0,
    sets: Annotated[Optional[list[str]], typer.Option("--set", help="Override a recipe value: dotted.path=YAML "
                                                                     "(repeatable), e.g. optimiser.xi=0.05")] = None,
) -> None:
    """Run a recipe: ask, run the robot, measure, tell, log; until the budget is spent."""
    from .recipe import load_recipe, run_dir_for

    overrides = dict(_assignment(text) for text in sets or [])
    if seed is not None:
        overrides["seed"] = seed
    experiment = load_recipe(recipe, overrides)
    if output is None and resume and any(f in experiment.recipe.output for f in ("{date}", "{time}")):
        raise InputError(f"{recipe}: output {experiment.recipe.output!r} names a new directory each time; "
                         "pass --output RUN_DIR to resume")
    from .progress import observer_for
    from .runner import run_prerequisites

    run_prerequisites(experiment, lambda: observer_for(quiet), announce=None if quiet else typer.echo, rig_wait=rig_wait)
    _run(experiment, output or run_dir_for(experiment.recipe), resume=resume, force=force, quiet=quiet,
         rig_wait=rig_wait)


@app.command()
@_errors_to_exit_codes
def resume(
    run_dir: Annotated[Path, typer.Argument(help="Run directory to continue.")],
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Continue an interrupted run with the recipe recorded in its log."""
    from .recipe import experiment_from
    from .runlog import LOG_NAME, read_log
    from .runstate import RunState
    from .yamlsource import Document

    log_path = run_dir / LOG_NAME
    state = RunState.from_records(read_log(log_path).records)
    if state.header is None:
        raise InputError(f"{run_dir}: no run log with a valid header here; start it with gaitctl run RECIPE "
                         f"--output {run_dir} --resume")
    _run(experiment_from(Document(str(log_path), state.recipe)), run_dir, resume=True, force=force, quiet=quiet)


def _run(experiment, run_dir: Path, *, resume: bool, force: bool, quiet: bool, rig_wait: float = 0.0) -> None:
    from .progress import observer_for
    from .runner import run as run_experiment

    result = run_experiment(experiment, run_dir, resume=resume, force=force, observer=observer_for(quiet),
                            rig_wait=rig_wait)
    if result.status == "paused":
        typer.echo(f"paused: {result.reason}\nresume with: gaitctl resume {run_dir}", err=True)
    elif not quiet:
        typer.echo(f"{result.status}: {result.reason}\nreport with: gaitctl report {run_dir}")
    raise typer.Exit(result.exit_code)


@app.command()
@_errors_to_exit_codes
def validate(recipes: Annotated[list[Path], typer.Argument(help="Recipe YAML files.")]) -> None:
    """Check recipes and summarise each: dimensions, constraints, grid size, budget."""
    from .recipe import load_recipe

    problems = []
    for path in recipes:
        try:
            experiment = load_recipe(path)
        except InputError as exc:
            problems.extend(exc.problems)
            continue
        typer.echo(_summary(experiment))
    if problems:
        raise InputError(problems)


def _summary(experiment) -> str:
    from .space import Continuous

    recipe, space = experiment.recipe, experiment.space
    lines = [f"{experiment.source}: ok", f"  {recipe.name}: {recipe.optimiser.kind} on robot {recipe.robot.kind}, "
             f"tracker {recipe.tracker.kind}, seed {recipe.seed}"]
    for name, dim in space.dimensions.items():
        if dim.is_discrete:
            values = dim.values()
            shape = f"{len(values)} values, {values[0]} .. {values[-1]}" if len(values) > 1 else f"fixed at {values[0]}"
            extra = getattr(dim, "extra_values", [])
            shape += f" (also off-grid {', '.join(map(str, extra))})" if extra else ""
        elif isinstance(dim, Continuous):
            shape = f"continuous {dim.low:g} .. {dim.high:g}"
        else:
            shape = "structured (built by the optimiser)"
        lines.append(f"  - {space.label(name)}: {shape}")
    for constraint in space.constraints:
        lines.append(f"  constraint: {constraint.text}")
    if space.is_discrete:
        lines.append(f"  parameter sets: {space.grid_size():,}")
    budget = recipe.budget
    clock = f", at most {budget.wall_clock:g} s" if budget.wall_clock else ""
    lines.append(f"  budget: {budget.trials} trials x {recipe.measure.repeats} repeats{clock}; "
                 f"confirm {recipe.confirm.repeats} repeats")
    return "\n".join(lines)


@app.command("explore-dimensions")
@_errors_to_exit_codes
def explore_dimensions(
    recipe: Annotated[Path, typer.Argument(help="Recipe whose robot, tracker and space to explore.")],
    around: Annotated[str, typer.Option(help='Centre: "name=value,..." (others at the middle) or best-of:RUN_DIR.')],
    points: Annotated[int, typer.Option(help="Values per dimension.")] = 11,
    repeats: Annotated[int, typer.Option(help="Measurements of each point, to see the noise.")] = 2,
    dimensions: Annotated[Optional[str], typer.Option(help="Comma-separated dimensions to vary (default: all).")] = None,
    output: Annotated[Optional[Path], typer.Option("--output", "-o", help="Run directory (default: the recipe's, + -explore).")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the sweep in the directory if there is one.")] = False,
    quiet: Quiet = False,
) -> None:
    """Vary each dimension on its own around a centre, repeating each point; a normal run
    directory whose report plots mean ± std against each dimension."""
    from .optimisers.explore import sweep_points
    from .optimisers.priors import best_parameters
    from .recipe import experiment_from, load_recipe, run_dir_for
    from .yamlsource import load_yaml

    base = load_recipe(recipe)
    centre = best_parameters([around.removeprefix("best-of:")]) if around.startswith("best-of:") else _assignments(around)
    doc = load_yaml(recipe, "recipe (YAML)")
    doc.data.update(optimiser={"kind": "explore", "centre": centre, "points": points,
                               "dimensions": dimensions.split(",") if dimensions else None},
                    confirm={"repeats": 0}, measure={**doc.data.get("measure", {}), "repeats": repeats},
                    budget={"trials": 1}, output=str(output or f"{run_dir_for(base.recipe)}-explore"))
    probe = experiment_from(doc)  # checks the centre and the dimensions, with file and line
    doc.data["budget"] = {"trials": max(1, len(sweep_points(probe.space, probe.optimiser.config, probe.recipe.seed)))}
    experiment = experiment_from(doc)
    _run(experiment, Path(experiment.recipe.output), resume=resume, force=False, quiet=quiet)


def _assignment(text: str) -> tuple[str, object]:
    """One --set: a dotted path and a value read as YAML (safely)."""
    import yaml

    path, equals, value = text.partition("=")
    if not equals or not path.strip():
        raise InputError(f"--set {text!r}: expected dotted.path=value, e.g. optimiser.xi=0.05")
    try:
        return path.strip(), yaml.safe_load(value)
    except yaml.YAMLError as exc:
        raise InputError(f"--set {text!r}: the value is not valid YAML ({exc})") from None


def _assignments(text: str) -> dict:
    values = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, equals, value = part.partition("=")
        if not equals:
            raise InputError(f"--around {text!r}: expected name=value pairs such as B_max=10,f=11")
        try:
            values[name.strip()] = int(value) if value.strip().lstrip("-").isdigit() else float(value)
        except ValueError:
            values[name.strip()] = value.strip()
    return values


@app.command()
def schema() -> None:
    """Print the recipe JSON Schema (for editors that validate YAML)."""
    from .recipe import json_schema

    typer.echo(json.dumps(json_schema(), indent=2))


class Format(str, Enum):
    table = "table"
    md = "md"
    csv = "csv"
    json = "json"


@app.command()
@_errors_to_exit_codes
def report(
    paths: Annotated[list[Path], typer.Argument(help="Run directories, or folders holding run directories.")],
    format: Annotated[Format, typer.Option("--format", "-f", help="Output format.")] = Format.table,
    out: Annotated[Optional[Path], typer.Option(help="Write tables and figures here (default: RUN_DIR/report/, "
                                                     "and report/ beside the runs for paper figures).")] = None,
) -> None:
    """Summarise runs: best parameters, confirmation, learning curves; the papers' tables and
    figures when the runs are a paper's."""
    from .optimisers.priors import read_run
    from .report import explore, extract, find_runs, millirobot, quadratot, render

    run_dirs = [d for p in paths for d in find_runs(p)]
    reports = [extract(d) for d in run_dirs]
    for r in reports:
        if r.damaged:
            typer.echo(f"warning: {r.run}: log ends in a damaged record ({r.damaged}); reported up to it", err=True)
    papers = {module.__name__.rsplit(".", 1)[-1]: (module, module.extract(run_dirs)) for module in (millirobot, quadratot)}
    papers = {name: pair for name, pair in papers.items() if pair[1] is not None}
    explored = [run for run in map(read_run, run_dirs) if explore.is_explore(run)]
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
        console.print(render.rich_table(reports))
        for module, paper in papers.values():
            console.print(Markdown(module.markdown(paper)))
    else:
        sys.stdout.write(texts[format.value](reports))
        if format is Format.md:
            for module, paper in papers.values():
                sys.stdout.write("\n" + module.markdown(paper))
    figures = [render.learning_curve(r, (out or d / "report") / f"{r.name}-{d.name}-learning-curve.png")
               for r, d in zip(reports, run_dirs)]
    figures += [explore.figure(run, (out or Path(run.path) / "report") / f"{run.recipe['name']}-explore.png")
                for run in explored]
    if out is not None:
        for suffix, make in texts.items():
            (out / f"report.{suffix}").write_text(make(reports))
    for name, (module, paper) in papers.items():
        folder = out if out is not None else _common_parent(run_dirs) / "report"
        figures += module.figures(paper, folder)
        for file, text in {**module.csv_files(paper), f"{name}.md": module.markdown(paper)}.items():
            (folder / file).write_text(text)
    typer.echo("figures: " + ", ".join(str(f) for f in figures), err=True)


def _common_parent(paths: list[Path]) -> Path:
    import os
    return Path(os.path.commonpath([p.resolve() for p in paths]))


@import_app.command("csv")
@_errors_to_exit_codes
def import_csv(
    file: Annotated[Path, typer.Argument(help="CSV table: parameter columns and score.")],
    recipe: Annotated[Path, typer.Option(help="Recipe whose space and measure the table follows.")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Run directory to create.")],
    skip_bad: Annotated[bool, typer.Option("--skip-bad", help="Import the good rows; list the bad ones.")] = False,
) -> None:
    """Import a table of past measurements as a run."""
    from .importers.csv_table import import_csv as run_import
    from .recipe import load_recipe

    result = run_import(file, load_recipe(recipe), output, skip_bad=skip_bad)
    for problem in result.skipped:
        typer.echo(f"skipped: {problem}", err=True)
    typer.echo(f"imported {result.rows} rows as {result.trials} trials into {result.run_dir}")


@import_app.command("quadratot")
@_errors_to_exit_codes
def import_quadratot(
    logs: Annotated[list[Path], typer.Argument(help="log_<strategy>_<vector>.txt files of the QuadraTot robot.")],
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for the runs (one per log).")],
) -> None:
    """Import the original QuadraTot logs as runs; quirks are accepted with warnings."""
    from .importers.quadratot_logs import import_logs

    for imported in import_logs(logs, output):
        for warning in imported.warnings:
            typer.echo(f"warning: {warning}", err=True)
        typer.echo(f"imported {imported.trials} trials into {imported.run_dir}")


@session_app.command("run")
@_errors_to_exit_codes
def session_run(
    file: Annotated[Path, typer.Argument(help="Session YAML file.")],
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Print the plan; touch nothing.")] = False,
    quiet: Quiet = False,
) -> None:
    """Run a session's queue on its rig: resume unfinished runs, then the rest, inside the window.
    Exit 0: nothing needs attention; 1: a run failed or is paused; 75: the rig is busy."""
    import datetime as dt

    from .session.execute import run_session
    from .session.model import load_session
    from .session.plan import describe

    session = load_session(file)
    if dry_run:
        typer.echo("\n".join(describe(session, dt.datetime.now())))
        return
    raise typer.Exit(run_session(session, quiet=quiet).exit_code)


@session_app.command("install")
@_errors_to_exit_codes
def session_install(
    file: Annotated[Path, typer.Argument(help="Session YAML file.")],
    cron: Annotated[str, typer.Option("--cron", help='Cron schedule, e.g. "0 22 * * *".')],
    print_only: Annotated[bool, typer.Option("--print", help="Show the crontab entry; install nothing.")] = False,
) -> None:
    """Install a crontab entry that runs the session on a schedule."""
    from .session import cron as crontab
    from .session.model import load_session

    session = load_session(file)
    if print_only:
        typer.echo(crontab.entry(session, cron))
        return
    typer.echo(f"installed: {crontab.install(session, cron)}")


@session_app.command("list")
@_errors_to_exit_codes
def session_list() -> None:
    """Installed sessions with their next run time and last outcome."""
    from .session import cron as crontab

    entries = crontab.installed()
    if not entries:
        typer.echo("no sessions installed")
    for e in entries:
        typer.echo(f"{e.name}: '{e.schedule}', next {e.next_run:%Y-%m-%d %H:%M}, last: {e.last_outcome}")


@session_app.command("uninstall")
@_errors_to_exit_codes
def session_uninstall(name: Annotated[str, typer.Argument(help="Session name.")]) -> None:
    """Remove a session's crontab entry."""
    from .session import cron as crontab

    removed = crontab.uninstall(name)
    if not removed:
        raise InputError(f"no installed session named {name!r}; see gaitctl session list")
    typer.echo(f"removed {removed} entr{'y' if removed == 1 else 'ies'} of {name}")


def main() -> None:
    app(prog_name="gaitctl")
