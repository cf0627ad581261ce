"""What the millirobot paper measured of robots 1-3, and the model's statistics compared with it.

The calibration points are the paper's own numbers: Table I (each robot's two learnt optima,
mean +- std of 5 repeats), Table II (robot 1 on sandpaper), the shape of Fig. 2b (stride
against f at the hand-tuned field rises to an interior peak and falls: the curve is
non-monotonic) and P_LR without the prior (the mean stride of a learning run's 20 experiments
from the hand-tuned start). The hand-tuned set's 1.57 +- 0.38 mm is the robot of the paper's
reference [14], not robots 1-3, and is no calibration point. `recipes/millirobot/fit_model.py`
fits the model's free parameters to them and writes `calibration.json`, which `model` loads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import model, waveform

HAND_TUNED = (10.0, 11.0, 30.0, 60.0)
HAND_TUNED_PAPER = (1.57, 0.38)  # mm, mean and std: the robot of [14] at the hand-tuned set (Table I)
#: P_LR without and with the transferred prior (mm, means over 60 experiments) and the gain (%)
PAPER_P_LR = {1: (1.07, 1.45, 35.5), 2: (1.21, 1.56, 29.3), 3: (0.75, 1.43, 91.0)}
#: the std of the 60 experiments' strides without the prior (mm): how widely the learner's strides spread
PAPER_P_LR_STD = {1: 0.80, 2: 0.88, 3: 0.64}


@dataclass(frozen=True)
class Point:
    label: str
    replica: int
    surface: str
    theta: tuple[float, float, float, float]  # B_max (mT), f (Hz), alpha1, alpha2 (deg)
    mean_mm: float
    std_mm: float


TABLE_I = [
    Point("Table I, robot 1, no prior", 1, "smooth", (9, 10, 21, 61), 2.25, 0.17),
    Point("Table I, robot 1, prior", 1, "smooth", (12, 8, 20, 65), 2.68, 0.34),
    Point("Table I, robot 2, no prior", 2, "smooth", (11, 8, 27, 65), 3.06, 0.38),
    Point("Table I, robot 2, prior", 2, "smooth", (9, 10, 32, 73), 2.73, 0.24),
    Point("Table I, robot 3, no prior", 3, "smooth", (10, 10, 19, 80), 2.52, 0.27),
    Point("Table I, robot 3, prior", 3, "smooth", (12, 18, 10, 80), 3.35, 0.08),
]
TABLE_II = [
    Point("Table II, smooth optimum on sandpaper", 1, "rough", (12, 8, 20, 65), 0.93, 0.26),
    Point("Table II, rough optimum", 1, "rough", (11, 2, 10, 76), 1.15, 0.15),
]
POINTS = TABLE_I + TABLE_II
TOLERANCE = 0.15  # the bound on how far the best of a grid may exceed a robot's best measured stride
MODEL_FLOOR = 0.10  # relative error a point's std is widened by: the model is not exact even where the paper's std is small
FIG_2B_HZ = (2, 4, 6, 8, 10, 11, 12, 14, 16, 18, 20)
#: a coarse sweep of the paper's space: no robot's optimum there may beat its Table I best by much
COARSE = {"B_max": (9, 12), "f": (1, 2, 4, 8, 10, 12, 14, 16, 18, 20), "alpha1": (10, 20, 30, 40),
          "alpha2": (50, 60, 70, 80)}
#: the dense subset of the paper's grid the fit's landscape statistics use: every B_max and f of
#: the grid, the angles every 5 degrees (the full grid has them every degree)
STATISTIC_GRID = {"B_max": tuple(range(5, 13)), "f": (0.5, 0.75, 1, 1.25, 1.5, 1.75, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20),
                  "alpha1": tuple(range(10, 51, 5)), "alpha2": tuple(range(40, 81, 5))}
LEARNT_FRACTION = 0.1  # P_LR's statistic: the mean stride of the best tenth of the grid
STATISTIC_SAMPLES = 240  # samples per period for grid statistics (the robot plays 1.2 kHz: up to 2,400)


def mean_stride(body: model.Body, surface: model.Surface, thetas, samples: int | None = None) -> np.ndarray:
    """Noise-free expected stride (mm/step) at each theta: the steady stride, less the steps
    the surface traps. Thetas of one frequency share one batched FFT. `samples` caps the samples
    per period (None: the controller's 1.2 kHz, as the robot plays it)."""
    thetas = np.asarray(thetas, dtype=float).reshape(-1, 4)
    out = np.empty(len(thetas))
    for f in np.unique(thetas[:, 1]):
        rows = np.flatnonzero(thetas[:, 1] == f)
        n = waveform.period_samples(f) if samples is None else min(samples, waveform.period_samples(f))
        b, a1, a2 = (thetas[rows, i][:, None] for i in (0, 2, 3))
        magnitude, angle = waveform.field(b, a1, a2, np.arange(n) / n)
        cycle = model.steady_cycle(body, surface, f, magnitude, angle)
        out[rows] = cycle.stride * (1 - model.trap_probability(surface, f, cycle))
    return out


def _grid(levels: dict) -> np.ndarray:
    grid = np.array(np.meshgrid(*levels.values(), indexing="ij")).reshape(4, -1).T
    return grid[grid[:, 3] - grid[:, 2] >= 3]


def coarse_grid() -> np.ndarray:
    return _grid(COARSE)


def statistic_grid() -> np.ndarray:
    return _grid(STATISTIC_GRID)


@dataclass(frozen=True)
class Landscape:
    """Statistics of one robot's noise-free stride over the statistic grid."""

    best: float  # the grid's largest stride
    learnt: float  # mean of its best LEARNT_FRACTION: the statistic P_LR is fitted by
    backward: float  # mean backward stride (mm, over the whole grid, forward points counting 0)

    @classmethod
    def of(cls, strides: np.ndarray) -> Landscape:
        top = np.sort(strides)[-max(1, int(round(LEARNT_FRACTION * strides.size))):]
        return cls(float(strides.max()), float(top.mean()), float(np.clip(-strides, 0, None).mean()))


def landscape(body: model.Body, surface: model.Surface, grid: np.ndarray | None = None) -> Landscape:
    grid = statistic_grid() if grid is None else grid
    return Landscape.of(mean_stride(body, surface, grid, samples=STATISTIC_SAMPLES))


def fig_2b(body: model.Body) -> np.ndarray:
    return mean_stride(body, model.SURFACES["smooth"], [(10, f, 30, 60) for f in FIG_2B_HZ])


def point_residuals(bodies: dict[int, model.Body], surfaces: dict[str, model.Surface],
                    points=POINTS) -> list[tuple[Point, float]]:
    """(point, model's mean stride) for each calibration point."""
    return [(p, float(mean_stride(bodies[p.replica], surfaces[p.surface], [p.theta])[0])) for p in points]


def shape_residuals(body: model.Body) -> np.ndarray:
    """Zero when Fig. 2b's curve peaks inside 2-20 Hz and falls at least 30 % by 20 Hz (the
    paper reports only that it is non-monotonic with an interior peak)."""
    curve = fig_2b(body)
    peak = curve[1:-1].max()
    return np.array([max(0.0, curve[0] - 0.85 * peak), max(0.0, curve[-1] - 0.7 * peak)]) / 0.1


def simulated_repeats(bodies, surfaces, spread: float, repeats: int = 40,
                      points=POINTS) -> list[tuple[Point, float, float]]:
    """(point, mean, std) of `repeats` trials of the simulated robot (perturbations, steps,
    camera) at each calibration point, with that trial-to-trial spread."""
    from dataclasses import replace

    out = []
    for i, p in enumerate(points):
        robot = simulated_robot(p.replica, p.surface)
        robot.body, robot.surface = replace(bodies[p.replica], trial_spread=spread), surfaces[p.surface]
        rng = np.random.default_rng(np.random.SeedSequence([7, i]))
        strides = [robot.execute(dict(zip(("B_max", "f", "alpha1", "alpha2"), p.theta)), rng).truth
                   for _ in range(repeats)]
        out.append((p, float(np.mean(strides)), float(np.std(strides, ddof=1))))
    return out


def simulated_robot(replica: int, surface: str = "smooth"):
    """The robot kind `millirobot` on the simulated rig, connected."""
    from gaitctl.core.recipe import load_recipe

    from .robot import Millirobot, MillirobotConfig

    root = Path(__file__).resolve().parents[3]
    space = load_recipe(root / "recipes" / "millirobot_space.yaml").space
    robot = Millirobot(MillirobotConfig(replica=replica, surface=surface,
                                        profile=str(root / "hardware_profiles" / "millirobot_sim.yaml")), space=space)
    robot.connect()
    return robot
