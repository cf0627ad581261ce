"""What the millirobot paper measured, and how far the model is from it.

The calibration points are the paper's own numbers: Table I (each robot's two learnt optima,
mean +- std of 5 repeats), the hand-tuned set of [14] (1.57 +- 0.38 mm), the shape of Fig. 2b
(stride against f at the hand-tuned field rises to an interior peak and falls: the curve is
non-monotonic) and Table II (robot 1 on sandpaper). `residuals` puts model and paper side by
side; `recipes/millirobot/fit_model.py` fits the model's free parameters to them with scipy
and writes `calibration.json`, which `model` loads.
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
#: the robot of [14] at its hand-tuned set; the replicas are held to it within its std
HAND = [Point(f"hand-tuned set, robot {r}", r, "smooth", HAND_TUNED, *HAND_TUNED_PAPER) for r in (1, 2, 3)]
TABLE_II = [
    Point("Table II, smooth optimum on sandpaper", 1, "rough", (12, 8, 20, 65), 0.93, 0.26),
    Point("Table II, rough optimum", 1, "rough", (11, 2, 10, 76), 1.15, 0.15),
]
POINTS = TABLE_I + HAND + TABLE_II
TOLERANCE = 0.15  # a Table I point is matched when the model is within 15 % of the paper's S
FIG_2B_HZ = (2, 4, 6, 8, 10, 11, 12, 14, 16, 18, 20)
#: a coarse sweep of the paper's space: no robot's optimum there may beat its Table I best by much
COARSE = {"B_max": (9, 12), "f": (1, 2, 4, 8, 10, 12, 14, 16, 18, 20), "alpha1": (10, 20, 30, 40),
          "alpha2": (50, 60, 70, 80)}


def mean_stride(body: model.Body, surface: model.Surface, thetas) -> np.ndarray:
    """Noise-free expected stride (mm/step) at each theta: the steady stride, less the steps
    the surface traps. Thetas of one frequency share one batched FFT."""
    thetas = np.asarray(thetas, dtype=float).reshape(-1, 4)
    out = np.empty(len(thetas))
    for f in np.unique(thetas[:, 1]):
        rows = np.flatnonzero(thetas[:, 1] == f)
        n = waveform.period_samples(f)
        b, a1, a2 = (thetas[rows, i][:, None] for i in (0, 2, 3))
        magnitude, angle = waveform.field(b, a1, a2, np.arange(n) / n)
        cycle = model.steady_cycle(body, surface, f, magnitude, angle)
        out[rows] = cycle.stride * (1 - model.trap_probability(surface, f, cycle))
    return out


def coarse_grid() -> np.ndarray:
    grid = np.array(np.meshgrid(*COARSE.values(), indexing="ij")).reshape(4, -1).T
    return grid[grid[:, 3] - grid[:, 2] >= 3]


def fig_2b(body: model.Body) -> np.ndarray:
    return mean_stride(body, model.SURFACES["smooth"], [(10, f, 30, 60) for f in FIG_2B_HZ])


def point_residuals(bodies: dict[int, model.Body], surfaces: dict[str, model.Surface],
                    points=POINTS) -> list[tuple[Point, float]]:
    """(point, model's mean stride) for each calibration point."""
    return [(p, float(mean_stride(bodies[p.replica], surfaces[p.surface], [p.theta])[0])) for p in points]


def shape_residuals(body: model.Body, surface: model.Surface, best_mm: float) -> np.ndarray:
    """Zero when Fig. 2b's curve peaks inside 2-20 Hz and falls at least 30 % by 20 Hz, and
    when nothing on the coarse sweep beats the best measured optimum by more than 15 % or comes
    near the body length (the paper's bound on any stride)."""
    curve = fig_2b(body)
    peak = curve[1:-1].max()
    rises = max(0.0, curve[0] - 0.85 * peak)
    falls = max(0.0, curve[-1] - 0.7 * peak)
    cap = min((1 + TOLERANCE) * best_mm, 0.95 * body.length_mm)
    beyond = max(0.0, mean_stride(body, surface, coarse_grid()).max() - cap)
    return np.array([rises, falls, beyond]) / 0.1


def simulated_repeats(bodies, surfaces, spread: float, repeats: int = 40) -> list[tuple[Point, float, float]]:
    """(point, mean, std) of `repeats` trials of the simulated robot (perturbations, steps,
    camera) at each calibration point, with that trial-to-trial spread."""
    from dataclasses import replace

    from gaitctl.core.recipe import load_recipe

    from .robot import Millirobot, MillirobotConfig

    root = Path(__file__).resolve().parents[3]
    space = load_recipe(root / "recipes" / "millirobot_space.yaml").space
    out = []
    for i, p in enumerate(POINTS):
        robot = Millirobot(MillirobotConfig(replica=p.replica, surface=p.surface,
                                            profile=str(root / "hardware_profiles" / "millirobot_sim.yaml")), space=space)
        robot.connect()
        robot.body, robot.surface = replace(bodies[p.replica], trial_spread=spread), surfaces[p.surface]
        rng = np.random.default_rng(np.random.SeedSequence([7, i]))
        strides = [robot.execute(dict(zip(("B_max", "f", "alpha1", "alpha2"), p.theta)), rng).truth
                   for _ in range(repeats)]
        out.append((p, float(np.mean(strides)), float(np.std(strides, ddof=1))))
    return out


def table_markdown(fitted: dict) -> str:
    """The paper vs simulator table of every calibration point, from calibration.json."""
    rows = ["| calibration point | theta (B_max, f, alpha1, alpha2) | paper S (mm) | simulator, noise-free (mm) "
            "| residual (fitted) | simulated robot, 40 trials (mm) | its residual |\n", "|---|---|---|---|---|---|---|\n"]
    for p, r in zip(POINTS, fitted["residuals"]):
        theta = ", ".join(f"{v:g}" for v in p.theta)
        rows.append(f"| {p.label} | {theta} | {p.mean_mm:.2f} ± {p.std_mm:.2f} | {r['model_mm']:.2f} | "
                    f"{100 * r['relative']:+.1f} % | {r['measured_mm']:.2f} ± {r['measured_std_mm']:.2f} | "
                    f"{100 * (r['measured_mm'] / p.mean_mm - 1):+.1f} % |\n")
    rows.append("\nFig. 2b at the hand-tuned field (10 mT, 30°, 60°), noise-free simulator S (mm) against f (Hz):\n\n")
    rows.append("| robot | " + " | ".join(f"{f:g}" for f in FIG_2B_HZ) + " |\n")
    rows.append("|---|" + "---|" * len(FIG_2B_HZ) + "\n")
    for robot, curve in fitted["fig_2b"].items():
        rows.append(f"| {robot} | " + " | ".join(f"{v:.2f}" for v in curve) + " |\n")
    return "".join(rows)
