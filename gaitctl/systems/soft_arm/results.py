"""The soft arm runs as the paper's report reads them: each run's iterations (errors measured and
predicted, the models and gaits), and what the figures compute from them."""


from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gaitctl.report.intervals import mean_half_width
from gaitctl.runs.log import load_artifact
from gaitctl.runs.sources import SourceRun

from . import calibrate, cpg, forward_model, tasks


@dataclass
class Iteration:
    trial: int
    gait: np.ndarray
    measured: float
    predicted: float | None
    model: forward_model.PhaseModels
    recording: dict[str, np.ndarray]
    selected: list[str]


@dataclass
class ArmRun:
    path: str
    task: str
    strategy: str
    target: np.ndarray
    iterations: list[Iteration] = field(default_factory=list)

    def matrix(self) -> tuple[np.ndarray, np.ndarray]:
        """Estimation error of model c on dataset c' (mm^2) and the base-gait differences (kPa^2)."""
        data = [forward_model.dataset(i.recording["gaits"], i.recording["commands"], i.recording["tips"])
                for i in self.iterations]
        error = np.array([[forward_model.estimation_error(i.model, d) for d in data] for i in self.iterations])
        gaits = np.array([i.gait.ravel() for i in self.iterations])
        return error, ((gaits[:, None] - gaits[None]) ** 2).sum(axis=2)

    def correlation(self) -> float:
        error, difference = self.matrix()
        return float(np.corrcoef(error.ravel(), difference.ravel())[0, 1])


def _load(run: SourceRun) -> ArmRun | None:
    recipe = run.recipe
    if recipe["robot"]["kind"] != "soft_arm" or recipe["optimiser"]["kind"] != "cpg_bootstrap":
        return None
    out = ArmRun(run.path, recipe["robot"].get("task", "double_loop"),
                 recipe["optimiser"].get("strategy", "select-last-three"), np.empty(0))
    for trial, record in sorted(run.state.final.items()):
        learnt = run.state.learnt.get(trial)
        if record["status"] != "completed" or learnt is None:
            continue
        repeat = record["repeats"][-1]
        out.target = np.array(repeat["observations"]["target"], dtype=float)
        model = forward_model.from_arrays({a["name"]: load_artifact(run.path, a) for a in learnt["artifacts"]})
        out.iterations.append(Iteration(trial, tasks.gait_from_params(record["params"]), -record["score"],
                                        learnt.get("predicted_error"), model,
                                        {a["name"]: load_artifact(run.path, a) for a in repeat["artifacts"]},
                                        learnt.get("selected", [])))
    return out if out.iterations else None


@dataclass
class SoftArmReport:
    runs: list[ArmRun]

    def by_task(self) -> dict[str, list[ArmRun]]:
        groups: dict[str, list[ArmRun]] = {}
        for run in self.runs:
            groups.setdefault(f"{run.task} ({run.strategy})", []).append(run)
        return groups


def extract(runs: list[SourceRun]) -> SoftArmReport | None:
    loaded = [r for r in (_load(run) for run in runs) if r is not None]
    return SoftArmReport(loaded) if loaded else None


def summary(report: SoftArmReport) -> dict[str, dict[str, Any]]:
    out = {}
    for name, runs in report.by_task().items():
        first = [r.iterations[0].measured for r in runs]
        last = [r.iterations[-1].measured for r in runs]
        best = [min(i.measured for i in r.iterations) for r in runs]
        correlations = [r.correlation() for r in runs if len(r.iterations) > 2]
        out[name] = {"runs": len(runs), "iterations": [len(r.iterations) for r in runs],
                     "first": mean_half_width(first), "last": mean_half_width(last), "best": mean_half_width(best),
                     "improved": sum(b < a for a, b in zip(first, last)),
                     "correlation": mean_half_width(correlations) if correlations else None,
                     "positive_correlations": sum(c > 0 for c in correlations)}
    return out


def predicted_response(model: forward_model.PhaseModels, gait: np.ndarray, rng: np.random.Generator,
                       repeats: int = 10) -> np.ndarray:
    """Fig. 6: mean magnitude (mm) of the change F predicts d = 0..K-1 phases after one random
    change of the command of a phase of the base gait, over phases and `repeats` changes."""
    base = model.predict_gaits(gait[None])[0]
    response = np.zeros(cpg.K)
    for _ in range(repeats):
        for k in range(cpg.K):
            changed = cpg.repeated_windows(gait[None])[0].reshape(cpg.K, cpg.K * cpg.J, 6).copy()
            value = rng.uniform(0, 90, 6)
            for d in range(cpg.K):  # phase k + d sees the change d crossings back in its window
                changed[(k + d) % cpg.K, -1 - d] = value
            moved = model.predict(changed.reshape(1, cpg.K, -1))[0]
            response += np.array([np.linalg.norm(moved[(k + d) % cpg.K] - base[(k + d) % cpg.K]) for d in range(cpg.K)])
    return response / (repeats * cpg.K)


def measured_lag(recording: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    commands, tips = recording["commands"], recording["tips"]
    dt = float(commands[1, 0] - commands[0, 0])
    return calibrate.lagged_correlation(commands[:, 2:], tips[:, 1:], dt)
