"""A run's identity: the one module that says whether a run is complete and what changed since
it began. The identity compared is `Experiment.hash()` (core/recipe.py: the resolved recipe
less `output`, `description` and `raw`, with each component's `identity`: a simulator's code
and data, a simulated rig's profile, a function robot's target source), a logged option that did
not apply to the run read at its default (core.recipe.Dropped); runner, needed runs, campaign and
session plans all ask here."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gaitctl.core.errors import RunStateError
from gaitctl.core.recipe import hashed_fields, logged_as_read, recipe_hash

from .state import RunState, read_state

if TYPE_CHECKING:
    from gaitctl.core.recipe import Experiment


def is_complete(state: RunState, experiment: Experiment) -> bool:
    """The one answer to "is this run done?" (runner, needed runs, session plans): it ended
    completed under the recipe it would be run with now. A run completed under another recipe
    is not complete for this one: resuming it is refused unless forced."""
    ended = state.ended
    return (state.header is not None and ended is not None and ended["status"] == "completed"
            and _same_inputs(state, experiment))


def _same_inputs(state: RunState, experiment: Experiment) -> bool:
    """Whether the run (with a header) began, or was last forced, with `experiment`'s inputs:
    the same hash, or, under the same components' identities, the same recipe once the logged
    options that did not apply to the run are read at their defaults (core.recipe.Dropped)."""
    if state.recipe_hash == experiment.hash():
        return True
    read = logged_as_read(state.recipe)
    if read == state.recipe:  # nothing dropped
        return False
    if recipe_hash(state.recipe, experiment.identity()) != state.recipe_hash:  # an identity changed too
        return False
    return hashed_fields(read) == hashed_fields(experiment.resolved())


#: What a component's identity key stands for, in a refused resume's words.
_IDENTITY_WORDS = {"simulator_sha256": "the simulator's code", "profile_sha256": "the simulated rig's hardware profile",
                   "target_source_sha256": "the target's source"}


def input_changes(state: RunState, experiment: Experiment) -> list[str]:
    """How the recipe a run began (or was last forced) with differs from `experiment`'s, one
    readable line each: the recipe's fields ("recipe budget.trials: 250 -> 300"), then the
    components' identities ("the simulator's code changed since the run began (quadratot ...)").
    Empty when the hashes agree, or differ only in options that did not apply to the run (see
    `_same_inputs`), which are never listed. The optimiser's inputs are compared on resume only
    (runner)."""
    current = experiment.hash()
    if state.header is None or _same_inputs(state, experiment):
        return []
    began = state.forced or state.header
    then, now = hashed_fields(logged_as_read(state.recipe)), hashed_fields(experiment.resolved())
    changes = [f"recipe {c}" for c in recipe_changes(then, now)]
    changes += _changed_components(began.get("components"), experiment.components(),
                                   "the run began" if state.forced is None else "it was last forced")
    return changes or [f"recipe hash {state.recipe_hash[:12]} -> {current[:12]}"]


def _changed_components(then: dict[str, Any] | None, now: dict[str, Any], since: str) -> list[str]:
    if then is None:  # a header written before components were recorded
        return []

    def shown(value: Any) -> str:
        return "not recorded" if value is None else str(value)[:12]

    changes = []
    for name, part in now.items():
        logged = then.get(name, {})
        for key in [*part, *(k for k in logged if k not in part)]:
            if key != "kind" and logged.get(key) != part.get(key):  # a changed kind is a recipe line
                what = _IDENTITY_WORDS.get(key, f"{name}.{key}")
                changes.append(f"{what} changed since {since} ({part['kind']} {shown(logged.get(key))} then, "
                               f"{shown(part.get(key))} now)")
    return changes


def changes_in_brief(state: RunState, experiment: Experiment, most: int = 2) -> str:
    """input_changes for a plan's line: the first `most` of them, and how many more."""
    changes = input_changes(state, experiment)
    more = f"; and {len(changes) - most} more" if len(changes) > most else ""
    return "; ".join(changes[:most]) + more


def run_status(run_dir: Path, experiment: Experiment) -> str:
    """What a plan lists: "new" (no run yet), "complete" (is_complete), "changed" (begun with
    other inputs: its resume is refused without --force, see input_changes) or "unfinished"."""
    state = read_state(run_dir).state
    if state.header is None:
        return "new"
    if is_complete(state, experiment):
        return "complete"
    return "unfinished" if _same_inputs(state, experiment) else "changed"


def recipe_changes(then: Any, now: Any, path: str = "") -> list[str]:
    """The fields in which two resolved recipes differ, one readable line each
    ("budget.trials: 250 -> 300"), in the recipes' own order."""
    if isinstance(then, dict) and isinstance(now, dict):
        changes = []
        for key in [*then, *(k for k in now if k not in then)]:
            where = f"{path}.{key}" if path else str(key)
            if key not in now:
                changes.append(f"{where}: {_shown(then[key])} -> (removed)")
            elif key not in then:
                changes.append(f"{where}: (absent) -> {_shown(now[key])}")
            else:
                changes += recipe_changes(then[key], now[key], where)
        return changes
    return [] if then == now else [f"{path}: {_shown(then)} -> {_shown(now)}"]


def _shown(value: Any) -> str:
    text = json.dumps(value, separators=(", ", ": "))
    return text if len(text) <= 60 else text[:57] + "..."


def _unshown_input_changes(changed: list[str], logged: dict[str, Any], described: dict[str, Any]) -> list[str]:
    """The changes in the optimiser's record that the recipe's change lines do not already name:
    the record repeats the options it was given, so a field shown as "recipe optimiser.xi:
    0.1 -> 0.05" is not named again as "xi: 0.1 -> 0.05" (another field with the same values is)."""
    shown = {_optimiser_field(change.removeprefix("recipe ")) for change in changed}
    return [c for c in recipe_changes(logged, described) if _optimiser_field(c) not in shown]


def _optimiser_field(change: str) -> str:
    """The field a change line names, as the optimiser's own record names it."""
    return change.partition(": ")[0].removeprefix("optimiser.")


def unchanged_or_forced(experiment: Experiment, described: dict[str, Any], state: RunState, run_dir: Path,
                     force: bool) -> dict[str, Any] | None:
    """The recipe, and the inputs its optimiser read (such as prior runs), must be those the
    run began with, unless forced; a forced change (the fields returned, to be logged as a
    `force` event) becomes the run's own."""
    changed = input_changes(state, experiment)
    logged = (state.forced or state.header).get("optimiser")
    inputs = [] if logged is None else _unshown_input_changes(changed, logged, described)
    if inputs:
        changed.append("the optimiser's inputs (for example a prior run that has grown since): " + "; ".join(inputs))
    if not changed:
        return None
    if not force:
        raise RunStateError(f"{run_dir} was started with other inputs than these:\n"
                            + "".join(f"  {c}\n" for c in changed)
                            + "resume with --force to continue under the new ones (logged)")
    return {"reason": "; ".join(changed), "previous_hash": state.recipe_hash, "recipe_hash": experiment.hash(),
            "recipe": experiment.resolved(), "optimiser": described, "components": experiment.components()}
