"""Sensory targets y*(Phi_k) of the paper's experiments, (K, N) in mm; NaN marks a free output.

  double_loop   Section V-C: both tips follow a loop, one target per phase and tip. The
                proximal loop (radius 25 mm) and the distal loop (radius 45 mm, a quarter
                cycle behind) are of this simulator's making: the paper draws its targets in
                Fig. 2 without coordinates.
  reach         Section V-D/E: the distal tip at one phase (Phi_2 in the paper), anywhere else free.
  off_centre_loop  both tips follow loops (radii 20 and 35 mm, the distal a quarter cycle
                behind) centred half way from their rest positions to their static reach
                point 1 positions: the loops of double_loop moved off the arm's axis.
  figure_eight  the distal tip traverses a figure-eight (Lissajous 1:2) once per cycle around its
                rest position, 50 mm along x and 30 mm along y: y runs at twice the cycle
                frequency, so its two lobes fall in one gait cycle; the proximal tip is free.
The static reach points are the distal tip after two proximal chambers and one distal chamber
have held 90 kPa until the arm settled, as measured on the I-Support (Section V-D: "For three
different points"); the paper gives neither the chambers nor the points, so here point 1 is
proximal chambers 1, 2 and distal chamber 1, and points 2 and 3 the same pattern turned by
120 and 240 deg (each module's chambers shifted by one, then two). Off-centre and figure-eight
targets are of this project's making; the paper names the loops of Fig. 2 only.
Every target is computed from the plant (`hold`), so it follows the plant configured.
"""

from __future__ import annotations

import numpy as np

from gaitctl.rigs.trackers.targets import tracking_error as performance_error  # noqa: F401 (the paper's name)

from . import cpg
from .arm import P_MAX_KPA, Arm, hold

STATIC_REACH_PRESSURES = (P_MAX_KPA, P_MAX_KPA, 0.0, P_MAX_KPA, 0.0, 0.0)
REACH_POINTS = 3
N = 4


def dimension_names() -> list[str]:
    """The 48 gait parameters beta[m, k]: chamber m = 1..6 at sampling phase k = 1..8."""
    return [f"u{m}_{k}" for m in range(1, 7) for k in range(1, cpg.K + 1)]


def gait_from_params(params: dict) -> np.ndarray:
    """The base gait (M, K) in kPa from a trial's parameters."""
    return np.array([float(params[name]) for name in dimension_names()]).reshape(6, cpg.K)


def params_from_gait(gait: np.ndarray) -> dict[str, float]:
    return dict(zip(dimension_names(), (float(v) for v in np.ravel(gait))))


def static_pressures(point: int = 1) -> np.ndarray:
    """The chamber pressures (6,) of static reach point 1..3: point 1's pattern, each module's
    chambers turned by (point - 1) x 120 deg."""
    if point not in range(1, REACH_POINTS + 1):
        raise ValueError(f"reach point {point}: there are points 1..{REACH_POINTS}")
    base = np.reshape(STATIC_REACH_PRESSURES, (2, 3))
    return np.roll(base, point - 1, axis=1).ravel()


def static_reach(arm: Arm, point: int = 1) -> np.ndarray:
    """The distal tip's XY (mm) at static reach point `point`'s pressures."""
    return hold(arm, static_pressures(point))[2:]


def double_loop(k: int = cpg.K) -> np.ndarray:
    return _loops(np.zeros(N), (25.0, 45.0), k)


def reach(point_mm: tuple[float, float], phase: int, k: int = cpg.K) -> np.ndarray:
    """The distal tip at `point_mm` at sampling phase `phase` (1..K); every other output free."""
    target = np.full((k, N), np.nan)
    target[phase - 1, 2:] = point_mm
    return target


def beyond_static(arm: Arm, beyond_mm: float, point: int = 1) -> tuple[float, float]:
    """A point `beyond_mm` further from the rest position than static reach point `point`."""
    static = static_reach(arm, point)
    rest = hold(arm, np.zeros(6))[2:]
    away = (static - rest) / np.linalg.norm(static - rest)
    return tuple(float(v) for v in static + beyond_mm * away)


def static_reference_error(arm: Arm, target: np.ndarray, point: int = 1) -> float:
    """The performance error of holding static reach point `point` against a reach `target`
    (K, N): what a gait must beat to reach beyond the static reach (beyond_mm^2 for the
    default target)."""
    held = np.tile(hold(arm, static_pressures(point)), (len(target), 1))
    return float(performance_error(held, target))


def _loops(centres: np.ndarray, radii: tuple[float, float], k: int) -> np.ndarray:
    angle = 2 * np.pi * np.arange(1, k + 1) / k
    proximal = centres[:2] + radii[0] * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    distal = centres[2:] + radii[1] * np.stack([np.cos(angle - np.pi / 2), np.sin(angle - np.pi / 2)], axis=1)
    return np.concatenate([proximal, distal], axis=1)


def off_centre_loop(arm: Arm, k: int = cpg.K) -> np.ndarray:
    """Both tips' loops centred half way from rest to static reach point 1 (see the module)."""
    rest = hold(arm, np.zeros(6))
    return _loops(rest + 0.5 * (hold(arm, static_pressures(1)) - rest), (20.0, 35.0), k)


def figure_eight(arm: Arm, k: int = cpg.K) -> np.ndarray:
    """The distal tip on x = 50 sin(theta), y = 30 sin(2 theta) around its rest position, theta
    half a sampling step off Phi_k so that no sample sits on the crossing; the proximal free."""
    theta = 2 * np.pi * np.arange(1, k + 1) / k + np.pi / k
    target = np.full((k, N), np.nan)
    target[:, 2:] = hold(arm, np.zeros(6))[2:] + np.stack([50.0 * np.sin(theta), 30.0 * np.sin(2 * theta)], axis=1)
    return target


