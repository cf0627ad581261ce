"""Fits the millirobot model's free parameters to the paper's measurements (scipy least
squares) and writes them, with the residuals, to gaitctl/systems/millirobot/calibration.json.

    python recipes/millirobot/fit_model.py        # from the repository root; a few minutes

Each replica is fitted on its own (its Table I optima, the hand-tuned set, Fig. 2b's shape,
no much better optimum elsewhere), then the sandpaper surface on the fitted robot 1 (Table
II), then the trial-to-trial spread to the paper's repeat stds. Starting values are the
hand-set replicas the model had before; bounds keep every parameter physical.
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from gaitctl.systems.millirobot import calibration as cal  # noqa: E402
from gaitctl.systems.millirobot import model  # noqa: E402

#: free parameters of a replica and their bounds
BODY_BOUNDS = {
    "natural_hz": (4.0, 40.0), "damping": (0.1, 1.0), "magnetisation": (0.75, 1.3), "axis_deg": (25.0, 70.0),
    "arch_gain": (0.3, 0.95), "foot_ratio": (0.5, 2.0), "roll_tilt": (0.2, 1.5), "tilt_width_deg": (5.0, 40.0),
    "sharpness": (0.5, 8.0),
}
MAX_EVALUATIONS = 25  # iterations: each also costs one model sweep per parameter (the Jacobian)
SURFACE_BOUNDS = {"sharpness_scale": (0.2, 2.0), "sink": (0.2, 1.0), "trap_hazard": (0.0, 3.0), "lift0": (0.05, 2.0)}


def _with(obj, bounds, x):
    return replace(obj, **dict(zip(bounds, map(float, x))))


def _point_terms(pairs) -> list[float]:
    return [(got - p.mean_mm) / (cal.TOLERANCE * p.mean_mm if p.label.startswith("Table") else p.std_mm)
            for p, got in pairs]


def fit_body(replica: int, start: model.Body) -> model.Body:
    smooth = model.SURFACES["smooth"]
    points = [p for p in cal.TABLE_I + cal.HAND if p.replica == replica]
    best = max(p.mean_mm for p in points)
    x0 = np.array([getattr(start, k) for k in BODY_BOUNDS])
    width = np.array([hi - lo for lo, hi in BODY_BOUNDS.values()])

    def residuals(x):
        body = _with(start, BODY_BOUNDS, x)
        pairs = cal.point_residuals({replica: body}, {"smooth": smooth}, points)
        return np.concatenate([_point_terms(pairs), cal.shape_residuals(body, smooth, best), 0.05 * (x - x0) / width])

    lo, hi = np.array(list(BODY_BOUNDS.values())).T
    result = least_squares(residuals, np.clip(x0, lo, hi), bounds=(lo, hi), x_scale=width, diff_step=1e-3,
                           max_nfev=MAX_EVALUATIONS, verbose=1)
    return _with(start, BODY_BOUNDS, result.x)


def fit_surface(body: model.Body, start: model.Surface) -> model.Surface:
    x0 = np.array([getattr(start, k) for k in SURFACE_BOUNDS])
    width = np.array([hi - lo for lo, hi in SURFACE_BOUNDS.values()])

    def residuals(x):
        surface = _with(start, SURFACE_BOUNDS, x)
        pairs = cal.point_residuals({1: body}, {"rough": surface}, cal.TABLE_II)
        beyond = max(0.0, cal.mean_stride(body, surface, cal.coarse_grid()).max() - 1.15 * (1 + cal.TOLERANCE))
        return np.concatenate([_point_terms(pairs), [beyond / 0.1], 0.05 * (x - x0) / width])

    lo, hi = np.array(list(SURFACE_BOUNDS.values())).T
    result = least_squares(residuals, np.clip(x0, lo, hi), bounds=(lo, hi), x_scale=width, diff_step=1e-3,
                           max_nfev=MAX_EVALUATIONS, verbose=1)
    return _with(start, SURFACE_BOUNDS, result.x)


def fit_spread(bodies, surfaces) -> float:
    """The trial-to-trial spread that, added to what the model already varies (posture, steps,
    camera), gives the paper's repeat stds: their root mean square, relative to each mean."""
    target = np.sqrt(np.mean([(p.std_mm / p.mean_mm) ** 2 for p in cal.POINTS]))
    inherent = np.sqrt(np.mean([(std / mean) ** 2 for _, mean, std in cal.simulated_repeats(bodies, surfaces, 0.0)]))
    return float(np.sqrt(max(0.0, target**2 - inherent**2)))


def main() -> None:
    bodies = {r: fit_body(r, body) for r, body in model.UNFITTED.items()}
    for r, body in bodies.items():
        print(r, {k: round(getattr(body, k), 3) for k in BODY_BOUNDS}, flush=True)
    rough = fit_surface(bodies[1], model.UNFITTED_ROUGH)
    print("rough", {k: round(getattr(rough, k), 3) for k in SURFACE_BOUNDS}, flush=True)
    surfaces = {"smooth": model.SURFACES["smooth"], "rough": rough}
    spread = fit_spread(bodies, surfaces)
    stds = cal.simulated_repeats(bodies, surfaces, spread)
    fitted = {
        "replicas": {str(r): {k: getattr(b, k) for k in BODY_BOUNDS} for r, b in bodies.items()},
        "surfaces": {"rough": {k: getattr(rough, k) for k in SURFACE_BOUNDS}},
        "trial_spread": spread,
        "residuals": [{"point": p.label, "paper_mm": p.mean_mm, "model_mm": round(got, 3),
                       "relative": round(got / p.mean_mm - 1, 3), "paper_std_mm": p.std_mm,
                       "measured_mm": round(mean, 3), "measured_std_mm": round(std, 3)}
                      for (p, got), (_, mean, std) in zip(cal.point_residuals(bodies, surfaces), stds)],
        "fig_2b": {str(r): [round(v, 3) for v in cal.fig_2b(b)] for r, b in bodies.items()},
    }
    for row in fitted["residuals"]:
        print(row, flush=True)
    out = ROOT / "gaitctl" / "millirobot" / "calibration.json"
    out.write_text(json.dumps(fitted, indent=1) + "\n")
    print("wrote", out)


if __name__ == "__main__":
    main()
