"""Everything a report shows, as plain data computed from a run's log and nothing else."""

from __future__ import annotations

import statistics
from itertools import accumulate
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from gaitctl.core.errors import InputError, Problem
from gaitctl.runs.log import LOG_NAME, Damage
from gaitctl.runs.online import is_online, moving_mean, recent_mean
from gaitctl.runs.repair import ranges
from gaitctl.runs.state import RunState, read_state


@dataclass(frozen=True)
class RunReport:
    run: str
    name: str
    optimiser: str
    robot: str
    status: str
    budget: int
    trials: int
    completed: int
    abandoned: int
    failed_attempts: int
    best: dict[str, Any] | None
    confirm: dict[str, Any] | None
    units: dict[str, str]
    score_unit: str = ""
    trial_index: list[int] = field(default_factory=list)
    scores: list[float] = field(default_factory=list)
    best_so_far: list[float] = field(default_factory=list)
    damaged: str | None = None
    repaired: str | None = None  # what `gaitctl repair` did to the log, and the trials it cost
    # an online learner's run (gaitctl/runs/online.py): what it shows in place of its best trial
    online: bool = False
    recent: dict[str, Any] | None = None  # {"mean": of the last online.RECENT scores, "trials": how many}
    final: dict[str, Any] | None = None  # the parameters it ended with (its end record's), while not unfinished
    moving_mean: list[float] = field(default_factory=list)  # online only: after each trial, the recent mean

    @property
    def result_params(self) -> dict[str, Any] | None:
        """The parameters that stand for the run: an online run's final ones, else its best trial's."""
        return self.final if self.online else (self.best or {}).get("params")

    def as_json(self) -> dict[str, Any]:
        """The report as plain data; an online run's parameters are its `final` ones, and its
        best trial (one lucky step) is only its number and score."""
        data = asdict(self)
        if self.online and data["best"]:
            del data["best"]["params"]
        data["curve"] = {"trial": data.pop("trial_index"), "score": data.pop("scores"),
                         "best_so_far": data.pop("best_so_far"), "moving_mean": data.pop("moving_mean")}
        return data


def p_lr(scores: list[float]) -> float:
    """P_LR, the millirobot paper's learning performance: the mean score over a learning run's
    trials (or over the trials of several runs pooled), so it rewards learning fast, not only
    the best found."""
    return statistics.fmean(scores)


def find_runs(path: str | Path) -> list[Path]:
    """`path` if it is a run directory, else every run directory below it, in path order."""
    path = Path(path)
    if (path / LOG_NAME).is_file():
        return [path]
    if path.name == LOG_NAME and path.is_file():
        raise InputError(Problem(str(path), f"is a run's log: give its run directory, {path.parent}"))
    if not path.exists():
        raise InputError(Problem(str(path), "no such file or directory"))
    found = sorted(p.parent for p in path.rglob(LOG_NAME)) if path.is_dir() else []
    if not found:
        what = "a folder" if path.is_dir() else "a file"
        raise InputError(Problem(str(path), f"{what}, not a run directory (no {LOG_NAME}), and holds no run"))
    return found


def score_unit(recipe: dict[str, Any]) -> str:
    """The unit of a run's scores: its tracker's, or for a tracker that reads a simulator's
    truth, its robot's; "" when neither says (or a plugin named in the log is gone)."""
    from gaitctl.core import registry

    def unit(group: str, section: dict[str, Any]) -> str | None:
        options = {k: v for k, v in section.items() if k != "kind"}
        try:
            cls = registry.resolve(group, section["kind"])
            return cls.score_unit(cls.Config.model_validate(options))
        except (LookupError, ValueError):
            return ""

    tracker = unit("trackers", recipe.get("tracker") or {"kind": "sim"})
    return unit("robots", recipe["robot"]) if tracker is None else tracker


def extract(run_dir: str | Path) -> RunReport:
    """Read RUN_DIR/log.jsonl (without locking or changing it) into a RunReport."""
    run_dir = Path(run_dir)
    read = read_state(run_dir, required=True)
    return summarise(run_dir, read.state, read.contents.damage)


def summarise(run_dir: Path, state: RunState, damage: Damage | None = None) -> RunReport:
    """The report of the run in RUN_DIR from its state, with the damage that stopped its
    log's reading (None: read to its end)."""
    recipe = state.recipe
    trial_index, scores = list(state.scored_trials), list(state.scores)
    best_so_far = list(accumulate(scores, max))
    best = state.best
    confirm = state.confirm
    status = _status(state)
    online = is_online(recipe["optimiser"]["kind"])
    recent = recent_mean(scores) if online else None
    return RunReport(
        run=str(run_dir),
        name=recipe["name"],
        optimiser=recipe["optimiser"]["kind"],
        robot=recipe["robot"]["kind"],
        status=status,
        budget=recipe["budget"]["trials"],
        trials=len(state.final),
        completed=len(scores),
        abandoned=len(state.final) - len(scores),
        failed_attempts=state.failed_attempts,
        best={"trial": best["trial"], "params": best["params"], "score": best["score"]} if best else None,
        confirm={k: confirm[k] for k in ("mean", "std", "n", "source_trial")} if confirm else None,
        units={name: dim.get("unit", "") for name, dim in recipe["space"]["dimensions"].items()},
        score_unit=score_unit(recipe),
        trial_index=trial_index,
        scores=scores,
        best_so_far=best_so_far,
        damaged=_damage_note(damage, run_dir),
        repaired=repair_note(state),
        online=online,
        recent={"mean": recent[0], "trials": recent[1]} if recent else None,
        final=state.last_end.get("final") if online and status != "unfinished" else None,
        moving_mean=moving_mean(scores) if online else [],
    )


def _damage_note(damage: Damage | None, run_dir: Path) -> str | None:
    """What a report must say about a log it could read only up to a damaged record."""
    if damage is None:
        return None
    if damage.torn:
        return f"log.jsonl {damage}; reported up to it (resuming cuts the torn record off)"
    return (f"log.jsonl {damage}; only the records before it are reported "
            f"(`gaitctl repair {run_dir}` keeps the valid records after it)")


def repair_note(state: RunState) -> str | None:
    """One line of what the log's repairs (`repaired` events) did: records lost, lines taken
    out, records put back in order; the trials run again since and those still to run."""
    repairs = state.repairs
    if not repairs:
        return None
    lost = sorted({seq for r in repairs for seq in r.get("lost_seqs", [])})
    moved = sorted({seq for r in repairs for seq in r.get("moved_seqs", [])})
    removed = sum(r.get("removed", 0) for r in repairs)
    parts = [f"{_counted(len(lost), 'record')} lost (seq {ranges(lost)})" if lost else "",
             f"{_counted(removed, 'line')} taken out into quarantine/" if removed else "",
             f"{_counted(len(moved), 'record')} put back in order (seq {ranges(moved)})" if moved else ""]
    note = f"log.jsonl was repaired ({_counted(len(repairs), 'repair')}): " + (", ".join(filter(None, parts)) or "nothing lost")
    again, waiting = sorted(state.rerun), state.lost_trials()
    if again:
        note += f"; trials run again since: {ranges(again)}"
    if waiting:
        note += f"; trials lost and not yet run again (resume runs them): {ranges(waiting)}"
    return note


def _counted(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _status(state: RunState) -> str:
    """The latest segment's end status (RunState.ended, as `is_complete` reads it), or
    "unfinished" when it has none yet: running now, or killed."""
    return state.ended["status"] if state.ended is not None else "unfinished"
