"""Commands that run recipes: run, resume, explore-dimensions; and validate, schema."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Optional

import typer

from gaitctl.core.errors import InputError

from .app import app
from .common import Force, Quiet, errors_to_exit_codes, folder_option, run_experiment, say_warnings, seconds_option

Sets = Annotated[Optional[list[str]], typer.Option("--set", metavar="PATH=VALUE",
                                                   help="Override a recipe value: dotted.path=YAML (repeatable), "
                                                        "e.g. optimiser.xi=0.05")]


@app.command()
@errors_to_exit_codes
def run(
    recipe: Annotated[Path, typer.Argument(metavar="RECIPE", help="Recipe YAML file.")],
    output: Annotated[Optional[Path], typer.Option("--output", "-o", help="Run directory (default: the recipe's `output`).")] = None,
    seed: Annotated[Optional[int], typer.Option(help="Override the recipe's seed.")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the run in the directory if there is one.")] = False,
    force: Force = False,
    quiet: Quiet = False,
    rig_wait: Annotated[float, typer.Option("--rig-wait", help="Seconds to wait for a rig in use.")] = 0.0,
    sets: Sets = None,
) -> None:
    """Run a recipe until its budget is spent.

    Ask the optimiser, run the robot, measure, tell, log; trial after trial."""
    from gaitctl.core.recipe import load_recipe, run_dir_for

    folder_option(output, "--output")
    seconds_option(rig_wait, "--rig-wait")
    overrides, origins = _overrides(sets)
    if seed is not None:
        overrides["seed"], origins["seed"] = seed, f"--seed {seed}"
    experiment = load_recipe(recipe, overrides, origins)
    say_warnings(experiment)
    if output is None and resume and any(f in experiment.recipe.output for f in ("{date}", "{time}")):
        raise InputError(f"{recipe}: output {experiment.recipe.output!r} names a new directory each time; "
                         "pass --output RUN_DIR to resume")
    from gaitctl.runs.progress import observer_for
    from gaitctl.runs.runner import run_prerequisites

    run_prerequisites(experiment, lambda: observer_for(quiet), announce=None if quiet else typer.echo, rig_wait=rig_wait)
    run_experiment(experiment, output or run_dir_for(experiment.recipe), resume=resume, force=force, quiet=quiet,
         rig_wait=rig_wait)


@app.command()
@errors_to_exit_codes
def resume(
    run_dir: Annotated[Path, typer.Argument(metavar="RUN_DIR", help="Run directory to continue.")],
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Continue an interrupted run.

    The recipe is the one recorded in the run's log."""
    from gaitctl.core.recipe import experiment_from
    from gaitctl.core.yamlsource import Document
    from gaitctl.runs.log import LOG_NAME, RunLock
    from gaitctl.runs.state import read_state

    log_path = run_dir / LOG_NAME
    no_run = InputError(f"{run_dir}: no run log with a valid header here; start it with gaitctl run RECIPE "
                        f"--output {run_dir} --resume")
    if not log_path.is_file():
        raise no_run
    lock = RunLock(run_dir)  # before the log is read: a busy run is refused at once, however long its log
    try:
        state = read_state(run_dir, intact=True).state
        if state.header is None:
            raise no_run
        experiment = experiment_from(Document(str(log_path), state.recipe), logged=True)
        say_warnings(experiment)
    except BaseException:
        lock.release()
        raise
    run_experiment(experiment, run_dir, resume=True, force=force, quiet=quiet, lock=lock)


@app.command()
@errors_to_exit_codes
def repair(
    run_dir: Annotated[Path, typer.Argument(metavar="RUN_DIR", help="Run directory whose log is damaged.")],
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Say what would be kept and taken out; change nothing.")] = False,
) -> None:
    """Keep every valid record of a damaged log.

    The damaged lines go to quarantine/; then resume the run."""
    from gaitctl.runs.repair import repair as repair_log

    result = repair_log(run_dir, dry_run=dry_run)
    typer.echo("\n".join(result.summary(run_dir)))
    if result.needed:
        typer.echo(f"dry run: nothing changed; repair with: gaitctl repair {run_dir}" if dry_run else
                   f"repaired; the log as it was and the lines taken out are in {run_dir}/quarantine/\n"
                   f"resume with: gaitctl resume {run_dir}")


@app.command()
@errors_to_exit_codes
def validate(recipes: Annotated[list[Path], typer.Argument(metavar="RECIPE", help="Recipe YAML files.")],
             sets: Sets = None) -> None:
    """Check recipes and summarise each.

    The summary: dimensions, constraints, grid size, the components' options in use (defaults
    filled in), budget; with --set, of each recipe as `run --set` would run it."""
    from gaitctl.core.recipe import load_recipe

    overrides, origins = _overrides(sets)
    problems = []
    for path in recipes:
        try:
            experiment = load_recipe(path, overrides, origins)
            summary = _summary(experiment)  # reads the recipes of the runs it needs: they may be bad too
        except InputError as exc:
            problems.extend(exc.problems)
            continue
        say_warnings(experiment)
        typer.echo(summary)
    if problems:
        raise InputError(problems)


def _summary(experiment) -> str:
    from gaitctl.core.space import Choices, Continuous

    recipe, space = experiment.recipe, experiment.space
    lines = [f"{experiment.source}: ok", f"  {recipe.name}: {recipe.optimiser.kind} on robot {recipe.robot.kind}, "
             f"tracker {recipe.tracker.kind}, seed {recipe.seed}"]
    for name, dim in space.dimensions.items():
        if dim.is_discrete:
            values = dim.values()
            if len(values) == 1:
                shape = f"fixed at {_number(values[0])}"
            elif isinstance(dim, Choices):  # choices need not be ordered: each one is named
                shape = _listed(values)
            else:
                shape = f"{len(values)} values, {_number(values[0])} .. {_number(values[-1])}"
            extra = getattr(dim, "extra_values", [])
            shape += f" (also off-grid {', '.join(map(_number, extra))})" if extra else ""
        elif isinstance(dim, Continuous):
            shape = f"continuous {dim.low:g} .. {dim.high:g}"
        else:
            shape = "structured (built by the optimiser)"
        lines.append(f"  - {space.label(name)}: {shape}")
    for constraint in space.constraints:
        lines.append(f"  constraint: {constraint.text}")
    if space.is_discrete and space.enumeration_problem() and space.constraints:
        lines.append(f"  parameter sets: {space.grid_total():,} before constraints (too many to count after)")
    elif space.is_discrete:
        lines.append(f"  parameter sets: {space.grid_size():,}")
    lines += _options(experiment)
    budget = recipe.budget
    clock = f", at most {budget.wall_clock:g} s" if budget.wall_clock else ""
    lines.append(f"  budget: {_count(budget.trials, 'trial')} x {_count(recipe.measure.repeats, 'repeat')}{clock}; "
                 f"confirm {_count(recipe.confirm.repeats, 'repeat')}")
    return "\n".join(lines + _prerequisites(experiment))


def _options(experiment) -> list[str]:
    """Each component's options as the run will use them, defaults filled in (what a recipe
    leaves out is as much the run as what it sets), as one YAML flow mapping wrapped."""
    import textwrap

    import yaml

    lines = []
    for name in ("robot", "tracker", "optimiser"):
        part = getattr(experiment, name)
        options = part.cls.options_in_use(part.config)
        if not options:
            continue
        text = yaml.safe_dump(options, default_flow_style=True, sort_keys=False, width=float("inf")).strip()
        glued = text[1:-1].replace(": ", ":\u00a0")  # a line breaks between options, never inside one
        lines += [line.replace("\u00a0", " ") for line in textwrap.wrap(
            f"{name} {part.kind}: {glued}", width=100, initial_indent="  ", subsequent_indent="      ",
            break_on_hyphens=False)]
    return lines


def _prerequisites(experiment) -> list[str]:
    """What `run` makes first: each run the recipe reads that is not complete, and its recipe."""
    from gaitctl.runs.identity import is_complete
    from gaitctl.runs.runner import prerequisite

    lines = []
    for run_dir, recipe in experiment.prerequisites():
        needed, state = prerequisite(experiment, run_dir, recipe)
        if is_complete(state, needed):
            lines.append(f"  reads {run_dir} (complete)")
            continue
        done = f", {len(state.final)} done" if state.final else ""
        lines.append(f"  needs {run_dir}, made first by {recipe} ({_count(needed.recipe.budget.trials, 'trial')}{done})")
    return lines


def _number(value) -> str:
    """A grid value as the recipe would write it: 20, not 20.0."""
    return f"{value:g}" if isinstance(value, float) else str(value)


def _listed(values: list, most: int = 8) -> str:
    """Every value, or when there are more than `most` the first and last few and the count."""
    shown = [_number(v) for v in values]
    if len(shown) <= most:
        return ", ".join(shown)
    return ", ".join([*shown[:most - 2], "...", shown[-1]]) + f" ({len(values)} values)"


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


@app.command("explore-dimensions")
@errors_to_exit_codes
def explore_dimensions(
    recipe: Annotated[Path, typer.Argument(metavar="RECIPE", help="Recipe whose robot, tracker and space to explore.")],
    around: Annotated[str, typer.Option(help='Centre: "name=value,..." (others at the middle) or best-of:RUN_DIR.')],
    points: Annotated[int, typer.Option(help="Values per dimension.")] = 11,
    repeats: Annotated[int, typer.Option(help="Measurements of each point, to see the noise.")] = 2,
    dimensions: Annotated[Optional[str], typer.Option(help="Comma-separated dimensions to vary (default: all).")] = None,
    output: Annotated[Optional[Path], typer.Option("--output", "-o", help="Run directory (default: the recipe's, + -explore).")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the sweep in the directory if there is one.")] = False,
    quiet: Quiet = False,
) -> None:
    """Vary each dimension on its own around a centre.

    Each point is repeated; the run directory is a normal one, whose report plots mean ± std
    against each dimension."""
    from gaitctl.bo.priors import best_parameters
    from gaitctl.core.recipe import experiment_from, load_recipe, run_dir_for
    from gaitctl.core.yamlsource import load_yaml
    from gaitctl.optimisers.explore import sweep_points

    folder_option(output, "--output")
    base = load_recipe(recipe)
    centre = best_parameters([around.removeprefix("best-of:")]) if around.startswith("best-of:") else _assignments(around)
    doc = load_yaml(recipe, "recipe (YAML)")
    doc.data.update(optimiser={"kind": "explore"}, confirm={"repeats": 0}, budget={"trials": 1})
    doc.override(("optimiser", "centre"), centre, f"--around {around}")
    doc.override(("optimiser", "points"), points, f"--points {points}")
    if dimensions:
        doc.override(("optimiser", "dimensions"), dimensions.split(","), f"--dimensions {dimensions}")
    doc.override(("measure", "repeats"), repeats, f"--repeats {repeats}")
    doc.data["output"] = str(output or f"{run_dir_for(base.recipe)}-explore")
    probe = experiment_from(doc)  # checks the centre and the dimensions, naming the option that set them
    doc.data["budget"] = {"trials": max(1, len(sweep_points(probe.space, probe.optimiser.config, probe.recipe.seed)))}
    experiment = experiment_from(doc)
    say_warnings(experiment)
    run_experiment(experiment, Path(experiment.recipe.output), resume=resume, force=False, quiet=quiet)


def _overrides(sets: list[str] | None) -> tuple[dict[str, object], dict[str, str]]:
    """The --set options as load_recipe's overrides, each with the option that set it."""
    overrides, origins = {}, {}
    for text in sets or []:
        key, overrides[key] = _assignment(text)
        origins[key] = f"--set {text}"
    return overrides, origins


def _assignment(text: str) -> tuple[str, object]:
    """One --set: a dotted path and a value read as YAML, as safely as a recipe is."""
    from gaitctl.core.yamlsource import load_text

    path, equals, value = text.partition("=")
    if not equals or not all(part.strip() for part in path.split(".")):
        raise InputError(f"--set {text}: expected dotted.path=value, e.g. optimiser.xi=0.05")
    if not value.strip():
        return path.strip(), None
    try:
        return path.strip(), load_text(value, f"--set {text}").data
    except InputError as exc:  # the option names the place; a line and column of one value add nothing
        raise InputError([replace(p, line=None, column=None) for p in exc.problems]) from None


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
    """Print the recipe JSON Schema.

    For editors that validate YAML."""
    from gaitctl.core.recipe import json_schema

    left_out: list[str] = []
    text = json.dumps(json_schema(left_out), indent=2)
    for problem in left_out:
        typer.echo(f"warning: left out of the schema: {problem}", err=True)
    typer.echo(text)


