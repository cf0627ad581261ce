"""Ask latency of `bayesian` beside Optuna's GPSampler (`optuna_gp`), all in one run, each
behind gaitctl's ask/tell: one step = tell the N-th result, then ask.

* 6 continuous dimensions, N = 50 completed trials of Hartmann-6 at random points: the fitted
  mode (fit the GP's hyperparameters, then search log-EI) against Optuna's GPSampler;
* the millirobot's 203,520-point grid, N = 143: the paper mode (rank every grid point of the
  incrementally updated posterior), the fitted mode (refit, then rank every grid point) and
  Optuna's GPSampler on the same space.

Each round asks with a new generator; the optimisers take turns, so the machine's load falls
on all of them alike. CPU time is printed beside the wall clock: on a shared machine it is the
steadier of the two (it counts every thread, so a sampler that computes on several counts each).
    python benchmarks/bench_bayesian_ask.py [--rounds 11]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONTINUOUS = [f"x{i}" for i in range(1, 7)]


def continuous_case(n: int):
    from gaitctl.core.space import ParameterSpace, SpaceSpec
    from gaitctl.systems.functions.objectives import hartmann6

    space = ParameterSpace.from_spec(SpaceSpec.model_validate({"dimensions": {k: {"low": 0, "high": 1} for k in CONTINUOUS}}))
    x = np.random.default_rng(0).random((n, 6))
    return space, [(dict(zip(CONTINUOUS, map(float, row))), -hartmann6.value(row)) for row in x]


def grid_case(n: int):
    from gaitctl.core.recipe import load_recipe

    space = load_recipe(ROOT / "recipes" / "millirobot_space.yaml").space
    rng = np.random.default_rng(0)
    trials = []
    for row in rng.choice(space.grid_size(), n, replace=False):
        params = space.point(int(row))
        x = np.array([float(params[k]) for k in space.names])
        trials.append((params, 2 + np.cos(x.sum() / 9) + rng.normal(0, 0.2)))
    return space, trials


def make(kind: str, options: dict, space):
    from gaitctl.core.registry import resolve

    cls = resolve("optimisers", kind)
    return cls(cls.Config.model_validate(options), space=space, seed=0)


def step_time(kind: str, options: dict, space, trials, round_index: int) -> tuple[float, float]:
    """Wall and CPU seconds of one step: a fresh optimiser told the first N - 1 results untimed,
    then timed telling the N-th and asking with the round's generator."""
    from gaitctl.core.optimiser import ask_rng
    from gaitctl.testing import completed

    opt = make(kind, options, space)
    for i, (params, score) in enumerate(trials[:-1]):
        opt.tell(completed(i, params, score))
    start, cpu = time.perf_counter(), time.process_time()
    opt.tell(completed(len(trials) - 1, *trials[-1]))
    params = opt.ask(ask_rng(round_index, len(trials)))
    elapsed = time.perf_counter() - start, time.process_time() - cpu
    if space.violation(params) is not None:
        raise AssertionError(params)
    return elapsed


CASES = {
    "6 continuous dimensions, N = 50": (continuous_case, 50, [
        ("gaitctl bayesian (fitted)", "bayesian", {}),
        ("Optuna GPSampler", "optuna_gp", {})]),
    "millirobot grid (203,520 points), N = 143": (grid_case, 143, [
        ("gaitctl bayesian (paper)", "bayesian", {"mode": "paper"}),
        ("gaitctl bayesian (fitted)", "bayesian", {}),
        ("Optuna GPSampler", "optuna_gp", {})]),
}


def main() -> None:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=11)
    args = parser.parse_args()
    for title, (case, n, entries) in CASES.items():
        space, trials = case(n)
        for _, kind, options in entries:  # imports and first-call costs out of the way
            step_time(kind, options, space, trials, 10_000)
        times: dict[str, list[tuple[float, float]]] = {label: [] for label, _, _ in entries}
        for r in range(args.rounds):  # in turns
            for label, kind, options in entries:
                times[label].append(step_time(kind, options, space, trials, r))
        wall = {label: [w for w, _ in t] for label, t in times.items()}
        cpu = {label: statistics.median(c for _, c in t) for label, t in times.items()}
        median = {label: statistics.median(w) for label, w in wall.items()}
        print(f"{title}; wall clock: median (min-max) of {args.rounds} steps; median CPU time")
        for label, w in wall.items():
            print(f"  {label:>28}: {1000 * median[label]:8.1f} ms ({1000 * min(w):.1f}-{1000 * max(w):.1f}); "
                  f"CPU {1000 * cpu[label]:.1f} ms")
        for label in wall:
            if label != "Optuna GPSampler":
                print(f"  Optuna / {label}: {median['Optuna GPSampler'] / median[label]:.2f} wall clock, "
                      f"{cpu['Optuna GPSampler'] / cpu[label]:.2f} CPU")

if __name__ == "__main__":
    main()
