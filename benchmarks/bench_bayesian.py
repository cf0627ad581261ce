"""Bayesian optimisation on the full 203,520-point millirobot grid: latency of one BO step
(condition on the newest observation, then rank every candidate by EI and take the best) at
N = 20, 143 and 300 observations, against scikit-learn's GaussianProcessRegressor with the
same fixed kernel (fit, predict(return_std=True), EI); and peak memory of each path, each in
its own process.
    python benchmarks/bench_bayesian.py [--rounds 7]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SIZES = (20, 143, 300)


def space():
    from gaitctl.core.recipe import load_recipe
    return load_recipe(ROOT / "recipes" / "millirobot_space.yaml").space


def observations(points: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    rows = rng.choice(len(points), n, replace=False)
    x = points[rows]
    return x, 2 + np.cos(x.sum(axis=1) / 9) + rng.normal(0, 0.2, n)


def ours(rounds: int) -> dict:
    from gaitctl.bo.gp import grid_gp, log_expected_improvement

    s = space()
    scales = [(lv[-1] - lv[0]) / 4 for lv in s.levels()]
    gp = grid_gp(s, scales, 1.85, 0.09, 0.0)
    x, y = observations(gp.points, max(SIZES) + rounds)
    latency = {}
    for n in SIZES:
        while gp.n < n - 1:
            gp.add(x[gp.n], y[gp.n], 0.0)
        times = []
        for r in range(rounds):  # condition on observation n (then drop it again), rank, pick
            saved = (gp.mean.copy(), gp.variance.copy(), gp._chol, gp._beta, gp._a, gp._b, gp.x, gp.y, gp._prior_at_x)
            start = time.perf_counter()
            gp.add(x[n - 1 + r], y[n - 1 + r], 0.0)
            best = int(np.argmax(log_expected_improvement(gp.mean, gp.variance, gp.y.max(), 0.1)))
            times.append(time.perf_counter() - start)
            (gp.mean, gp.variance, gp._chol, gp._beta, gp._a, gp._b, gp.x, gp.y, gp._prior_at_x) = saved
        latency[n] = statistics.median(times)
        assert best >= 0
    return latency


def sklearn(rounds: int) -> dict:
    from scipy.stats import norm
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel

    s = space()
    points = s.grid()
    scales = np.array([(lv[-1] - lv[0]) / 4 for lv in s.levels()])
    x, y = observations(points, max(SIZES) + rounds)
    latency = {}
    for n in SIZES:
        times = []
        for r in range(rounds):
            start = time.perf_counter()
            model = GaussianProcessRegressor(ConstantKernel(1.85, "fixed") * RBF(scales, "fixed"), alpha=0.09,
                                             optimizer=None).fit(x[r:n + r], y[r:n + r])
            mean, std = model.predict(points, return_std=True)
            z = (mean - y[r:n + r].max() - 0.1) / std
            ei = (mean - y[r:n + r].max() - 0.1) * norm.cdf(z) + std * norm.pdf(z)
            best = int(np.argmax(ei))
            times.append(time.perf_counter() - start)
        latency[n] = statistics.median(times)
        assert best >= 0
    return latency


def child(method: str, rounds: int) -> None:
    latency = {"ours": ours, "sklearn": sklearn}[method](rounds)
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"latency": latency, "peak_mb": peak_mb}))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--child", choices=["ours", "sklearn"])
    args = parser.parse_args()
    if args.child:
        child(args.child, args.rounds)
        return
    results = {}
    for method in ("ours", "sklearn"):
        out = subprocess.run([sys.executable, __file__, "--child", method, "--rounds", str(args.rounds)],
                             capture_output=True, text=True, check=True).stdout
        results[method] = json.loads(out)
    print(f"grid: 203,520 candidates; median of {args.rounds} BO steps per N")
    print(f"{'N':>5} {'gaitctl (ms)':>14} {'scikit-learn (ms)':>18} {'speed-up':>9}")
    for n in SIZES:
        a, b = results["ours"]["latency"][str(n)], results["sklearn"]["latency"][str(n)]
        print(f"{n:>5} {a * 1000:>14.1f} {b * 1000:>18.1f} {b / a:>8.0f}x")
    print(f"peak RSS: gaitctl {results['ours']['peak_mb']:.0f} MB, scikit-learn {results['sklearn']['peak_mb']:.0f} MB")


if __name__ == "__main__":
    main()
