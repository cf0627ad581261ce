"""Fits the QuadraTot surrogate, a Gaussian process of the real robot's speed (body lengths
per minute) on the five SineModel5 parameters, to the robot's 2010 logs; writes
gaitctl/systems/quadratot/surrogate.json and the generated section of docs/quadratot.md.

    python recipes/quadratot/fit_surrogate.py          # from the repository root; about a minute on one core
    python recipes/quadratot/fit_surrogate.py --rank   # the strategy ranking on the stored surrogate
    python recipes/quadratot/fit_surrogate.py --docs   # the docs' section again, from the json and the runs

The split: the GP the robot kind uses is trained on every measurement of the three
random-search logs and the two explore logs (the explore logs' duplicates as separate
measurements) and tested on the gaits of the 15 learning logs (5 strategies x vectors a, b,
c), which it never saw; the reverse split (trained on the learning logs, tested on the random
and explore gaits) is reported beside it. Each held-out gait is one trial as the importer
groups it (an explore point's duplicates averaged). The logs are read through
gaitctl.systems.quadratot.logs.parse, whose warnings about the files' quirks are printed.

The ranking: the six strategies of the report's Table 1 on the stored surrogate from vectors
(a), (b) and (c), 10 seeds per cell (1-10, 11-20, 21-30, as the simulator's comparison),
each run with the trial budget of the robot's own run of that cell (its log's length) and
the report's stopping rule (no improvement for one third of the trials), into
results/quadratot/surrogate/; the section then gives them beside Table 1.

Re-running the script writes the same json: the optimiser's restarts are seeded, the
hyperparameters are rounded to 10 significant digits before the held-out metrics are
computed with them held fixed (so the metrics are the stored GP's), and the metrics to 6.
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr
from threadpoolctl import threadpool_limits

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.apps import witness  # noqa: E402
from gaitctl.core.recipe import load_recipe  # noqa: E402
from gaitctl.report.docsections import replace_section  # noqa: E402
from gaitctl.report.extract import find_runs  # noqa: E402
from gaitctl.runs.log import LOG_NAME, read_log  # noqa: E402
from gaitctl.runs.runner import run  # noqa: E402
from gaitctl.runs.sources import read_run  # noqa: E402
from gaitctl.systems.quadratot import report as quadratot  # noqa: E402
from gaitctl.systems.quadratot import surrogate  # noqa: E402
from gaitctl.systems.quadratot.logs import parse  # noqa: E402
from gaitctl.systems.quadratot.space import (  # noqa: E402
    PIXELS_PER_10S_TO_BODY_LENGTHS_PER_MIN, SINE5, STARTING_VECTORS, STRATEGIES, STRATEGY_TITLES)

LOGS = ROOT / "tests" / "data" / "quadratot_logs"
DOC = ROOT / "docs" / "quadratot.md"
SCRIPT = "recipes/quadratot/fit_surrogate.py"
SECTION = "surrogate"
SPEED_BANDS = (0.0, 0.5, 2.0, float("inf"))  # body lengths/min: standing, shuffling, walking
RANKING = ROOT / "results" / "quadratot" / "surrogate"
SEEDS = {"a": range(1, 11), "b": range(11, 21), "c": range(21, 31)}
NOT_RANKED = f"Not run yet: `python {SCRIPT} --rank`."


@dataclass
class Log:
    name: str  # the file's name less log_ and .txt: "random_a", "gaussian_b", "explore_a"
    learning: bool  # one of the 15 learning runs (not random search, not explore)
    inputs: np.ndarray  # every measurement: rows of SINE5 parameters
    speeds: np.ndarray  # body lengths/min
    gaits: np.ndarray  # one row per trial as the importer groups them
    gait_speeds: np.ndarray  # the trial's mean speed
    duplicates: np.ndarray  # (points, 2): an explore point's two measurements; empty elsewhere


def read_logs(folder: Path = LOGS) -> list[Log]:
    logs = []
    for path in sorted(folder.glob("log_*.txt")):
        parsed = parse(path)
        for warning in parsed.warnings():
            print("warning:", warning, file=sys.stderr)
        groups: list[list] = []
        for row in parsed.rows:  # the importer's trials: an explore point's consecutive duplicates
            if groups and row.point is not None and groups[-1][0].point == row.point:
                groups[-1].append(row)
            else:
                groups.append([row])
        speed = PIXELS_PER_10S_TO_BODY_LENGTHS_PER_MIN
        logs.append(Log(
            name=path.stem.removeprefix("log_"), learning=parsed.strategy not in ("random", "explore"),
            inputs=np.array([r.params for r in parsed.rows]), speeds=np.array([r.fitness * speed for r in parsed.rows]),
            gaits=np.array([g[0].params for g in groups]),
            gait_speeds=np.array([np.mean([r.fitness * speed for r in g]) for g in groups]),
            duplicates=np.array([[r.fitness * speed for r in g] for g in groups if len(g) == 2]).reshape(-1, 2)))
    return logs


def logs_sha256(folder: Path = LOGS) -> str:
    """One hash of every log the fit reads: each file's name and the hash of its bytes."""
    digest = hashlib.sha256()
    for path in sorted(folder.glob("log_*.txt")):
        digest.update(f"{path.name} {hashlib.sha256(path.read_bytes()).hexdigest()}\n".encode())
    return digest.hexdigest()


def repeat_noise(logs: list[Log]) -> dict:
    """The robot's repeat noise from the explore logs' duplicates: its std overall and in each
    speed band of the pair's mean (what the surrogate adds), whether it grows with speed
    (Spearman of the pair's absolute difference on its mean), and how well the robot's own
    repeats rank the gaits (Spearman of the first measurement on the second). A pair's
    difference has variance 2 sd^2."""
    pairs = np.vstack([log.duplicates for log in logs])
    mean, diff = pairs.mean(axis=1), pairs[:, 0] - pairs[:, 1]
    rho, p = spearmanr(mean, np.abs(diff))
    bands = []
    for low, high in zip(SPEED_BANDS, SPEED_BANDS[1:]):
        inside = (mean >= low) & (mean < high)
        bands.append({"low": low, "high": None if high == float("inf") else high, "pairs": int(inside.sum()),
                      "sd": _r(np.sqrt(np.mean(diff[inside] ** 2) / 2))})
    consistency = {log.name: _r(spearmanr(log.duplicates[:, 0], log.duplicates[:, 1])[0])
                   for log in logs if len(log.duplicates)}
    return {"pairs": len(pairs), "sd": _r(np.sqrt(np.mean(diff**2) / 2)), "bands": bands,
            "grows_with_speed": {"spearman": _r(rho), "p": float(f"{p:.3g}")},
            "repeat_spearman": {**consistency, "pooled": _r(spearmanr(pairs[:, 0], pairs[:, 1])[0])}}


def _r(value, digits: int = 6) -> float:
    """Rounded, so a refit on another run of the same machine writes the same json."""
    return float(f"{float(value):.{digits}g}") if digits == 10 else round(float(value), digits)


def fit_gp(train: list[Log]) -> dict:
    """The kernel's hyperparameters fitted to every training measurement, rounded."""
    gp = surrogate.regressor()
    with threadpool_limits(1):  # one BLAS thread: the optimiser's path, so its optimum, is then the same everywhere
        gp.fit(surrogate.to_unit(np.vstack([log.inputs for log in train])),
               np.concatenate([log.speeds for log in train]))
    hyper = surrogate.hyperparameters(gp.kernel_)
    return {"amplitude": _r(hyper["amplitude"], 10), "nu": hyper["nu"], "white_noise": _r(hyper["white_noise"], 10),
            "length_scales": {n: _r(v, 10) for n, v in hyper["length_scales"].items()}}


def held_out(hyper: dict, train: list[Log], test: list[Log]) -> dict:
    """The GP with `hyper` held fixed, trained on `train`'s measurements, on `test`'s gaits,
    beside predicting the training mean."""
    x, y = np.vstack([log.inputs for log in train]), np.concatenate([log.speeds for log in train])
    gp = surrogate.regressor(hyper).fit(surrogate.to_unit(x), y)
    # rounded: a gait a log measured twice then ties exactly, whatever the last bits of BLAS's sums
    predicted = {log.name: np.round(gp.predict(surrogate.to_unit(log.gaits)), 9) for log in test}
    return held_out_metrics(predicted, train, test)


def held_out_metrics(predicted: dict[str, np.ndarray], train: list[Log], test: list[Log]) -> dict:
    """How a model's predictions of the `test` logs' gaits (log name -> one speed per gait)
    meet what the robot walked, beside predicting the mean of `train`'s measurements: the one
    code path that judges the surrogate and the simulator alike. Of `train` only the mean of its
    measurements is read (the baseline); every other number is of `test`'s gaits."""
    y = np.concatenate([log.speeds for log in train])
    robot = np.concatenate([log.gait_speeds for log in test])
    pooled = np.concatenate([predicted[log.name] for log in test])
    within = {log.name: _r(spearmanr(predicted[log.name], log.gait_speeds)[0]) for log in test}
    # the best learnt gaits: one per held-out learning log, or per held-out log when none learnt
    ranked = [log for log in test if log.learning] or test
    best = [(float(log.gait_speeds.max()), float(predicted[log.name][np.argmax(log.gait_speeds)])) for log in ranked]
    ratio = np.array([p / r for r, p in best])
    base_ratio = np.array([y.mean() / r for r, _ in best])
    return {
        "train": [log.name for log in train], "test": [log.name for log in test],
        "train_measurements": len(y), "test_gaits": len(robot),
        "rmse": _r(np.sqrt(np.mean((pooled - robot) ** 2))),
        "speed_median": {"predicted": _r(np.median(pooled)), "robot": _r(np.median(robot)),
                         "ratio": _r(np.median(pooled) / np.median(robot))},
        "spearman_within_log": within, "spearman_within_median": _r(np.median(list(within.values()))),
        "spearman_pooled": _r(spearmanr(pooled, robot)[0]),
        "best_gaits": {log.name: {"robot": _r(r), "predicted": _r(p)} for log, (r, p) in zip(ranked, best)},
        "best_ratio_median": _r(np.median(ratio)), "best_within_factor_2": int(np.sum((ratio >= 0.5) & (ratio <= 2))),
        "mean_baseline": {"prediction": _r(y.mean()), "rmse": _r(np.sqrt(np.mean((y.mean() - robot) ** 2))),
                          "speed_ratio_median": _r(y.mean() / np.median(robot)),
                          "best_ratio_median": _r(np.median(base_ratio)),
                          "best_within_factor_2": int(np.sum((base_ratio >= 0.5) & (base_ratio <= 2)))},
    }


def fit(folder: Path = LOGS, reverse_kernel: dict | None = None) -> dict:
    """surrogate.json's content. `reverse_kernel` skips the reverse split's hyperparameter fit
    (the slow one, on the 1017 learning measurements) and computes its metrics with the kernel given."""
    logs = read_logs(folder)
    exploring = [log for log in logs if not log.learning]
    learning = [log for log in logs if log.learning]
    hyper = fit_gp(exploring)
    reverse = reverse_kernel or fit_gp(learning)
    inputs = np.vstack([log.inputs for log in exploring])
    return {
        "description": "Gaussian process of the real QuadraTot's speed (body lengths/min) on the SineModel5 "
                       f"parameters, written by {SCRIPT}; inputs are scaled to [0, 1] by the parameters' "
                       "original ranges, targets normalised (mean 0, std 1) before the kernel",
        "logs_sha256": logs_sha256(folder),
        "kernel": hyper,
        "training": {"logs": [log.name for log in exploring], "parameters": SINE5, "inputs": inputs.tolist(),
                     "targets": np.concatenate([log.speeds for log in exploring]).tolist()},
        "noise": repeat_noise(logs),
        "held_out": held_out(hyper, exploring, learning),
        "reverse": {"kernel": reverse, **held_out(reverse, learning, exploring)},
    }


def _title(name: str) -> str:
    strategy, _, vector = name.rpartition("_")
    kinds = {"random": "random", "uniform": "uniform_hill_climb", "gaussian": "gaussian_hill_climb",
             "gradient": "policy_gradient", "simplex": "nelder_mead", "linear_regression": "linear_regression"}
    return f"{STRATEGY_TITLES[kinds[strategy]] if strategy in kinds else strategy.capitalize()} ({vector})"


def docs_section(fitted: dict) -> str:
    noise, forward, reverse = fitted["noise"], fitted["held_out"], fitted["reverse"]
    consistency = noise["repeat_spearman"]
    rows = []
    for label, m in (("trained on random search + explore, tested on the 15 learning logs", forward),
                     ("trained on the 15 learning logs, tested on random search + explore", reverse)):
        b = m["mean_baseline"]
        rows.append(f"| {label} | {m['train_measurements']} / {m['test_gaits']} | {m['rmse']:.2f} | {b['rmse']:.2f} "
                    f"| {m['spearman_within_median']:.2f} | {m['spearman_pooled']:.2f} | {consistency['pooled']:.2f} "
                    f"| {m['best_ratio_median']:.2f}, {m['best_within_factor_2']} of {len(m['best_gaits'])} "
                    f"| {b['best_ratio_median']:.2f}, {b['best_within_factor_2']} of {len(m['best_gaits'])} |")
    best = [f"| {_title(name)} | {g['robot']:.2f} | {g['predicted']:.2f} | {forward['spearman_within_log'][name]:.2f} |"
            for name, g in forward["best_gaits"].items()]
    bands = [f"| {b['low']:g}{' and above' if b['high'] is None else '-' + format(b['high'], 'g')} | {b['pairs']} "
             f"| {b['sd']:.2f} |" for b in noise["bands"]]
    length = ", ".join(f"{n} {v:.3g}" for n, v in fitted["kernel"]["length_scales"].items())
    return "\n".join([
        "| split | measurements trained / gaits tested | RMSE | RMSE, training mean | Spearman within a log "
        "(median) | Spearman pooled | robot's repeats (Spearman) | best gait of each held-out log: median "
        "predicted / robot, within a factor 2 | the same, training mean |",
        "|---|---|---|---|---|---|---|---|---|", *rows, "",
        "RMSE in body lengths/min over the held-out gaits. The robot's repeats: the Spearman correlation of the "
        f"two measurements of each explore point ({noise['pairs']} points; around (a) "
        f"{consistency['explore_a']:.2f}, around (b) {consistency['explore_b']:.2f}), what the robot's own "
        "ranking of gaits agrees with itself. A constant prediction ranks nothing, so the training mean has no "
        "Spearman.", "",
        "The robot kind's GP (first row), on the best gait of each learning log:", "",
        "| learning log | robot's best | predicted there | Spearman within the log |", "|---|---|---|---|", *best, "",
        f"Repeat noise from the explore logs' duplicates: std {noise['sd']:.2f} body lengths/min over the "
        f"{noise['pairs']} pairs, growing with speed (Spearman of the absolute difference on the pair's mean "
        f"{noise['grows_with_speed']['spearman']:.2f}, p = {noise['grows_with_speed']['p']:.2g}):", "",
        "| pair's mean speed | pairs | std |", "|---|---|---|", *bands, "",
        f"The surrogate adds normal noise with the std of the band its GP mean is in. Kernel: {fitted['kernel']['amplitude']:.3g} x Matern(5/2) with "
        f"length scales (unit ranges) {length}, white noise {fitted['kernel']['white_noise']:.3g} "
        f"(normalised targets); {forward['train_measurements']} training measurements.",
    ]) + "\n"


def budgets(folder: Path = LOGS) -> dict[tuple[str, str], int]:
    """(optimiser kind, vector) -> the trials of the robot's run of that cell."""
    return {(STRATEGIES[log.name.rpartition("_")[0]], log.name.rpartition("_")[2]): len(log.gaits)
            for log in read_logs(folder) if not log.name.startswith("explore")}


def made_by(kind: str, vector: str, seed: int, trials: int, run_dir: Path) -> dict:
    """How `rank` makes a cell's run: its recipe (relative to the repository), seed and `--set` values."""
    return {"recipe": f"recipes/quadratot/surrogate_{kind}.yaml", "seed": seed,
            "set": {"budget.trials": trials, "optimiser.start": STARTING_VECTORS[vector],
                    "optimiser.start_vector": vector, "optimiser.patience": 1 / 3, "output": str(run_dir)}}


def rank(out: Path = RANKING) -> None:
    """Every cell's 10 seeds on the stored surrogate; a complete run is left alone."""
    for (kind, vector), trials in sorted(budgets().items()):
        for seed in SEEDS[vector]:
            run_dir = out / kind / vector / f"seed-{seed}"
            if (run_dir / LOG_NAME).exists() and read_log(run_dir / LOG_NAME).records[-1]["type"] == "end":
                continue
            how = made_by(kind, vector, seed, trials, run_dir)
            recipe = load_recipe(ROOT / how["recipe"], {"seed": seed, **how["set"]})
            result = run(recipe, run_dir, resume=(run_dir / LOG_NAME).exists())
            print(f"{kind} ({vector}) seed {seed}: {result.status}", flush=True)


def ranking(out: Path = RANKING) -> str:
    """The runs of `rank` beside the report's Table 1, and how the two rankings agree."""
    report = quadratot.extract([read_run(str(d)) for d in find_runs(out)] if out.exists() else [])
    if report is None:
        return NOT_RANKED
    return quadratot.ranking_beside_table1(report, "surrogate", "each with the trial budget of the robot's run of "
                                                                "its cell and the report's stopping rule (one third)")


def write_docs(fitted: dict) -> None:
    """The section, and the witness of its ranking (recipes/quadratot/witness_surrogate.json,
    gaitctl/apps/witness.py): the first two trials of uniform hill climbing's seed 1 from (a)."""
    replace_section(DOC, SECTION, docs_section(fitted) + "\n" + ranking(), SCRIPT)
    witnessed = RANKING / "uniform_hill_climb" / "a" / "seed-1"
    if witnessed.exists():
        how = made_by("uniform_hill_climb", "a", 1, budgets()[("uniform_hill_climb", "a")],
                      witnessed.relative_to(ROOT))
        witness.write(ROOT / "recipes" / "quadratot" / "witness_surrogate.json", DOC, [SECTION], SCRIPT,
                      {witnessed: how}, ROOT)


def main() -> None:
    if "--rank" in sys.argv[1:]:
        rank()
    if "--rank" in sys.argv[1:] or "--docs" in sys.argv[1:]:
        write_docs(json.loads(surrogate.SURROGATE.read_text()))
        print(f"wrote the {SECTION!r} section of {DOC.relative_to(ROOT)}")
        return
    fitted = fit()
    surrogate.SURROGATE.write_text(json.dumps(fitted, indent=1) + "\n")
    write_docs(fitted)
    print(f"wrote {surrogate.SURROGATE.relative_to(ROOT)} and the {SECTION!r} section of {DOC.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
