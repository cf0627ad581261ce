"""QuadraTot's motion models: parameters -> a function from time to nine servo positions.

Servo order: the inner joints of the four legs (front left, front right, back left, back
right), their outer joints in the same order, then the centre hip. Positions are AX-12 units
(0-1023). With s(t) = amplitude sin(2 pi t / wavelength), SineModel5 commands, as the
original SineModel5 does (code/SineModel.py of the QuadraTot repository):

    inner = 800 + m s(t)           outer = 40 + scale m s(t)           centre = 512

with the leg multipliers m of the original: front left left_right, front right front_back,
back left left_right x front_back, back right 1. (The original sets the front legs to
front_back times the back legs, then the left legs to left_right times the right legs, in
that order, so the front left leg ends up with left_right alone.) The rest pose (inner 800,
outer 40) lies outside the crop limits, as in the original: the servo safety layer clamps
it, so a gait pushes against the limits for part of each cycle. SineModel7 adds a phase
shift for the outer joints and one for the back legs.
"""

from __future__ import annotations

import numpy as np

INNER_OFFSET, OUTER_OFFSET, CENTRE = 800.0, 40.0, 512.0
BACK = np.array([0.0, 0.0, 1.0, 1.0])  # front left, front right, back left, back right
SERVOS = ["inner_fl", "inner_fr", "inner_bl", "inner_br", "outer_fl", "outer_fr", "outer_bl", "outer_br", "centre"]


def leg_multipliers(front_back: float, left_right: float) -> np.ndarray:
    """The original's m per leg: front left, front right, back left, back right."""
    return np.array([left_right, front_back, left_right * front_back, 1.0])


def sine_model5(params: dict[str, float], t: np.ndarray) -> np.ndarray:
    """(len(t) x 9) commanded positions."""
    return sine_model7({**params, "outer_phase": 0.0, "back_phase": 0.0}, t)


def sine_model7(params: dict[str, float], t: np.ndarray) -> np.ndarray:
    params = {k: float(v) for k, v in params.items()}
    t = np.asarray(t, dtype=float)[:, None]
    m = leg_multipliers(params["front_back"], params["left_right"])
    omega = 2 * np.pi / params["wavelength"]
    back_shift = BACK * params["back_phase"]
    inner = INNER_OFFSET + m * params["amplitude"] * np.sin(omega * t + back_shift)
    outer = OUTER_OFFSET + params["scale"] * m * params["amplitude"] * np.sin(omega * t + back_shift + params["outer_phase"])
    centre = np.full((len(t), 1), CENTRE)
    return np.concatenate([inner, outer, centre], axis=1)


MODELS = {"sine5": sine_model5, "sine7": sine_model7}


def substrate_controller(weights: list[list[float]], t: np.ndarray, low: np.ndarray, high: np.ndarray,
                         period: float) -> np.ndarray:
    """The network a HyperNEAT CPPN painted: servo i at mid_i + half_i tanh(sum_j w_ij in_j(t)),
    with inputs sin and cos of the gait phase and a bias."""
    phase = 2 * np.pi * np.asarray(t, dtype=float)[:, None] / period
    inputs = np.concatenate([np.sin(phase), np.cos(phase), np.ones_like(phase)], axis=1)
    drive = np.tanh(inputs @ np.asarray(weights, dtype=float).T)
    return (low + high) / 2 + (high - low) / 2 * drive
