"""Components chosen by `kind:` strings: built-ins plus entry-point plugins.

A third-party package adds an optimiser, robot, tracker or hardware-profile kind by
declaring an entry point:

    [project.entry-points."gaitctl.optimisers"]
    cma = "my_package.cma:CMAOptimiser"

    [project.entry-points."gaitctl.profiles"]
    hopper_bench = "my_package.bench:HopperBenchProfile"   # a profiles.RigProfile with its rig check

Entries are "module:attribute" strings imported only when used, so a broken plugin cannot
stop gaitctl from starting and `gaitctl --help` stays fast.
"""

from __future__ import annotations

import difflib
import importlib
import tomllib
from functools import cache
from pathlib import Path
from importlib.metadata import EntryPoint, PackageNotFoundError, distribution, entry_points
from typing import Any, ClassVar, NamedTuple

from pydantic import BaseModel, ConfigDict

from .extras import Extra

GROUPS = ("optimisers", "robots", "trackers", "profiles", "reports")

@cache
def _builtins(group: str) -> dict[str, str]:
    """gaitctl's own kinds, declared as entry points in its pyproject.toml as a plugin's are, so
    that no layer below the systems names one. In a source tree (a checkout, installed editable
    or not) they are read from that file, which an older install's metadata may not match; an
    installed wheel has only its metadata."""
    declared = _source_tree_entry_points()
    if declared is not None:
        return dict(declared.get(f"gaitctl.{group}", {}))
    try:
        entries = distribution("gaitctl").entry_points
    except PackageNotFoundError:
        return {}
    return {entry.name: entry.value for entry in entries if entry.group == f"gaitctl.{group}"}


@cache
def _source_tree_entry_points() -> dict[str, dict[str, str]] | None:
    pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
    try:
        project = tomllib.loads(pyproject.read_text())["project"]
    except (OSError, KeyError, tomllib.TOMLDecodeError):
        return None
    return project.get("entry-points", {}) if project.get("name") == "gaitctl" else None


class NoOptions(BaseModel):
    """Options of a component that takes none."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Inapplicable(NamedTuple):
    """An option a recipe gives that the component's other options leave idle."""

    option: str
    setting: str  # the other option that leaves it idle, as a recipe writes it: "model: mlp"
    message: str  # why a recipe file that gives it is refused
    refused: bool = True  # False: a recipe file giving it is warned (as `Component.warnings`), not refused


class Component:
    """What every optimiser, robot and tracker shares: its recipe options and their checks."""

    Config: ClassVar[type[BaseModel]] = NoOptions
    #: Options that only label what is shown (a score's unit): not part of a run's hash, so
    #: adding or changing one neither refuses a resume nor makes an old run another one.
    labels: ClassVar[frozenset[str]] = frozenset()

    @classmethod
    def check(cls, config: BaseModel, space: Any) -> list[tuple[tuple, str]]:
        """Problems with `config` that need more than its own fields: (field path, message)."""
        return []

    @classmethod
    def check_with(cls, config: BaseModel, others: dict[str, tuple[str, BaseModel]]) -> list[tuple[tuple, str]]:
        """Problems of `config` with the recipe's other components (`others`: part name ->
        (kind, options), such as "robot" -> ("biped", its config)): (field path, message).
        Recipe files only; a run log's recipe is read as it ran."""
        return []

    @classmethod
    def inapplicable(cls, config: BaseModel) -> list[Inapplicable]:
        """The options `config` gives (`model_fields_set`) that do nothing with its other options.
        A recipe file that gives one is refused at it, as a mistake (or, `refused=False`, warned);
        a run log's recipe drops it, since it changed nothing about that run (core.recipe:
        `experiment_from(logged=True)`). Every rule "X applies only when Y is Z" is said here, not
        in `check`, `warnings` or a validator, so that a logged recipe is read, not refused."""
        return []

    @classmethod
    def needs(cls, config: BaseModel) -> tuple[Extra, ...]:
        """The optional packages this component needs with these options (`core.extras`): a
        missing one is reported at the recipe's `kind`, naming the extra to install."""
        return ()

    @classmethod
    def options_in_use(cls, config: BaseModel) -> dict[str, Any]:
        """The options as `validate` shows them, defaults filled in: those that apply (a
        component with modes leaves out the other modes' own)."""
        return config.model_dump(mode="json")

    @classmethod
    def warnings(cls, config: BaseModel, space: Any) -> list[tuple[tuple, str]]:
        """What is valid but seldom meant (field path, message): said when a recipe is run or
        validated, never refused, since a test or a probe may mean it."""
        return []

    @classmethod
    def identity(cls, config: BaseModel) -> dict[str, Any]:
        """What, beyond its options, decides what this component measures or proposes (such as
        a simulated robot's simulator, `Robot.identity`, or the source of a function robot's
        target): part of the recipe's hash, so a change is refused on resume like a changed recipe."""
        return {}

    @classmethod
    def prerequisites(cls, config: BaseModel) -> list[tuple[str, str]]:
        """(run directory, recipe) pairs this component reads: the recipe produces the run
        before this one starts when the directory holds no complete run."""
        return []


class UnknownComponent(LookupError):
    def __init__(self, group: str, kind: str, known: list[str]):
        close = difflib.get_close_matches(kind, known, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        singular = group.rstrip("s")
        super().__init__(f"unknown {singular} kind {kind!r}; {hint}known: {', '.join(known)}")


class ComponentLoadError(LookupError):
    """A registered component (usually a plugin) failed to import."""


@cache
def _plugins(group: str) -> dict[str, list[EntryPoint]]:
    """Entry points of `group` by kind; more than one for a kind, or one for a built-in kind,
    is a conflict that resolve() reports rather than choosing silently."""
    found: dict[str, list[EntryPoint]] = {}
    for entry in entry_points(group=f"gaitctl.{group}"):
        if entry.dist is None or entry.dist.name != "gaitctl":
            found.setdefault(entry.name, []).append(entry)
    return found


def _table(group: str) -> dict[str, str]:
    return {**{kind: entries[0].value for kind, entries in _plugins(group).items()}, **_builtins(group)}


def origin(group: str, kind: str) -> dict[str, str]:
    """Where the class of `kind` comes from: the distribution and version of a plugin; {} for
    a built-in (gaitctl's own version is in every header)."""
    if kind in _builtins(group) or kind not in _plugins(group):
        return {}
    entry = _plugins(group)[kind][0]
    return {"entry_point": entry.value, **_distribution(entry)}


def _distribution(entry: EntryPoint) -> dict[str, str]:
    dist = entry.dist
    return {"distribution": dist.name, "version": dist.version} if dist is not None else {}


def _describe(entry: EntryPoint) -> str:
    dist = _distribution(entry)
    return f"{entry.value} ({dist['distribution']} {dist['version']})" if dist else entry.value


def names(group: str) -> list[str]:
    """Every kind registered in `group`, sorted."""
    return sorted(_table(group))


def resolve(group: str, kind: str) -> type:
    """The class registered as `kind` in `group`; UnknownComponent suggests close names."""
    table = _table(group)
    if kind not in table:
        raise UnknownComponent(group, kind, sorted(table))
    singular = group.rstrip("s")
    plugins = _plugins(group).get(kind, [])
    if kind in _builtins(group) and plugins:
        raise ComponentLoadError(f"{singular} kind {kind!r} is built in, but the plugin "
                                 f"{', '.join(map(_describe, plugins))} registers it too; rename the plugin's entry point")
    if len(plugins) > 1:
        raise ComponentLoadError(f"{singular} kind {kind!r} is registered by more than one plugin: "
                                 f"{', '.join(map(_describe, plugins))}; uninstall or rename all but one")
    try:
        return load(table[kind])
    except (ImportError, AttributeError) as exc:
        raise ComponentLoadError(f"{singular} kind {kind!r} ({table[kind]}) cannot be loaded: {exc}") from exc
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - a plugin's module may fail any way, even exit, on import
        raise ComponentLoadError(f"{singular} kind {kind!r} ({table[kind]}) cannot be loaded: importing it raised "
                                 f"{type(exc).__name__}: {exc}") from exc


def load(reference: str) -> Any:
    """The object named by "package.module:attribute.path" (a module itself without ":attribute")."""
    module_name, _, attribute = reference.partition(":")
    found: Any = importlib.import_module(module_name)
    for part in attribute.split(".") if attribute else []:
        found = getattr(found, part)
    return found
