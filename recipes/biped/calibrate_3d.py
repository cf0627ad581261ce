"""Fit the 3-D biped's uncertain parameters to the paper's passive gait and write them to
gaitctl/systems/biped/calibration3d.json, which `body3d.calibrated()` reads.

    python recipes/biped/calibrate_3d.py [--maxiter 60] [--popsize 12]

The paper's passive robot (w = 0, the ankles holding zero) walks down a 0.027 rad ramp at about
0.8 Hz (one return-map step of two footsteps in 1.25 s), its desired gait crosses theta_roll = 0 at
about 1.0 rad/s, and it takes steps of about 6.5 cm (on 0.03 rad). The model walks 12 steps
without noise from a crossing at 1.0 rad/s; the last 6 are compared with those three numbers.
The fitted parameters are the ones the paper gives no figure for: the sole's radius across and
along the foot, the legs' centre-of-mass height and inertia, and the hip's damping. scipy's differential
evolution searches their box (the objective is a walk with discrete events, so it is not smooth
enough for a gradient method), Nelder-Mead polishes the best point.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution, minimize

from gaitctl.systems.biped.body3d import CALIBRATION, Body3D
from gaitctl.systems.biped.model import Terrain
from gaitctl.systems.biped.tiles import passive
from gaitctl.systems.biped.walker import Noise, State
from gaitctl.systems.biped.walker3d import Walker3D

ROOT = Path(__file__).resolve().parents[2]
RAMP = Terrain(ramp=0.027)
STEPS, JUDGED = 12, 6
# (name, the paper's number, unit, what it is)
TARGETS = (("duration", 1.25, "s", "one return-map step (two footsteps) at 0.8 Hz"),
           ("roll_velocity", 1.0, "rad/s", "the roll velocity at the crossing"),
           ("advance", 0.065, "m", "step length (the paper's, on 0.03 rad)"))
# (name, low, high): the box searched, within the paper's 0.44 m, 2.9 kg robot
FITTED = (("foot_radius", 0.22, 0.50), ("sagittal_radius", 0.08, 0.80), ("com_height", 0.15, 0.30),
          ("hip_damping", 0.0, 0.05), ("gyration_scale", 0.6, 1.3))


def walk(body: Body3D) -> dict[str, float] | None:
    """The passive gait's last JUDGED steps: mean duration and crossing velocity, median advance;
    None if it halted or fell."""
    walker = Walker3D(body, noise=Noise(0.0, 0.0, 0.0))
    state, rng, steps = State.crossing(1.0), np.random.default_rng(0), []
    for _ in range(STEPS):
        step, state = walker.step(state, passive(), RAMP, rng)
        if step.outcome != "crossed":
            return None
        steps.append(step)
    judged = steps[-JUDGED:]
    return {"duration": float(np.mean([s.duration for s in judged])),
            "roll_velocity": float(np.mean([s.true_roll_velocity for s in judged])),
            "advance": float(np.median([s.advance for s in judged]))}


def body_at(x) -> Body3D:
    return Body3D(**{name: float(v) for (name, _, _), v in zip(FITTED, x)})


def residuals(x) -> np.ndarray:
    got = walk(body_at(x))
    if got is None:
        return np.full(len(TARGETS), 3.0)
    return np.array([(got[name] - target) / target for name, target, _, _ in TARGETS])


def cost(x) -> float:
    low, high = np.array([f[1] for f in FITTED]), np.array([f[2] for f in FITTED])
    if np.any(x < low) or np.any(x > high):
        return 1e3
    return float(np.sum(residuals(x) ** 2))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--maxiter", type=int, default=60)
    parser.add_argument("--popsize", type=int, default=12)
    parser.add_argument("--out", type=Path, default=CALIBRATION)
    args = parser.parse_args()
    start = time.perf_counter()
    found = differential_evolution(cost, [(f[1], f[2]) for f in FITTED], maxiter=args.maxiter,
                                   popsize=args.popsize, seed=1, polish=False, tol=1e-3)
    polished = minimize(cost, found.x, method="Nelder-Mead", options={"maxfev": 80, "xatol": 1e-4, "fatol": 1e-5})
    best = polished.x if polished.fun < found.fun else found.x
    body, got = body_at(best), walk(body_at(best))
    elapsed = time.perf_counter() - start
    fitted = {name: float(v) for (name, _, _), v in zip(FITTED, best)}
    rows = []
    for name, target, unit, what in TARGETS:
        value = got[name] if got else math.nan
        rows.append({"target": name, "paper": target, "model": value, "unit": unit, "what": what,
                     "residual": (value - target) / target})
    args.out.write_text(json.dumps({"body": fitted, "ramp": RAMP.ramp, "targets": rows,
                                    "evaluations": int(found.nfev + polished.nfev)}, indent=2) + "\n")
    shown = args.out.resolve().relative_to(ROOT) if args.out.resolve().is_relative_to(ROOT) else args.out
    print(f"fitted in {elapsed:.0f} s ({found.nfev + polished.nfev} walks of {STEPS} steps), written to {shown}")
    for (name, low, high), v in zip(FITTED, best):
        print(f"  {name} = {v:.4f} (searched {low:g} - {high:g})")
    print("| the paper | target | the model | residual |")
    print("|---|---|---|---|")
    for row in rows:
        print(f"| {row['what']} | {row['paper']:g} {row['unit']} | {row['model']:.4f} {row['unit']} | "
              f"{100 * row['residual']:+.1f} % |")
    if got is None:
        print("the fitted body does not walk 12 passive steps")
    print(f"the other parameters as body3d.Body3D has them (foot width {body.foot_width:g} m, spacing "
          f"{body.foot_spacing:g} m, mu {body.mu:g})")


if __name__ == "__main__":
    main()
