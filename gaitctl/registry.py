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
from functools import cache
from importlib.metadata import EntryPoint, entry_points

from typing import Any, ClassVar

from pydantic import BaseModel, ConfigDict

GROUPS = ("optimisers", "robots", "trackers", "profiles")

_BUILTIN: dict[str, dict[str, str]] = {
    "optimisers": {
        "random": "gaitctl.optimisers.random_search:RandomSearch",
        "bayesian": "gaitctl.optimisers.bayesian:BayesianOptimisation",
        "grid": "gaitctl.optimisers.grid_sweep:GridSweep",
        "explore": "gaitctl.optimisers.explore:Explore",
        "uniform_hill_climb": "gaitctl.optimisers.hill_climb:UniformHillClimb",
        "gaussian_hill_climb": "gaitctl.optimisers.hill_climb:GaussianHillClimb",
        "policy_gradient": "gaitctl.optimisers.policy_gradient:PolicyGradient",
        "nelder_mead": "gaitctl.optimisers.nelder_mead:NelderMead",
        "linear_regression": "gaitctl.optimisers.regression:LinearRegressionSearch",
        "svr": "gaitctl.optimisers.regression:SVRSearch",
        "hyperneat": "gaitctl.optimisers.hyperneat:HyperNEAT",
        "actor_critic": "gaitctl.optimisers.actor_critic:ActorCritic",
        "biped_feedback": "gaitctl.optimisers.biped_feedback:BipedFeedback",
        "cpg_bootstrap": "gaitctl.optimisers.cpg_bootstrap:CPGBootstrap",
        "optuna_tpe": "gaitctl.optimisers.optuna_peers:OptunaTPE",
        "optuna_gp": "gaitctl.optimisers.optuna_peers:OptunaGP",
        "skopt_gp": "gaitctl.optimisers.skopt_gp:SkoptGP",
    },
    "robots": {
        "function": "gaitctl.robots.function:FunctionRobot",
        "millirobot": "gaitctl.robots.millirobot:Millirobot",
        "quadratot": "gaitctl.robots.quadratot:Quadratot",
        "biped": "gaitctl.robots.biped:Biped",
        "soft_arm": "gaitctl.robots.soft_arm:SoftArm",
    },
    "trackers": {
        "sim": "gaitctl.trackers.sim:SimTracker",
        "manual": "gaitctl.trackers.manual:ManualTracker",
        "wiitrack": "gaitctl.trackers.wiitrack:WiiTrackTracker",
        "mocap": "gaitctl.trackers.mocap:MocapTracker",
        "camera": "gaitctl.trackers.camera:CameraTracker",
    },
    "profiles": {  # hardware-profile kinds: the `kind:` of a profile file, not of a recipe
        "sim": "gaitctl.profiles:SimProfile",
        "coil": "gaitctl.profiles:CoilProfile",
        "servo": "gaitctl.profiles:ServoProfile",
    },
}


class NoOptions(BaseModel):
    """Options of a component that takes none."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class Component:
    """What every optimiser, robot and tracker shares: its recipe options and their checks."""

    Config: ClassVar[type[BaseModel]] = NoOptions

    @classmethod
    def check(cls, config: BaseModel, space: Any) -> list[tuple[tuple, str]]:
        """Problems with `config` that need more than its own fields: (field path, message)."""
        return []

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
        found.setdefault(entry.name, []).append(entry)
    return found


def _table(group: str) -> dict[str, str]:
    return {**{kind: entries[0].value for kind, entries in _plugins(group).items()}, **_BUILTIN[group]}


def origin(group: str, kind: str) -> dict[str, str]:
    """Where the class of `kind` comes from: the distribution and version of a plugin; {} for
    a built-in (gaitctl's own version is in every header)."""
    if kind in _BUILTIN[group] or kind not in _plugins(group):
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
    if kind in _BUILTIN[group] and plugins:
        raise ComponentLoadError(f"{singular} kind {kind!r} is built in, but the plugin "
                                 f"{', '.join(map(_describe, plugins))} registers it too; rename the plugin's entry point")
    if len(plugins) > 1:
        raise ComponentLoadError(f"{singular} kind {kind!r} is registered by more than one plugin: "
                                 f"{', '.join(map(_describe, plugins))}; uninstall or rename all but one")
    try:
        return load(table[kind])
    except (ImportError, AttributeError) as exc:
        raise ComponentLoadError(f"{group.rstrip('s')} kind {kind!r} ({table[kind]}) cannot be loaded: {exc}") from exc


def load(reference: str) -> Any:
    """The object named by "package.module:attribute.path"."""
    module_name, _, attribute = reference.partition(":")
    found: Any = importlib.import_module(module_name)
    for part in attribute.split("."):
        found = getattr(found, part)
    return found
