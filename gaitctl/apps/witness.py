"""Witnesses of a reproduction: the first trials of a few of its runs, kept beside the docs
sections they fed, so a fast test can tell whether the code still computes those sections.

A reproduction takes hours, so its tables cannot be recomputed in a test. Its runs can be
begun again, though: the witness holds, for each chosen run, how the reproduction makes it (a
campaign, a session, or a recipe with its seed and `--set` values), the recipe its log's
header recorded (every default written out), the parameters and scores of its first trials,
and the sha256 of each generated section written with them. `stale` makes each run as the
reproduction would now, says which recipe values now resolve otherwise (a changed default or
budget), re-runs its first trials (with the runs it reads, made afresh in a scratch copy of
the repository) and compares. A section edited by hand, or regenerated from other runs
without a new witness, no longer matches its hash.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import tempfile
from pathlib import Path
from typing import Any

from gaitctl.core.recipe import Experiment, load_recipe, run_dir_for
from gaitctl.report.docsections import section_body
from gaitctl.runs.log import LOG_NAME, read_log
from gaitctl.runs.runner import RunObserver, run, run_prerequisites

#: trials re-run per witnessed run: every piece a run's later trials use (robot, tracker,
#: optimiser, a learner's first model) has run by the second
TRIALS = 2
#: scores agree to this relative tolerance: a reproduction re-run on the same code and CPU
#: family gives bit-identical logs, and a change that matters moves a score far more
RELATIVE = 1e-6
_NOT_COMPARED = ("output", "description")  # where a run went and what it says of itself


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def _completed(run_dir: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    records = read_log(Path(run_dir) / LOG_NAME).records
    header = next((r for r in records if r["type"] == "header"), None)
    if header is None:
        raise SystemExit(f"{run_dir}: no run log with a header to witness")
    return header, [r for r in records if r["type"] == "trial" and r.get("status") == "completed"]


def _runs_made(made_by: dict[str, Any], root: Path) -> dict[str, tuple[str, dict[str, Any]]]:
    """{run directory relative to `root`: (recipe, its overrides)} for the runs a campaign or a
    session makes (a recipe's `made_by` names its run by itself)."""
    from gaitctl.apps.campaign.expand import load_campaign
    from gaitctl.apps.session.model import load_session

    def relative(run_dir: Path) -> str:
        return run_dir.resolve().relative_to(root.resolve()).as_posix()

    with contextlib.chdir(root):  # recipes name their runs and profiles relative to the repository
        if "campaign" in made_by:
            return {relative(p.run_dir): (p.recipe, p.overrides) for p in load_campaign(made_by["campaign"]).runs}
        session = load_session(made_by["session"])
        # each queue item's run directories from its recipe as loaded, a seed's set in: the
        # session's own plan loads the recipe once per seed, hundreds of times
        return {relative(run_dir_for(experiment.recipe.model_copy(update={"seed": seed}))): (item.recipe,
                                                                                            {**item.set, "seed": seed})
                for item, experiment in zip(session.spec.queue, session.experiments) if item.repeats == 1
                for seed in item.seeds or [experiment.recipe.seed]}


def made_now(made_by: dict[str, Any], run_dir: str, root: Path, trials: int | None = None,
             expanded: dict[str, dict] | None = None) -> Experiment:
    """The witnessed run as the reproduction would make it now (cut to its first `trials`):
    `made_by` is {"campaign": file} or {"session": file} (the run is the one it makes in
    `run_dir`), or {"recipe": file, "seed": n, "set": {dotted path: value}}; paths are relative
    to `root`. `expanded` keeps each campaign's and session's runs for the next call."""
    if "recipe" in made_by:
        recipe, overrides = made_by["recipe"], {"seed": made_by["seed"], **made_by.get("set", {})}
    else:
        expanded = {} if expanded is None else expanded
        key = json.dumps(made_by, sort_keys=True)
        if key not in expanded:
            expanded[key] = _runs_made(made_by, root)
        runs = expanded[key]
        if run_dir not in runs:
            raise SystemExit(f"{next(iter(made_by.values()))} makes no run in {run_dir}")
        recipe, overrides = runs[run_dir]
    short = {"budget.trials": trials, "budget.wall_clock": None, "confirm.repeats": 0} if trials else {}
    with contextlib.chdir(root):
        return load_recipe(recipe, {**overrides, **short})


def take(run_dir: Path, made_by: dict[str, Any], root: Path, trials: int = TRIALS) -> dict[str, Any]:
    """The witness of one stored run: how it is made, its recorded recipe, its first results."""
    header, done = _completed(run_dir)
    if len(done) < trials:
        raise SystemExit(f"{run_dir}: {len(done)} completed trials, {trials} needed for its witness")
    return {"run": Path(run_dir).resolve().relative_to(root.resolve()).as_posix(), "made_by": made_by,
            "recipe": header["recipe"], "trials": trials,
            "params": [t["params"] for t in done[:trials]], "scores": [t["score"] for t in done[:trials]]}


def write(path: Path, doc: Path, sections: list[str], script: str, runs: dict[Path, dict[str, Any]],
          root: Path, trials: dict[Path, int] | None = None) -> None:
    """Store the witness of `doc`'s generated `sections` (as `script` wrote them) and of `runs`
    ({run directory: how the reproduction makes it}), each by its first TRIALS trials or by
    as many as `trials` gives it (an optimiser whose first trials are its initial design)."""
    witness = {"doc": doc.resolve().relative_to(root.resolve()).as_posix(), "script": script,
               "sections": {name: _sha256(section_body(doc, name, script)) for name in sections},
               "runs": [take(run_dir, made_by, root, (trials or {}).get(run_dir, TRIALS))
                        for run_dir, made_by in runs.items()]}
    path.write_text(json.dumps(witness, indent=1, sort_keys=True) + "\n")


def _close(a: Any, b: Any) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b))
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(a, b, rel_tol=RELATIVE, abs_tol=1e-12)
    return a == b


def _differences(then: Any, now: Any, path: str = "") -> list[str]:
    if isinstance(then, dict) and isinstance(now, dict):
        return [d for key in sorted(set(then) | set(now), key=str) if key not in _NOT_COMPARED or path
                for d in _differences(then.get(key), now.get(key), f"{path}.{key}" if path else str(key))]
    return [] if _close(then, now) else [f"{path} {json.dumps(then)} -> {json.dumps(now)}"]


@contextlib.contextmanager
def _workspace(root: Path, scratch: Path):
    """A copy of the repository in which runs are made afresh: its files linked, no results."""
    here = scratch / "repository"
    here.mkdir()
    for entry in root.iterdir():
        if entry.name not in ("results", ".git"):
            (here / entry.name).symlink_to(entry.resolve())
    with contextlib.chdir(here):
        yield here


def _run_problems(entry: dict[str, Any], root: Path, again: str, expanded: dict[str, dict]) -> list[str]:
    changed = _differences(entry["recipe"], made_now(entry["made_by"], entry["run"], root, None, expanded).resolved())
    if changed:
        return [f"{entry['run']}: its recipe now resolves otherwise ({'; '.join(changed[:4])}"
                f"{' ...' if len(changed) > 4 else ''}); {again}"]
    with tempfile.TemporaryDirectory() as scratch, _workspace(root, Path(scratch)) as here:
        experiment = made_now(entry["made_by"], entry["run"], here, entry["trials"], expanded)
        run_prerequisites(experiment, RunObserver)  # made afresh in the workspace, as the reproduction made them
        run(experiment, here / "witnessed")
        now = _completed(here / "witnessed")[1]
    for i, (params, score) in enumerate(zip(entry["params"], entry["scores"])):
        if i >= len(now):
            return [f"{entry['run']}: trial {i} no longer completes; {again}"]
        moved = [name for name in params if not _close(params[name], now[i]["params"].get(name))]
        if moved or not _close(score, now[i]["score"]):
            where = f", at other parameters ({', '.join(moved[:3])}{' ...' if len(moved) > 3 else ''})" if moved else ""
            return [f"{entry['run']}: trial {i} scored {score!r}, now {now[i]['score']!r}{where}; the code no "
                    f"longer computes what the reproduction's tables show: {again}"]
    return []


def stale(path: Path, root: Path) -> list[str]:
    """What in the witness at `path` no longer holds at the code as it is now; empty when all does."""
    witness = json.loads(path.read_text())
    doc, script = root / witness["doc"], witness["script"]
    again = f"re-run its reproduction (its sections are written by {script})"
    problems = [f"{witness['doc']}: section {name!r} is not what {script} wrote with {path.name}; {again}"
                for name, sha in witness["sections"].items() if _sha256(section_body(doc, name, script)) != sha]
    expanded: dict[str, dict] = {}  # a campaign's or session's runs, expanded once
    for entry in witness["runs"]:
        problems += _run_problems(entry, root, again, expanded)
    return problems
