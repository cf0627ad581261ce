"""What the real QuadraTot measured, and how far the simulator is from it.

The calibration points come from the robot's own logs (the 2010 runs in
tests/data/quadratot_logs/, copied from the QuadraTot repository's code/plot/):

- the random-search runs: 200 random SineModel5 gaits, each walked once. The simulator walks
  the same 200 gaits; their speed distributions are compared at fixed quantiles, and the two
  are compared gait by gait (Spearman's rank correlation);
- the explore-dimensions sweeps around vectors (a) and (b): each dimension stepped across its
  range with the others held, 20 runs a dimension. The simulator walks the same points; the
  agreement is the correlation of the two speed curves, dimension by dimension.

Every simulated walk has its own fixed seed (its index), so a statistic is a deterministic
function of the model's parameters and a fit can compare candidates on the same noise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from .logs import parse
from .space import PIXELS_PER_10S_TO_BODY_LENGTHS_PER_MIN, SINE5, SINE5_DIMENSIONS

QUANTILES = (0.25, 0.5, 0.75, 0.9, 0.975)
SWEEP_VECTORS = ("a", "b")


@dataclass
class RealData:
    random_params: list[dict[str, float]]
    random_speeds: np.ndarray  # body lengths/min
    sweeps: dict[str, tuple[list[dict[str, float]], np.ndarray]] = field(default_factory=dict)  # "a:wavelength"


def read_real(logs: str | Path) -> RealData:
    logs = Path(logs)
    params, speeds = [], []
    for path in sorted(logs.glob("log_random_*.txt")):
        for row in parse(path).rows:
            params.append(dict(zip(SINE5, row.params)))
            speeds.append(row.fitness * PIXELS_PER_10S_TO_BODY_LENGTHS_PER_MIN)
    data = RealData(params, np.array(speeds))
    for vector in SWEEP_VECTORS:
        rows = parse(logs / f"log_explore_{vector}.txt").rows
        for index, name in enumerate(SINE5):
            swept = [r for r in rows if r.point[0] == index]
            data.sweeps[f"{vector}:{name}"] = ([dict(zip(SINE5, r.params)) for r in swept],
                                               np.array([r.fitness * PIXELS_PER_10S_TO_BODY_LENGTHS_PER_MIN for r in swept]))
    return data


def simulate(params: list[dict[str, float]], body=None, first_seed: int = 0) -> np.ndarray:
    """Speeds of the simulated robot (its default options) walking each gait once, gait i
    with seed first_seed + i."""
    from gaitctl.core.space import ParameterSpace, SpaceSpec

    from .robot import Quadratot, QuadratotConfig

    robot = Quadratot(QuadratotConfig(), space=ParameterSpace.from_spec(SpaceSpec.model_validate({"dimensions": SINE5_DIMENSIONS})))
    robot.connect()
    if body is not None:
        robot.body = body
    return np.array([robot.execute(p, np.random.default_rng(first_seed + i)).truth for i, p in enumerate(params)])


#: seeds of the sweeps' walks start here, apart from the random gaits' 0..199
SWEEP_SEED = 1000


def walk_groups(real: RealData) -> list[tuple[str, list[dict[str, float]], int]]:
    """(name, gaits, seed of the first) of every group of calibration walks: "random", then
    each sweep ("a:wavelength"), seeded one after another from SWEEP_SEED."""
    groups, seed = [("random", real.random_params, 0)], SWEEP_SEED
    for key, (params, _) in real.sweeps.items():
        groups.append((key, params, seed))
        seed += len(params)
    return groups


@dataclass
class Agreement:
    """The simulator's statistics beside the robot's, and the residuals a fit minimises."""

    real_quantiles: list[float]
    sim_quantiles: list[float]
    real_above_5: float
    sim_above_5: float
    real_max: float
    sim_max: float
    random_spearman: float
    sweep_r: dict[str, float]

    def residuals(self) -> np.ndarray:
        # speeds span three decades: quantiles compared on a log scale (0.05 body lengths/min
        # is the tracker's resolution over a run), correlations by how far from 1 they are
        quantile = np.log((np.array(self.sim_quantiles) + 0.05) / (np.array(self.real_quantiles) + 0.05))
        return np.concatenate([quantile, [1 - self.random_spearman], 0.5 * (1 - np.array(list(self.sweep_r.values())))])


def agreement(real: RealData, random_sim: np.ndarray, sweep_sim: dict[str, np.ndarray]) -> Agreement:
    def r(a, b):
        return 0.0 if np.std(a) == 0 or np.std(b) == 0 else float(np.corrcoef(a, b)[0, 1])

    return Agreement(
        real_quantiles=[float(q) for q in np.quantile(real.random_speeds, QUANTILES)],
        sim_quantiles=[float(q) for q in np.quantile(random_sim, QUANTILES)],
        real_above_5=float(np.mean(real.random_speeds > 5)), sim_above_5=float(np.mean(random_sim > 5)),
        real_max=float(real.random_speeds.max()), sim_max=float(random_sim.max()),
        random_spearman=float(spearmanr(real.random_speeds, random_sim).statistic),
        sweep_r={key: r(real.sweeps[key][1], sweep_sim[key]) for key in real.sweeps})
