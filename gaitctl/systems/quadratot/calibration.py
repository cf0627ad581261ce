"""What the MuJoCo QuadraTot is fitted to, which of its parameters the fit sets and which
come from the AX-12 datasheet or the original code, and how a body's walks are scored
against the robot's.

The robot's 2010 logs (tests/data/quadratot_logs/, read by recipes/quadratot/fit_surrogate.py's
`read_logs`) are split by log: a fit walks the gaits of its training logs only and is judged
on the gaits of the others (recipes/quadratot/fit_model.py). Every simulated walk has its own
fixed seed (its log's place among the sorted logs and its place in the log), so a statistic
is a deterministic function of the body, and a fit compares candidates on the same noise.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import spearmanr

from .space import SINE5_DIMENSIONS

#: the continuous parameters a fit sets, each within its physical range, and why that range
FITTED = {
    "tilt": ((0.1, 0.9), "the inner joint's axis lean: the printed hip's, not published"),
    "kp": ((3.0, 40.0), "servo stiffness, N m/rad: the AX-12's compliance slope (32 units at full torque, "
                        "about 9 N m/rad) under the load and backlash of the printed legs"),
    "shank_m": ((0.07, 0.15), "knee to foot, m: not published"),
    "friction": ((0.4, 1.2), "floor friction the feet meet: the lab's floor and the feet's material, not published"),
    "torque_scale": ((0.6, 1.2), "stall torque and no-load speed over the datasheet's: the supply under load"),
    "plate_kg": ((0.3, 1.2), "each body plate with the computer and battery it carries, kg: not published"),
    "moving_speed_rpm": ((10.0, 114.0), "the servos' own goal speed: 10 rpm is register 32 = 90 as Robot.py "
                                        "wrote it, 114 rpm the no-load speed"),
}
#: the discrete servo mountings: which way a rising position turns the inner and outer joints
MOUNTINGS = ("inner_sign", "outer_sign")
#: fixed, with their sources
FIXED = {
    "stall torque": "1.5 N m x torque_scale (AX-12 datasheet, 12 V)",
    "no-load speed": "114 rpm x torque_scale (AX-12 datasheet, 12 V); the saturated torque falls on the line "
                     "between them (joint damping stall / no-load speed)",
    "servo range": "300 deg over 1023 units (AX-12 datasheet)",
    "leg masses": "0.08 kg thigh, 0.06 kg shank with its servo share (AX-12: 55 g)",
    "command rate, ramps, limits": "the hardware profile (hardware_profiles/quadratot_sim.yaml)",
    "run": "1 s ramp in, 10 s of gait, 1 s ramp out, the distance counted over 10 s "
           "(RunManager.run_robot of November 2010 and the logs' factor 0.0838)",
}
#: a speed within this of zero is the tracker's resolution over a run (a pixel is 0.08 body lengths/min)
SPEED_FLOOR = 0.25


def simulate(params: list[dict[str, float]], body=None, first_seed: int = 0) -> np.ndarray:
    """Speeds of the simulated robot (its default options) walking each gait once, gait i
    with seed first_seed + i."""
    from gaitctl.core.space import ParameterSpace, SpaceSpec

    from .robot import Quadratot, QuadratotConfig

    robot = Quadratot(QuadratotConfig(), space=ParameterSpace.from_spec(SpaceSpec.model_validate({"dimensions": SINE5_DIMENSIONS})))
    robot.connect()
    if body is not None:
        robot.body = body
    return np.array([robot.execute(p, np.random.default_rng(first_seed + i)).truth for i, p in enumerate(params)])


def cost(simulated: np.ndarray, robot: np.ndarray) -> float:
    """What a fit minimises over its training gaits: the mean squared log ratio of the speeds
    (so a model too slow or too fast by a factor costs the same either way, at every speed
    above the tracker's resolution) plus one minus their rank correlation (so the gaits are
    in the robot's order)."""
    log_ratio = np.log((np.asarray(simulated) + SPEED_FLOOR) / (np.asarray(robot) + SPEED_FLOOR))
    rho = spearmanr(simulated, robot)[0]
    return float(np.mean(log_ratio**2) + 1 - (0.0 if np.isnan(rho) else rho))
