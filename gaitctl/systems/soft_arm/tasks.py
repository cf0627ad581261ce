"""Sensory targets y*(Phi_k) of the paper's experiments, (K, N) in mm; NaN marks a free output.

  double_loop   Section V-C: both tips follow a loop, one target per phase and tip. The
                proximal loop (radius 25 mm) and the distal loop (radius 45 mm, a quarter
                cycle behind) are of this simulator's making: the paper draws its targets in
                Fig. 2 without coordinates.
  reach         Section V-D/E: the distal tip at one phase (Phi_2 in the paper), anywhere else free.
The static reach point is the distal tip after two proximal chambers and one distal chamber
have held 90 kPa until the arm settled, as measured on the I-Support.
"""

from __future__ import annotations

import numpy as np

from gaitctl.rigs.trackers.targets import tracking_error as performance_error  # noqa: F401 (the paper's name)

from . import cpg
from .arm import P_MAX_KPA, Arm, hold

STATIC_REACH_PRESSURES = (P_MAX_KPA, P_MAX_KPA, 0.0, P_MAX_KPA, 0.0, 0.0)
N = 4


def dimension_names() -> list[str]:
    """The 48 gait parameters beta[m, k]: chamber m = 1..6 at sampling phase k = 1..8."""
    return [f"u{m}_{k}" for m in range(1, 7) for k in range(1, cpg.K + 1)]


def gait_from_params(params: dict) -> np.ndarray:
    """The base gait (M, K) in kPa from a trial's parameters."""
    return np.array([float(params[name]) for name in dimension_names()]).reshape(6, cpg.K)


def params_from_gait(gait: np.ndarray) -> dict[str, float]:
    return dict(zip(dimension_names(), (float(v) for v in np.ravel(gait))))


def static_reach(arm: Arm) -> np.ndarray:
    """The distal tip's XY (mm) at the static reach pressures."""
    return hold(arm, STATIC_REACH_PRESSURES)[2:]


def double_loop(k: int = cpg.K) -> np.ndarray:
    angle = 2 * np.pi * np.arange(1, k + 1) / k
    proximal = 25.0 * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    distal = 45.0 * np.stack([np.cos(angle - np.pi / 2), np.sin(angle - np.pi / 2)], axis=1)
    return np.concatenate([proximal, distal], axis=1)


def reach(point_mm: tuple[float, float], phase: int, k: int = cpg.K) -> np.ndarray:
    """The distal tip at `point_mm` at sampling phase `phase` (1..K); every other output free."""
    target = np.full((k, N), np.nan)
    target[phase - 1, 2:] = point_mm
    return target


def beyond_static(arm: Arm, beyond_mm: float) -> tuple[float, float]:
    """A point `beyond_mm` further from the rest position than the static reach point."""
    point = static_reach(arm)
    rest = hold(arm, np.zeros(6))[2:]
    away = (point - rest) / np.linalg.norm(point - rest)
    return tuple(float(v) for v in point + beyond_mm * away)


