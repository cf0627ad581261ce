"""Recipes: YAML files that name robot, tracker, space, optimiser and budget of one run.

Loading happens in two stages that report together, so a user sees every problem at once:
the structure is validated by the pydantic models below, then each `kind:` is resolved
through the registry and its options validated by the component's own `Config` model.
"""

from __future__ import annotations

import hashlib
import json
import re
import statistics
import string
from dataclasses import dataclass, field, replace
from datetime import datetime
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, WithJsonSchema, field_validator
from pydantic_core import to_jsonable_python

from . import extras, registry
from .errors import InputError, Problem
from .feasibility import room_problem
from .profiles import RigProfile, load_profile
from .space import ConstraintError, ParameterSpace, SpaceSpec
from .validation import Checks, coerced_problems, non_finite_problems, validation_problems
from .yamlsource import Document, load_yaml

_OUTPUT_FIELDS = {"name", "seed", "date", "time"}
_DURATION = re.compile(r"^\s*(?:(\d+(?:\.\d+)?)h)?\s*(?:(\d+(?:\.\d+)?)m)?\s*(?:(\d+(?:\.\d+)?)s)?\s*$")
_UNHASHED = ("output", "description", "raw")
_PARTS = ("robot", "tracker", "optimiser")
# Far beyond any experiment, so a slip of the keyboard is refused rather than run for ever.
MAX_TRIALS = 10_000_000
MAX_REPEATS = 1000
_AGGREGATE = {"mean": statistics.fmean, "median": statistics.median, "min": min, "max": max}


def hashed_fields(recipe: dict[str, Any]) -> dict[str, Any]:
    """The fields of a resolved recipe that decide what a run measures (its hash's part of the
    recipe): not where it is written, its description, whether raw data is kept or the
    components' `labels` (a score's unit)."""
    data = {k: v for k, v in recipe.items() if k not in _UNHASHED}
    for name in _PARTS:
        labels = _labels(name, data.get(name))
        if labels:
            data[name] = {k: v for k, v in data[name].items() if k not in labels}
    return data


def _labels(name: str, part: Any) -> frozenset[str]:
    try:
        return registry.resolve(name + "s", part["kind"]).labels
    except (LookupError, KeyError, TypeError):  # a kind gone since the run was logged: nothing to leave out
        return frozenset()


def recipe_hash(recipe: dict[str, Any], identity: dict[str, Any] | None = None) -> str:
    """The one hash of a run's identity: a resolved recipe's hashed fields, with its components'
    identities where any has one (absent otherwise, so that such recipes keep their hash)."""
    data = hashed_fields(recipe)
    if identity:
        data["identity"] = identity
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def parse_duration(value: Any) -> Any:
    """Seconds as a number, or text such as "90s", "30m", "2h" or "1h30m"."""
    if isinstance(value, str):
        match = _DURATION.match(value)
        if not match or not any(match.groups()):
            raise ValueError(f"expected a duration such as 90s, 30m, 2h or 1h30m, but got {value!r}")
        hours, minutes, seconds = (float(g) if g else 0.0 for g in match.groups())
        return hours * 3600 + minutes * 60 + seconds
    return value


Seconds = Annotated[float, BeforeValidator(parse_duration), Field(gt=0),
                    WithJsonSchema({"anyOf": [{"type": "number", "exclusiveMinimum": 0},
                                              {"type": "string", "pattern": _DURATION.pattern}]})]


class RawCapture(BaseModel):
    """The recipe's `raw:` section. Not part of the recipe's hash: what is kept of a run does
    not change what it measures, so a resumed run may keep more or less than before."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    capture: bool = Field(True, description="keep each repeat's raw series (coil duties, servo positions, "
                                            "tracker samples) as artifacts")
    max_rows: int = Field(20_000, ge=2, description="rows kept of one series; longer ones are thinned evenly "
                                                    "(20,000 rows of 7 columns is at most 1.1 MB per series)")


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ComponentSpec(BaseModel):
    """`kind:` plus the options that component's own Config validates."""

    model_config = ConfigDict(extra="allow", frozen=True)
    kind: str

    @property
    def options(self) -> dict[str, Any]:
        return dict(self.model_extra or {})


class Budget(_Section):
    trials: int = Field(ge=1, le=MAX_TRIALS, description="trials to finish (completed or abandoned)")
    wall_clock: Seconds | None = Field(None, description="stop starting trials after this long, summed over resumes")


class Measure(_Section):
    repeats: int = Field(1, ge=1, le=MAX_REPEATS, description="executions per trial")
    aggregate: Literal["mean", "median", "min", "max"] = "mean"
    max_retry: int = Field(2, ge=0, description="retries of a failed trial before it is abandoned")

    def combine(self, scores: list[float]) -> float:
        """The trial's score from its repeats' scores."""
        return float(_AGGREGATE[self.aggregate](scores))


class Confirm(_Section):
    repeats: int = Field(0, ge=0, le=MAX_REPEATS, description="re-measurements of the best parameters at the end")


class Recipe(_Section):
    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$", max_length=100)
    description: str = ""
    seed: int = Field(0, ge=0, lt=2**63)
    robot: ComponentSpec
    tracker: ComponentSpec = ComponentSpec(kind="sim")
    space: SpaceSpec
    optimiser: ComponentSpec
    budget: Budget
    measure: Measure = Measure()
    confirm: Confirm = Confirm()
    raw: RawCapture = RawCapture()
    output: str = Field("results/{name}/seed-{seed}", description="run directory; fields {name} {seed} {date} {time}")

    @field_validator("output")
    @classmethod
    def _known_fields(cls, output: str) -> str:
        try:
            fields = {f for _, f, _, _ in string.Formatter().parse(output) if f is not None}
        except ValueError as exc:
            raise ValueError(f"output is not a valid template: {exc}") from None
        if fields - _OUTPUT_FIELDS:
            raise ValueError(f"output may use fields {sorted(_OUTPUT_FIELDS)}, but got {sorted(fields - _OUTPUT_FIELDS)}")
        return output


@dataclass(frozen=True)
class Resolved:
    """A component class and its validated options."""

    kind: str
    cls: type
    config: BaseModel

    def as_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **self.config.model_dump(mode="json")}


@dataclass(frozen=True)
class Experiment:
    """A validated recipe with its space built and its components resolved."""

    recipe: Recipe
    source: str
    space: ParameterSpace
    robot: Resolved
    tracker: Resolved
    optimiser: Resolved
    warnings: tuple[Problem, ...] = ()  # the components' warnings, located as problems are
    document: Document | None = field(default=None, compare=False, repr=False)  # where each value was written

    def resolved(self) -> dict[str, Any]:
        """The recipe with every default filled in: what the run log's header records."""
        data = self.recipe.model_dump(mode="json", exclude={"robot", "tracker", "optimiser"})
        for name in ("robot", "tracker", "optimiser"):
            data[name] = getattr(self, name).as_dict()
        return data

    def hash(self) -> str:
        """Identity of what the run measures; output path, description and raw capture do not count, the
        components' identities (a simulator's code and data, a function robot's target source) do."""
        return recipe_hash(self.resolved(), self.identity())

    def identity(self) -> dict[str, dict[str, Any]]:
        """The components' identities that the hash holds: those that have one."""
        identity = {name: getattr(self, name).cls.identity(getattr(self, name).config) for name in _PARTS}
        return {name: found for name, found in identity.items() if found}

    def components(self) -> dict[str, dict[str, Any]]:
        """For the header: each component's kind, its plugin's distribution and version, identity."""
        out = {}
        for name in _PARTS:
            part: Resolved = getattr(self, name)
            out[name] = {"kind": part.kind, **registry.origin(name + "s", part.kind),
                         **part.cls.identity(part.config)}
        return out

    def rig(self) -> RigProfile | None:
        """The hardware profile of the rig the robot runs on, or None for a robot with no rig."""
        path = self.robot.cls.rig_profile(self.robot.config)
        return load_profile(path) if path else None

    def prerequisites(self) -> list[tuple[str, str]]:
        """(run directory, recipe) pairs that must hold complete runs before this one starts."""
        return [p for part in (self.robot, self.tracker, self.optimiser) for p in part.cls.prerequisites(part.config)]

    def prerequisite_problem(self, run_dir: str, recipe: str, message: str) -> Problem:
        """`message` located at the option that names the prerequisite {run: run_dir, recipe: recipe}."""
        doc = self.document
        path = _path_of(doc.data, {"run": run_dir, "recipe": recipe}) if doc is not None else None
        return doc.problem(path, message) if path is not None else Problem(self.source, message)

    def build(self, which: str, **kwargs: Any) -> Any:
        part: Resolved = getattr(self, which)
        return part.cls(part.config, **kwargs)


def load_recipe(path: str | Path, overrides: dict[str, Any] | None = None,
                origins: dict[str, str] | None = None) -> Experiment:
    """Load and validate a recipe file; InputError lists every problem with its line.

    `overrides` set values by dotted path, e.g. {"seed": 3, "optimiser.start_vector": "b"};
    a problem with one names its `origins` entry (default "--set path=value"), not a line.
    """
    doc = load_yaml(path, "recipe (YAML)")
    if not isinstance(doc.data, dict):
        raise InputError(doc.problem((), f"a recipe is a mapping of keys such as name, robot, space; found {type(doc.data).__name__}"))
    for key, value in (overrides or {}).items():
        doc.override(tuple(key.split(".")), value, (origins or {}).get(key) or f"--set {key}={json.dumps(value, default=str)}")
    return experiment_from(doc)


def experiment_from(doc: Document, logged: bool = False) -> Experiment:
    """Validate data already loaded: from a file, or (`logged`) a run log's header, whose
    recipe has every default written out and whose options that did not apply to the run are
    dropped (`logged_dropped`), not refused."""
    checks = Checks(doc)
    recipe = space = None
    parts: dict[str, Resolved | None] = dict.fromkeys(("robot", "tracker", "optimiser"))
    with checks.part():
        try:
            recipe = Recipe.model_validate(doc.data)
        except ValidationError as exc:
            checks.problems.extend(validation_problems(doc, exc, Recipe))
    with checks.part("space"):
        space = _space(doc, checks.problems)
    warnings: list[Problem] = []
    for name in parts:
        with checks.part(name):
            parts[name] = part = _component(doc, name, space, checks.problems, _rig_tracker(parts["robot"]), logged)
            if part is not None and space is not None:
                warnings += [doc.problem((name, *loc), message) for loc, message in part.cls.warnings(part.config, space)]
                warnings += [doc.problem((name, idle.option), idle.message)
                             for idle in part.cls.inapplicable(part.config) if not idle.refused]
    robot, tracker = parts["robot"], parts["tracker"]
    with checks.part("tracker"):
        if robot and tracker and getattr(tracker.cls, "needs_truth", False) and not robot.cls.has_truth(robot.config):
            checks.problems.append(doc.problem(("tracker", "kind"), f"tracker {tracker.kind!r} reads a simulator's "
                                               "ground truth, but this robot has none; choose a tracker that measures the rig"))
    if recipe is not None and parts["optimiser"] is not None and not logged:
        checks.problems.extend(_online_problems(doc, recipe, parts["optimiser"]))
    if None not in parts.values() and not logged:
        for name, part in parts.items():
            others = {n: (p.kind, p.config) for n, p in parts.items() if n != name}
            with checks.part(name):
                checks.problems.extend(doc.problem((name, *loc), _at_default(name, part.config, loc, message))
                                       for loc, message in part.cls.check_with(part.config, others))
    if recipe is not None:
        checks.problems.extend(non_finite_problems(doc, recipe.model_dump(exclude=set(parts))))
        if not logged:
            checks.problems.extend(coerced_problems(doc, {k: v for k, v in doc.data.items() if k not in parts}, recipe))
    for name, part in parts.items():
        if part is not None:
            checks.problems.extend(non_finite_problems(doc, part.config, (name,)))
            if not logged and isinstance(doc.data.get(name), dict):
                checks.problems.extend(coerced_problems(doc, doc.data[name], part.config, (name,)))
    checks.problems = [_kind_set_elsewhere(doc, p) for p in checks.problems]
    warnings = [_kind_set_elsewhere(doc, p) for p in warnings]
    checks.raise_any()
    if recipe is None or space is None or None in parts.values():
        raise InputError(doc.problem((), "is not a valid recipe"))  # every cause is reported above
    return Experiment(recipe, doc.path, space, parts["robot"], parts["tracker"], parts["optimiser"], tuple(warnings),
                      doc)


def optimiser_from(doc: Document, logged: bool = True) -> tuple[ParameterSpace, Resolved]:
    """Only the space and the optimiser of a recipe (by default a run log's): what rebuilding a
    run's model needs, without resolving its robot (a function robot's module may be gone)."""
    problems: list[Problem] = []
    space = _space(doc, problems) if isinstance(doc.data, dict) else None
    optimiser = _component(doc, "optimiser", space, problems, None, logged) if space is not None else None
    if problems:
        raise InputError(problems)
    if optimiser is None:
        raise InputError(doc.problem((), "holds no valid space and optimiser"))
    return space, optimiser


def _online_problems(doc: Document, recipe: Recipe, optimiser: Resolved) -> list[Problem]:
    """An online optimiser's trial is one step of a walk that goes on into the next trial, and
    a learner's update reads that one step: repeats would walk several steps under one proposal
    (the score their mean, the update seeing only the last), and the best trial is one lucky
    step, not a policy to re-measure."""
    if not optimiser.cls.online:
        return []
    problems = []
    if recipe.measure.repeats > 1:
        problems.append(doc.problem(("measure", "repeats"), f"is {recipe.measure.repeats}, but {optimiser.kind!r} "
                                    "runs online, one step a trial: leave repeats at 1"))
    if recipe.confirm.repeats:
        problems.append(doc.problem(("confirm", "repeats"), f"is {recipe.confirm.repeats}, but {optimiser.kind!r} "
                                    "runs online and its best trial is one step; to measure a learned policy, "
                                    "run it frozen (learn: false with start_from, as recipes/biped/evaluate.yaml does)"))
    return problems


def _path_of(data: Any, wanted: dict[str, Any], path: tuple = ()) -> tuple | None:
    """The path of the first mapping in `data` that holds every item of `wanted`."""
    if isinstance(data, dict) and wanted.items() <= data.items():
        return path
    children = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for key, value in children:
        found = _path_of(value, wanted, path + (key,))
        if found is not None:
            return found
    return None


def _kind_set_elsewhere(doc: Document, problem: Problem) -> Problem:
    """`problem` of a component whose kind was set elsewhere (`--set optimiser.kind=bayesian`, a
    session's `set:`): the kind decides every check of its options, so a problem with the component
    as a whole names where the kind was set, not the file's line of the component, and one at a
    value of the file says as which kind it was checked."""
    name = problem.field.split(".")[0]
    origin = doc.origins.get((name, "kind"))
    if name not in _PARTS or origin is None or problem.file != doc.path:
        return problem
    if problem.field == name:
        return Problem(origin, problem.message, name)
    kind = doc.data[name]["kind"]
    return replace(problem, message=f"{problem.message} (checked as {name} kind {kind!r}, from {origin})")


def _space(doc: Document, problems: list[Problem]) -> ParameterSpace | None:
    raw = doc.data.get("space")
    try:
        spec = SpaceSpec.model_validate(raw)
    except ValidationError:
        return None  # already reported by the Recipe model
    try:
        space = ParameterSpace.from_spec(spec)
        empty = room_problem(space)
        if empty:
            problems.append(doc.problem(("space", "constraints"), empty))
            return None
    except ConstraintError as exc:
        problems.append(doc.problem(("space", "constraints", exc.index), exc.message))
        return None
    except ValueError as exc:
        problems.append(doc.problem(("space",), str(exc)))
        return None
    return space


def _rig_tracker(robot: Resolved | None) -> dict[str, Any] | None:
    """The tracker named by the hardware profile of the robot's rig, if any."""
    path = robot.cls.rig_profile(robot.config) if robot else None
    if not path:
        return None
    try:
        return load_profile(path).tracker
    except InputError:
        return None  # reported by the robot's check


def _component(doc: Document, name: str, space: ParameterSpace | None, problems: list[Problem],
               rig_tracker: dict[str, Any] | None, logged: bool = False) -> Resolved | None:
    raw = doc.data.get(name)
    if name == "tracker":
        # The rig's profile says what tracks it; a recipe that names the same kind refines it.
        if raw is None:
            raw = rig_tracker or {"kind": "sim"}
        elif isinstance(raw, dict) and rig_tracker and raw.get("kind") == rig_tracker["kind"]:
            raw = {**rig_tracker, **raw}
    if not isinstance(raw, dict) or not isinstance(raw.get("kind"), str):
        return None  # already reported by the Recipe model
    group = name + "s"
    try:
        cls = registry.resolve(group, raw["kind"])
    except LookupError as exc:  # unknown kind, or a plugin that fails to import
        problems.append(doc.problem((name, "kind"), str(exc)))
        return None
    options = {k: v for k, v in raw.items() if k != "kind"}
    if logged:
        options, _ = _logged_options(name, cls, options)  # what dropped is said where the run resumes
    try:
        config = cls.Config.model_validate(options)
    except ValidationError as exc:
        problems.extend(validation_problems(doc, exc, cls.Config, prefix=(name,)))
        return None
    needed = extras.missing(*cls.needs(config))
    if needed:  # nothing else about it can be checked or run without the package
        if name in doc.data:
            problems.append(doc.problem((name, "kind"), f"{raw['kind']} {needed}"))
        else:  # the tracker its rig's profile names
            problems.append(doc.problem(("robot", "profile"), f"its {name} {raw['kind']} {needed}"))
        return None
    problems.extend(doc.problem((name, idle.option), idle.message) for idle in cls.inapplicable(config) if idle.refused)
    if space is not None:
        problems.extend(doc.problem((name, *loc), _at_default(name, config, loc, message))
                        for loc, message in cls.check(config, space))
    return Resolved(raw["kind"], cls, config)


def _at_default(part: str, config: BaseModel, loc: tuple, message: str) -> str:
    """A problem with an option the recipe leaves out is one with its default, which the user
    never wrote: said so, and for a relative path not found, where it was looked for."""
    option = loc[0] if loc else None
    if not isinstance(option, str) or option not in type(config).model_fields or option in config.model_fields_set:
        return message
    value = getattr(config, option)
    said = f"{message}; {part}.{option} is not in the recipe, so this is its default"
    if isinstance(value, str) and value and not Path(value).is_absolute() and not Path(value).exists():
        said += (f", read from the working directory ({Path.cwd()}): run gaitctl from the folder it is relative "
                 f"to, or set {part}.{option}")
    return said


def _without_defaults(config: type[BaseModel], options: dict[str, Any]) -> dict[str, Any]:
    """A logged component's options less those at their defaults, as its recipe had them:
    `Component.inapplicable` (a paper-mode option of `bayesian` in fitted mode) sees the options
    the recipe gave, and the values are the same."""
    kept = {}
    for key, value in options.items():
        field = config.model_fields.get(key)
        if field is None or field.is_required() or to_jsonable_python(field.get_default(call_default_factory=True)) != value:
            kept[key] = value
    return kept


@dataclass(frozen=True)
class Dropped:
    """An option of a run log's recipe that did not apply to the run (`Component.inapplicable`):
    it changed nothing about the run, so reading the log leaves it out, where a recipe file
    giving it is refused."""

    part: str
    option: str
    value: Any
    setting: str  # the option that left it idle: "model: mlp"
    default: Any  # the option as the run is read: at its default (JSON)

    def note(self, run: str) -> str:
        return f"{run}: {self.part}.{self.option} ({json.dumps(self.value)}) did not apply to {self.setting}; dropped"


def logged_dropped(recipe: dict[str, Any], parts: tuple[str, ...] = _PARTS) -> list[Dropped]:
    """The options of a run log's resolved recipe (of its `parts`) that reading it drops (see
    `Dropped`)."""
    found = []
    for name in parts:
        raw = recipe.get(name)
        if not isinstance(raw, dict) or not isinstance(raw.get("kind"), str):
            continue
        try:
            cls = registry.resolve(name + "s", raw["kind"])
        except LookupError:  # a kind gone since the run was logged: refused where the recipe is read
            continue
        found += _logged_options(name, cls, {k: v for k, v in raw.items() if k != "kind"})[1]
    return found


def logged_as_read(recipe: dict[str, Any], parts: tuple[str, ...] = _PARTS) -> dict[str, Any]:
    """A run log's resolved recipe as reading it resolves it again: each dropped option (see
    `Dropped`) of its `parts` at its default, as in the Experiment `experiment_from(logged=True)`
    makes."""
    out = {**recipe}
    for dropped in logged_dropped(recipe, parts):
        out[dropped.part] = {**out[dropped.part], dropped.option: dropped.default}
    return out


def _logged_options(name: str, cls: type, options: dict[str, Any]) -> tuple[dict[str, Any], list[Dropped]]:
    """The one reading of a logged component's options: less those at their defaults, as its
    recipe had them, and less those that did not apply to the run, which are returned."""
    options = _without_defaults(cls.Config, options)
    try:
        idle = cls.inapplicable(cls.Config.model_validate(options))
    except ValidationError:  # reported where the options are validated
        return options, []
    fields = cls.Config.model_fields
    dropped = [Dropped(name, i.option, options.get(i.option), i.setting,
                       to_jsonable_python(fields[i.option].get_default(call_default_factory=True))) for i in idle]
    return {k: v for k, v in options.items() if k not in {i.option for i in idle}}, dropped


def run_dir_for(recipe: Recipe, now: datetime | None = None) -> Path:
    """The run directory named by the recipe's `output` template."""
    now = now or datetime.now()
    return Path(recipe.output.format(name=recipe.name, seed=recipe.seed, date=now.strftime("%Y-%m-%d"),
                                     time=now.strftime("%H%M%S")))


SCHEMA_DRAFT = "https://json-schema.org/draft/2020-12/schema"


def json_schema(left_out: list[str] | None = None) -> dict[str, Any]:
    """JSON Schema of a recipe, with the options of every registered component kind; it
    accepts every form the loader accepts (shorthands included), if not every check it makes.
    A kind that cannot be loaded (a broken plugin) is left out, its error appended to `left_out`."""
    schema = {"$schema": SCHEMA_DRAFT, **Recipe.model_json_schema()}
    definitions = schema.setdefault("$defs", {})
    for pattern, dimension in definitions["SpaceSpec"]["properties"]["dimensions"]["patternProperties"].items():
        definitions["SpaceSpec"]["properties"]["dimensions"]["patternProperties"][pattern] = {"anyOf": [
            dimension, {"type": ["number", "string"], "description": "shorthand: a fixed value"},
            {"type": "array", "description": "shorthand: the choices"}]}
    for name in ("robot", "tracker", "optimiser"):
        variants = []
        for kind in registry.names(name + "s"):
            try:
                config = registry.resolve(name + "s", kind).Config
            except (LookupError, AttributeError) as exc:  # a broken plugin must not break the schema of the rest
                if left_out is not None:
                    left_out.append(f"{name} kind {kind!r}: {exc}" if isinstance(exc, AttributeError) else str(exc))
                continue
            sub = config.model_json_schema(ref_template="#/$defs/{model}")
            definitions.update(sub.pop("$defs", {}))
            sub["title"] = f"{name} {kind}"
            sub["properties"] = {"kind": {"const": kind}, **sub.get("properties", {})}
            # a rig's profile may supply the tracker's other required options (see _component)
            sub["required"] = ["kind"] if name == "tracker" else ["kind", *sub.get("required", [])]
            sub["additionalProperties"] = False
            variants.append(sub)
        schema["properties"][name] = {"oneOf": variants, "description": f"the {name}, chosen by kind"}
    definitions.pop("ComponentSpec", None)
    return schema
