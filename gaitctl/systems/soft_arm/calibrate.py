"""Fit the simulator's timing to the paper's measurements, and print the residuals.

    python -m gaitctl.systems.soft_arm.calibrate

The paper reports two dynamic quantities of the I-Support, and the simulator has two timing
parameters that set them, fitted here by least squares (the other parameters are stated in
docs/soft_arm.md with their sources):

  response delay   0.35 s: the lag at which the correlation between |u(t) - mean u| and
                   |y(t) - mean y| peaks during motor babbling (Section V-D, Fig. 6)
                   -> the pneumatic lag tau_p (the transport delay, a few metres of
                   tubing and the valves' switching, is set to 0.03 s: it moves in steps of
                   one 10 ms sample, which a gradient cannot follow)
  resonance        "resonant behavior" at the gait cycle T = 2 pi / 4.5 rad/s = 1.40 s (Section
                   V-B): the period at which a sinusoidal gait moves the distal tip most
                   -> the bending mode's natural frequency w0
Two equations in two unknowns: the residuals say how exactly the fit is met, not how good
the model is; where the model is unsure, docs/soft_arm.md says so.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from . import cpg
from .arm import Arm, tips

DELAY_S = 0.35
RESONANT_PERIOD_S = 2 * np.pi / cpg.OMEGA
_DT = 0.01


def response_delay(arm: Arm, cycles: int = 60, seed: int = 0) -> float:
    """The Fig. 6 measure: lag (s) of the peak correlation of the command and tip deviation norms
    while babbling (15 kPa) around a mid-pressure gait."""
    rng = np.random.default_rng(seed)
    gaits = np.clip(45.0 + rng.normal(0, 15.0, (cycles, 6, cpg.K)), 0, 90)
    t = np.arange(int(cycles * cpg.period() / _DT)) * _DT
    u = cpg.commands(gaits, cpg.phase(t))
    y = tips(arm, u, _DT)[len(t) // 10:]
    lags, corr = lagged_correlation(u[len(t) // 10:], y, _DT)
    return float(_peak(lags, corr))


def lagged_correlation(u: np.ndarray, y: np.ndarray, dt: float, longest_s: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Correlation of |u(t) - mean u| with |y(t + lag) - mean y| for lags 0..longest_s (s)."""
    a = np.linalg.norm(u - u.mean(axis=0), axis=1)
    b = np.linalg.norm(y - y.mean(axis=0), axis=1)
    lags = np.arange(0, int(longest_s / dt))
    return lags * dt, np.array([np.corrcoef(a[:len(a) - lag], b[lag:])[0, 1] for lag in lags])


def amplitude(arm: Arm, period_s: float, cycles: int = 12) -> float:
    """Peak-to-peak distal-tip travel (mm) in steady state under a rotating sinusoidal gait."""
    t = np.arange(int(cycles * period_s / _DT)) * _DT
    angle = 2 * np.pi * t[:, None] / period_s - 2 * np.pi * np.arange(3) / 3
    u = np.concatenate([45 + 20 * np.cos(angle), 45 + 20 * np.cos(angle)], axis=1)
    y = tips(arm, u, _DT)[len(t) // 2:, 2:]
    return float(np.ptp(y[:, 0]) + np.ptp(y[:, 1])) / 2


def resonant_period(arm: Arm) -> float:
    periods = np.linspace(0.8, 2.4, 33)
    gains = np.array([amplitude(arm, p) for p in periods])
    return float(_peak(periods, gains))


def _peak(x: np.ndarray, y: np.ndarray) -> float:
    """The maximum of y, refined by a parabola through its neighbours."""
    i = int(np.clip(np.argmax(y), 1, len(y) - 2))
    a, b, c = y[i - 1], y[i], y[i + 1]
    shift = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) != 0 else 0.0
    return float(x[i] + shift * (x[1] - x[0]))


def residuals(arm: Arm) -> np.ndarray:
    return np.array([response_delay(arm) - DELAY_S, resonant_period(arm) - RESONANT_PERIOD_S])


def fit(start: Arm = Arm()) -> tuple[Arm, np.ndarray]:
    def cost(x):
        return residuals(replace(start, lag_s=x[0], natural_rad_s=x[1]))

    found = least_squares(cost, [start.lag_s, start.natural_rad_s], bounds=([0.005, 2.0], [0.5, 12.0]), diff_step=0.1)
    fitted = replace(start, lag_s=float(found.x[0]), natural_rad_s=float(found.x[1]))
    return fitted, residuals(fitted)


def main() -> None:
    before = residuals(Arm())
    fitted, after = fit()
    print(f"defaults:  delay {before[0] + DELAY_S:.3f} s, resonant period {before[1] + RESONANT_PERIOD_S:.3f} s")
    print(f"fitted:    lag_s = {fitted.lag_s:.4f}, natural_rad_s = {fitted.natural_rad_s:.4f}")
    print(f"residuals: delay {after[0]:+.4f} s (target {DELAY_S} s), "
          f"resonant period {after[1]:+.4f} s (target {RESONANT_PERIOD_S:.3f} s)")


if __name__ == "__main__":
    main()
