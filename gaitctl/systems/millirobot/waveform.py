"""The walking-gait field waveform (millirobot paper, Fig. 2a) and the coil currents that make it.

One period of 1/f, as fractions of the period:

    0.00-0.20  relaxed:        |B| ramps 0 -> 4 mT at alpha1 (the robot stays flat below 4 mT),
                               or to B_max when that is lower: no phase exceeds B_max
    0.20-0.40  front stance:   |B| rises 4 mT -> B_max at alpha1
    0.40-0.70  double -> back: the field rotates alpha1 -> alpha2 at B_max
    0.70-0.95  relaxing:       |B| falls B_max -> 0 at alpha2
    0.95-1.00  reset:          B = 0, so the angle can jump back to alpha1 without jerking

The field lies in the y-z plane at angle alpha from the y axis (counter-clockwise):
b = (0, |B| cos(alpha), |B| sin(alpha)). The controller samples it at 1.2 kHz.
"""

from __future__ import annotations

import numpy as np

CONTROL_RATE_HZ = 1200.0
RELAXED_FIELD_MT = 4.0
_RELAXED, _RISEN, _ROTATED, _FALLEN = 0.20, 0.40, 0.70, 0.95


def period_samples(f: float, rate: float = CONTROL_RATE_HZ) -> int:
    return max(8, int(round(rate / f)))


def field(b_max, alpha1_deg, alpha2_deg, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """|B| (mT) and angle (rad) at each phase in [0, 1); the parameters broadcast against it."""
    u = np.mod(phase, 1.0)
    relaxed = np.minimum(RELAXED_FIELD_MT, b_max)
    rise = relaxed + (b_max - relaxed) * (u - _RELAXED) / (_RISEN - _RELAXED)
    fall = b_max * (1 - (u - _ROTATED) / (_FALLEN - _ROTATED))
    magnitude = np.where(u < _RELAXED, relaxed * u / _RELAXED,
                         np.where(u < _RISEN, rise, np.where(u < _ROTATED, b_max, np.where(u < _FALLEN, fall, 0.0))))
    turn = alpha1_deg + (alpha2_deg - alpha1_deg) * (u - _RISEN) / (_ROTATED - _RISEN)
    angle = np.where(u < _RISEN, alpha1_deg, np.where(u < _ROTATED, turn, alpha2_deg))
    return magnitude, np.radians(angle)


def one_period(b_max: float, f: float, alpha1_deg: float, alpha2_deg: float,
               rate: float = CONTROL_RATE_HZ) -> tuple[np.ndarray, np.ndarray]:
    """One period sampled at `rate`: |B| (mT) and angle (rad)."""
    n = period_samples(f, rate)
    return field(b_max, alpha1_deg, alpha2_deg, np.arange(n) / n)


def field_vector(magnitude: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """(n x 3) field (mT) in the y-z plane."""
    return np.stack([np.zeros_like(magnitude), magnitude * np.cos(angle), magnitude * np.sin(angle)], axis=1)


def coil_currents(actuation: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n x 6) least-norm coil currents (A) giving field b (n x 3, mT) through the 3 x 6
    actuation matrix (mT per A) of three orthogonal coil pairs."""
    return b @ np.linalg.pinv(actuation).T


def produced_field(actuation: np.ndarray, currents: np.ndarray) -> np.ndarray:
    return currents @ actuation.T
