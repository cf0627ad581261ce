"""Runner overhead per trial: a zero-cost function robot, 1,000 trials, every record fsynced.

Side by side in one process: the full runner, and the bare cost of appending and fsyncing
the same number of records, so the ratio shows what the loop itself adds.
    python benchmarks/bench_runner.py [--trials 1000] [--rounds 5]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import textwrap
import time
from pathlib import Path

from gaitctl.recipe import load_recipe
from gaitctl.runlog import RunLog
from gaitctl.runner import run

RECIPE = """
name: overhead
robot: {kind: function, target: "gaitctl.functions:zero"}
space:
  dimensions:
    B_max: {low: 5, high: 12, step: 1, unit: mT}
    f: {unit: Hz, segments: [{low: 0.5, high: 2, step: 0.25}, {low: 2, high: 20, step: 2}]}
    alpha1: {low: 10, high: 50, step: 1, unit: deg}
    alpha2: {low: 40, high: 80, step: 1, unit: deg}
  constraints: ["alpha2 - alpha1 >= 3"]
optimiser: {kind: random}
budget: {trials: TRIALS}
"""


def runner_seconds(folder: Path, trials: int) -> float:
    recipe = folder / "recipe.yaml"
    recipe.write_text(textwrap.dedent(RECIPE).replace("TRIALS", str(trials)))
    experiment = load_recipe(recipe)
    start = time.perf_counter()
    run(experiment, folder / "run")
    return time.perf_counter() - start


def bare_log_seconds(folder: Path, trials: int) -> float:
    log = RunLog.open(folder / "bare")
    start = time.perf_counter()
    log.append("header", recipe={})
    for i in range(trials):
        log.append("trial_start", durable=False, trial=i, attempt=1, params={"B_max": 5, "f": 2.0})
        log.append("trial", trial=i, attempt=1, status="completed", score=0.0, params={"B_max": 5, "f": 2.0},
                   repeats=[{"score": 0.0}])
    log.close()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    full, bare = [], []
    for _ in range(args.rounds):
        with tempfile.TemporaryDirectory(dir=Path.cwd()) as folder:
            full.append(runner_seconds(Path(folder), args.trials) / args.trials * 1000)
            bare.append(bare_log_seconds(Path(folder), args.trials) / args.trials * 1000)
    print(f"trials per round: {args.trials}, rounds: {args.rounds}")
    print(f"runner per trial:         median {statistics.median(full):.3f} ms  (min {min(full):.3f}, max {max(full):.3f})")
    print(f"bare append+fsync/trial:  median {statistics.median(bare):.3f} ms  (min {min(bare):.3f}, max {max(bare):.3f})")
    print(f"ratio runner / bare log:  {statistics.median(full) / statistics.median(bare):.2f}")


if __name__ == "__main__":
    main()
