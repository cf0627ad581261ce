"""Fits the MuJoCo QuadraTot's free parameters to the real robot's logs, judges the fit on
logs it never walked, and writes both to gaitctl/systems/quadratot/calibration.json and the
calibration section of docs/quadratot.md.

    python recipes/quadratot/fit_model.py          # from the repository root; thousands of walks
    python recipes/quadratot/fit_model.py --docs   # the docs' section again, from the json

Two splits, by log. The robot kind's body is fitted on the three random-search logs (200
gaits) and tested on the 15 learning logs and the two explore logs (1117 gaits); the reverse
split is fitted on the learning logs and tested on the random-search and explore logs. The
reverse fit walks a stated subset of its training logs, every 5th gait of each (the first,
the sixth, ...: 209 of 1017), so both fits cost about the same; its held-out metrics are over every
gait of its test logs. The held-out metrics are fit_surrogate.py's `held_out_metrics`, the
one code path that judges the surrogate too, beside the same metrics of the unfitted body
and of predicting the training mean.

Each fit: the four servo mountings (which way a rising position turns the inner and the
outer joint) at the unfitted body, then a scrambled Sobol design over the continuous
parameters (gaitctl/systems/quadratot/calibration.py's FITTED, with their ranges) for the
best mounting and a Nelder-Mead polish from the design's best point. Nelder-Mead rather than
least squares: the cost is a rank correlation and logs of speeds over walks whose contacts
make it piecewise constant in the parameters, so finite-difference Jacobians are zero or
noise. Every walk has a fixed seed, so the fit and its json are the same on every run.
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
from scipy.optimize import minimize
from scipy.stats import qmc

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import fit_surrogate  # noqa: E402
from fit_surrogate import Log, held_out_metrics, logs_sha256, read_logs  # noqa: E402

from gaitctl.systems.quadratot import calibration as cal  # noqa: E402
from gaitctl.systems.quadratot.simulator import CALIBRATION, Body  # noqa: E402
from gaitctl.systems.quadratot.space import SINE5  # noqa: E402

SCRIPT = "recipes/quadratot/fit_model.py"
SOBOL_LOG2 = 4  # 16 points: a power of two keeps the design's balance
POLISH_EVALUATIONS = 12
REVERSE_EVERY = 5  # the reverse fit walks every 5th gait of the learning logs
SEED_STRIDE = 10_000  # gait i of the k-th log (sorted by name) walks with seed k * SEED_STRIDE + i
WORKERS = 2


def splits(logs: list[Log]) -> dict[str, tuple[list[Log], list[Log], int]]:
    """split name -> (training logs, held-out logs, walk every n-th training gait)."""
    random = [log for log in logs if log.name.startswith("random_")]
    explore = [log for log in logs if log.name.startswith("explore_")]
    learning = [log for log in logs if log.learning]
    return {"held_out": (random, learning + explore, 1), "reverse": (learning, random + explore, REVERSE_EVERY)}


def seeds(logs: list[Log]) -> dict[str, int]:
    """The seed of each log's first gait (its place among every log, sorted by name)."""
    return {log.name: k * SEED_STRIDE for k, log in enumerate(sorted(logs, key=lambda log: log.name))}


def _walk_chunk(job):
    params, body, first_seed = job
    return cal.simulate(params, body, first_seed)


class Walker:
    """Walks (log, gait indices) with one body, spread over a pool of processes."""

    def __init__(self, logs: list[Log], pool: ProcessPoolExecutor | None):
        self.first, self.pool = seeds(logs), pool

    def speeds(self, body: Body, parts: list[tuple[Log, np.ndarray]]) -> list[np.ndarray]:
        jobs, owners = [], []
        for k, (log, indices) in enumerate(parts):
            for chunk in np.array_split(indices, max(1, WORKERS * len(indices) // 50)):
                for run in np.split(chunk, np.flatnonzero(np.diff(chunk) != 1) + 1):  # consecutive seeds per job
                    if len(run):
                        jobs.append(([dict(zip(SINE5, log.gaits[i])) for i in run], body,
                                     self.first[log.name] + int(run[0])))
                        owners.append((k, run))
        results = self.pool.map(_walk_chunk, jobs) if self.pool else map(_walk_chunk, jobs)
        out = [np.full(len(indices), np.nan) for _, indices in parts]
        for (k, run), speeds in zip(owners, results):
            out[k][np.searchsorted(parts[k][1], run)] = speeds
        return out

    def predict(self, body: Body, test: list[Log]) -> dict[str, np.ndarray]:
        """Every gait of each test log, log name -> simulated speeds (rounded, so ties are exact)."""
        found = self.speeds(body, [(log, np.arange(len(log.gaits))) for log in test])
        return {log.name: np.round(speeds, 9) for log, speeds in zip(test, found)}


def training_parts(train: list[Log], every: int) -> list[tuple[Log, np.ndarray]]:
    return [(log, np.arange(0, len(log.gaits), every)) for log in train]


def _body(base: Body, unit: np.ndarray) -> Body:
    lo, hi = np.array([bounds for bounds, _ in cal.FITTED.values()]).T
    return replace(base, **dict(zip(cal.FITTED, map(float, lo + np.clip(unit, 0, 1) * (hi - lo)))))


def fit_split(walker: Walker, train: list[Log], every: int, label: str) -> dict:
    parts = training_parts(train, every)
    robot = np.concatenate([log.gait_speeds[indices] for log, indices in parts])
    log: list[tuple[float, Body]] = []

    def objective(body: Body) -> float:
        value = cal.cost(np.concatenate(walker.speeds(body, parts)), robot)
        log.append((value, body))
        print(f"  [{label}] {len(log):2d} cost {value:.4f}  {asdict(body)}", flush=True)
        return value

    print(f"[{label}] servo mountings at the unfitted body, {len(robot)} training gaits")
    base = min((Body(inner_sign=i, outer_sign=o) for i in (1.0, -1.0) for o in (1.0, -1.0)), key=objective)
    design = qmc.Sobol(len(cal.FITTED), scramble=True, seed=0).random_base2(SOBOL_LOG2)
    costs = [objective(_body(base, u)) for u in design]
    start = design[int(np.argmin(costs))]
    step = 0.1 * np.where(start > 0.5, -1, 1)
    minimize(lambda u: objective(_body(base, u)), start, method="Nelder-Mead",
             options={"maxfev": POLISH_EVALUATIONS, "initial_simplex": start + np.vstack([np.zeros(len(start)),
                                                                                        np.diag(step)])})
    value, best = min(log, key=lambda entry: entry[0])
    unfitted = next(c for c, b in log if b == Body())
    return {"body": asdict(best), "cost": fit_surrogate._r(value),
            "unfitted_cost": fit_surrogate._r(unfitted), "evaluations": len(log),
            "training_gaits": {log.name: len(indices) for log, indices in parts}, "training_every": every}


def judged(walker: Walker, body: Body, train: list[Log], test: list[Log]) -> tuple[dict, dict[str, np.ndarray]]:
    predicted = walker.predict(body, test)
    return held_out_metrics(predicted, train, test), predicted


def fit() -> dict:
    logs = read_logs()
    result = {"description": f"the MuJoCo QuadraTot fitted to the real robot's logs and judged on held-out logs, "
                             f"written by {SCRIPT}", "logs_sha256": logs_sha256(),
              "fitted": {name: {"range": list(bounds), "source": why} for name, (bounds, why) in cal.FITTED.items()},
              "fixed": cal.FIXED, "unfitted_body": asdict(Body()), "splits": {}}
    with ProcessPoolExecutor(WORKERS) as pool:
        walker = Walker(logs, pool)
        for name, (train, test, every) in splits(logs).items():
            found = fit_split(walker, train, every, name)
            metrics, predicted = judged(walker, Body(**found["body"]), train, test)
            unfitted, _ = judged(walker, Body(), train, test)
            result["splits"][name] = {**found, "metrics": metrics, "unfitted": unfitted,
                                      "predicted": {k: v.tolist() for k, v in predicted.items()}}
    result["body"] = result["splits"]["held_out"]["body"]
    return result


def write_docs(fitted: dict) -> None:
    import update_docs

    update_docs.write_calibration(fitted)


def main() -> None:
    if "--docs" not in sys.argv[1:]:
        fitted = fit()
        CALIBRATION.write_text(json.dumps(fitted, indent=1) + "\n")
        print(f"wrote {CALIBRATION.relative_to(ROOT)}")
    write_docs(json.loads(CALIBRATION.read_text()))


if __name__ == "__main__":
    main()
