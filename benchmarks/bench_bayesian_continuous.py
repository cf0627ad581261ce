"""Ask latency of `bayesian` (fitted mode) on a continuous space: 6 dimensions, N = 50 completed
trials of Hartmann-6, against Optuna's GPSampler on the same 50 trials, in one run. One ask =
fit the GP's hyperparameters, then search log-EI; each round asks with a new generator.
    python benchmarks/bench_bayesian_continuous.py [--rounds 11] [--n 50]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from gaitctl.functions import hartmann6

NAMES = [f"x{i}" for i in range(1, 7)]


def history(n: int) -> tuple[np.ndarray, np.ndarray]:
    x = np.random.default_rng(0).random((n, 6))
    return x, np.array([hartmann6.value(row) for row in x])


def ours(n: int, rounds: int) -> list[float]:
    from gaitctl.optimisers.base import ask_rng
    from gaitctl.optimisers.bayesian import BayesianOptimisation
    from gaitctl.space import ParameterSpace, SpaceSpec
    from gaitctl.testing import completed

    space = ParameterSpace.from_spec(SpaceSpec.model_validate({"dimensions": {k: {"low": 0, "high": 1} for k in NAMES}}))
    opt = BayesianOptimisation(space=space, seed=0)
    x, y = history(n)
    for i in range(n):
        opt.tell(completed(i, dict(zip(NAMES, map(float, x[i]))), -y[i]))
    times = []
    for r in range(rounds):
        start = time.perf_counter()
        params = opt.ask(ask_rng(r, n))
        times.append(time.perf_counter() - start)
        if space.violation(params) is not None:
            raise AssertionError(params)
    return times


def optuna_gp(n: int, rounds: int) -> list[float]:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    distributions = {k: optuna.distributions.FloatDistribution(0, 1) for k in NAMES}
    x, y = history(n)
    times = []
    for r in range(rounds):
        study = optuna.create_study(sampler=optuna.samplers.GPSampler(seed=r))
        for i in range(n):
            study.add_trial(optuna.trial.create_trial(params=dict(zip(NAMES, map(float, x[i]))),
                                                      distributions=distributions, value=float(y[i])))
        start = time.perf_counter()
        trial = study.ask(distributions)  # the GP is fitted and EI searched for the first parameter
        times.append(time.perf_counter() - start)
        study.tell(trial, 0.0)
    return times


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=11)
    parser.add_argument("--n", type=int, default=50)
    args = parser.parse_args()
    ours(args.n, 2), optuna_gp(args.n, 2)  # imports and first-call costs out of the way
    results = {"gaitctl bayesian (fitted)": ours(args.n, args.rounds), "Optuna GPSampler": optuna_gp(args.n, args.rounds)}
    print(f"6 continuous dimensions, N = {args.n}; median (min-max) of {args.rounds} asks")
    for name, times in results.items():
        print(f"{name:>28}: {1000 * statistics.median(times):7.1f} ms ({1000 * min(times):.1f}-{1000 * max(times):.1f})")
    a, b = (statistics.median(t) for t in results.values())
    print(f"ratio Optuna / gaitctl: {b / a:.2f}")


if __name__ == "__main__":
    main()
