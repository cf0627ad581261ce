"""Fit the three frontal-plane numbers the paper does not give (contact spacing, rolling
resistance, sagittal coupling) to three it does, and print the residuals:

    the passive walker rocks at 0.8 Hz (one return-map step 1.25 s) at the desired gait;
    the desired gait, 1.0 rad/s at the crossing, is the passive walker's down a 0.03 rad ramp;
    passive walking down a 0.027 rad ramp has largest return-map eigenvalue 0.88.

    python -m gaitctl.systems.biped.calibrate      # writes docs/biped_calibration.json
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from .model import FLAT, Body, Terrain
from .returnmap import fixed_point, slope
from .tiles import passive
from .walker import Noise, State, Walker

TARGETS = {"step_period_s": 1 / 0.8, "fixed_point_0.03_rad_s": 1.0, "eigenvalue_0.027": 0.88}
_FREE = ("half_spacing", "rolling_damping", "sagittal_coupling")


def predictions(body: Body) -> dict[str, float]:
    walker = Walker(body, noise=Noise(0.0, 0.0, 0.0))
    policy = passive()
    step, _ = walker.step(State.crossing(1.0), policy, FLAT, np.random.default_rng(0))
    ramp = Terrain(ramp=0.027)
    point = fixed_point(walker, policy, ramp)
    return {"step_period_s": step.duration,
            "fixed_point_0.03_rad_s": fixed_point(walker, policy, Terrain(ramp=0.03)) or 0.0,
            "eigenvalue_0.027": slope(walker, policy, ramp, point) if point else 0.0}


def residuals(x: np.ndarray, base: Body) -> np.ndarray:
    got = predictions(replace(base, **dict(zip(_FREE, x))))
    return np.array([(got[k] - v) / v for k, v in TARGETS.items()])


def fit(base: Body = Body()) -> tuple[Body, dict[str, float]]:
    start = np.array([getattr(base, name) for name in _FREE])
    result = least_squares(residuals, start, args=(base,), bounds=([0.002, 0.0, 0.0], [0.1, 1.0, 1.0]),
                           diff_step=1e-3, x_scale=[0.01, 0.05, 0.1])
    body = replace(base, **dict(zip(_FREE, result.x)))
    return body, predictions(body)


def main(out: str = "docs/biped_calibration.json") -> None:
    body, got = fit()
    report = {"fitted": {k: getattr(body, k) for k in _FREE}, "body": asdict(body),
              "targets": TARGETS, "model": got,
              "relative_residuals": {k: (got[k] - v) / v for k, v in TARGETS.items()}}
    Path(out).write_text(json.dumps(report, indent=2) + "\n")
    for key, target in TARGETS.items():
        print(f"{key:28s} target {target:7.4f}  model {got[key]:7.4f}  residual {(got[key] - target) / target:+.2%}")
    print("fitted:", ", ".join(f"{k} = {getattr(body, k):.5g}" for k in _FREE))


if __name__ == "__main__":
    main(*sys.argv[1:])
