"""Runner overhead per trial: a zero-cost function robot, 1,000 trials, every record fsynced.

Side by side in one process: the full runner, and the bare cost of appending and fsyncing
the same number of records, so the ratio shows what the loop itself adds.
    python benchmarks/bench_runner.py [--trials 1000] [--rounds 5]

With --scaling, whether the cost per trial stays flat as a run grows: per optimiser, one run
grown to 1,000 trials and one to --trials (50,000), then continued in turns, 200 trials at a
time for --rounds rounds, so that the machine's load falls on both alike. A trial's cost is
the gap between consecutive trial records in the log (ask, robot, tell, both records).
    python benchmarks/bench_runner.py --scaling [--trials 50000] [--rounds 5] [--optimisers random,uniform_hill_climb]
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import tempfile
import textwrap
import time
from pathlib import Path

from gaitctl.core.recipe import load_recipe
from gaitctl.runs.log import LOG_NAME, RunLog, read_log
from gaitctl.runs.runner import Progress, RunObserver, run

RECIPE = """
name: overhead
robot: {kind: function, target: "gaitctl.systems.functions.objectives:zero"}
space:
  dimensions:
    B_max: {low: 5, high: 12, step: 1, unit: mT}
    f: {unit: Hz, segments: [{low: 0.5, high: 2, step: 0.25}, {low: 2, high: 20, step: 2}]}
    alpha1: {low: 10, high: 50, step: 1, unit: deg}
    alpha2: {low: 40, high: 80, step: 1, unit: deg}
  constraints: ["alpha2 - alpha1 >= 3"]
optimiser: OPTIMISER
budget: {trials: TRIALS}
"""


def write_recipe(folder: Path, trials: int, optimiser: str = "random") -> Path:
    recipe = folder / "recipe.yaml"
    # the zero-cost robot never improves: a strategy's stopping rule is switched off
    options = "{kind: random}" if optimiser == "random" else f"{{kind: {optimiser}, patience: null}}"
    recipe.write_text(textwrap.dedent(RECIPE).replace("TRIALS", str(trials)).replace("OPTIMISER", options))
    return recipe


def runner_seconds(folder: Path, trials: int) -> float:
    experiment = load_recipe(write_recipe(folder, trials))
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


class StopAt(RunObserver):
    """Asks the run to stop (as a first Ctrl-C does) once `trials` are finished."""

    def __init__(self, trials: int):
        self.trials = trials

    def record(self, record: dict, progress: Progress) -> None:
        if record["type"] == "trial" and progress.finished == self.trials:
            os.kill(os.getpid(), signal.SIGINT)


def segment_ms(experiment, run_dir: Path, until: int) -> float:
    """Continue the run in `run_dir` to `until` trials; the median ms from one trial record to
    the next in that segment (everything the loop does for one trial, start-up excluded)."""
    before = len(read_log(run_dir / LOG_NAME).records) if (run_dir / LOG_NAME).exists() else 0
    run(experiment, run_dir, resume=True, observer=StopAt(until))
    times = [r["t"] for r in read_log(run_dir / LOG_NAME).records[before:] if r["type"] == "trial"]
    return statistics.median((b - a) * 1000 for a, b in zip(times[1:], times[2:]))


def scaling(trials: int, optimisers: list[str], rounds: int, step: int = 200) -> None:
    """Two runs of each optimiser, one grown to 1,000 trials and one to `trials`, continued in
    turns for `step` trials at a time, so the machine's load falls on both alike."""
    print(f"median ms per trial of {rounds} segments of {step} trials each, alternating between a run at "
          f"1,000 trials and one at {trials:,}")
    for optimiser in optimisers:
        with tempfile.TemporaryDirectory(dir=Path.cwd()) as folder:
            experiment = load_recipe(write_recipe(Path(folder), 10 * trials, optimiser))
            small, large = Path(folder) / "small", Path(folder) / "large"
            segment_ms(experiment, small, 1000)
            segment_ms(experiment, large, trials)
            at_small, at_large = [], []
            for k in range(1, rounds + 1):
                at_small.append(segment_ms(experiment, small, 1000 + k * step))
                at_large.append(segment_ms(experiment, large, trials + k * step))
        early, late = statistics.median(at_small), statistics.median(at_large)
        print(f"{optimiser:>20}: at 1,000 {early:.3f} ms, at {trials:,} {late:.3f} ms, ratio {late / early:.2f} "
              f"(segments at 1,000: {', '.join(f'{v:.2f}' for v in at_small)}; at {trials:,}: "
              f"{', '.join(f'{v:.2f}' for v in at_large)})")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--trials", type=int, default=None)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--scaling", action="store_true")
    parser.add_argument("--optimisers", default="random,uniform_hill_climb")
    args = parser.parse_args()
    if args.scaling:
        scaling(args.trials or 50_000, args.optimisers.split(","), args.rounds)
        return
    args.trials = args.trials or 1000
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
