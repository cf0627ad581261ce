"""SineModel5's and SineModel7's parameters and the unit of the QuadraTot report."""

from __future__ import annotations

from typing import Any

#: the original ranges; amplitude in AX-12 servo units, wavelength (the sine's period) in s
SINE5_DIMENSIONS: dict[str, dict[str, Any]] = {
    "amplitude": {"low": 0, "high": 400, "unit": "servo units"},
    "wavelength": {"low": 0.5, "high": 8, "unit": "s"},
    "scale": {"low": -2, "high": 2, "unit": "", "description": "inner vs outer motor multiplier"},
    "front_back": {"low": -1, "high": 1, "unit": "", "description": "front vs back multiplier"},
    "left_right": {"low": -1, "high": 1, "unit": "", "description": "left vs right multiplier"},
}
SINE5 = list(SINE5_DIMENSIONS)
#: SineModel7: SineModel5 with the outer joints' sine and the back legs' sine shifted in time
#: (the report's "seven parameter model which allowed sine waves shifted in time"), a phase
#: in radians over the whole cycle
SINE7_DIMENSIONS: dict[str, dict[str, Any]] = {
    **SINE5_DIMENSIONS,
    "outer_phase": {"low": -3.14159, "high": 3.14159, "unit": "rad", "description": "outer joints' phase after the inner's"},
    "back_phase": {"low": -3.14159, "high": 3.14159, "unit": "rad", "description": "back legs' phase after the front's"},
}
SINE7 = list(SINE7_DIMENSIONS)

#: the overhead Wii-remote tracker's pixels per 10 s run -> body lengths per minute
PIXELS_PER_10S_TO_BODY_LENGTHS_PER_MIN = 0.0838
SCORE_UNIT = "body lengths/min"
HAND_CODED_BODY_LENGTHS_PER_MIN = 5.16
#: the report's Table 1 (the real robot, one run a cell): vectors a, b, c and the average;
#: the same numbers come out of the logs (tests/test_quadratot_import.py)
ROBOT_TABLE1 = {
    "random": (6.04, 17.26, 4.90, 9.40),
    "uniform_hill_climb": (11.37, 9.44, 2.69, 7.83),
    "gaussian_hill_climb": (3.10, 13.59, 13.40, 10.03),
    "policy_gradient": (0.68, 14.69, 3.60, 6.32),
    "nelder_mead": (8.51, 13.62, 14.83, 12.32),
    "linear_regression": (27.58, 12.51, 1.95, 14.01),
}

#: the log names of the strategies -> gaitctl optimiser kinds
STRATEGIES = {
    "random": "random",
    "uniform": "uniform_hill_climb",
    "gaussian": "gaussian_hill_climb",
    "gradient": "policy_gradient",
    "simplex": "nelder_mead",
    "linear_regression": "linear_regression",
    "svr": "svr",
    "hyperneat": "hyperneat",
}
STRATEGY_TITLES = {
    "random": "Random search",
    "uniform_hill_climb": "Uniform Random Hill Climbing",
    "gaussian_hill_climb": "Gaussian Random Hill Climbing",
    "policy_gradient": "Policy Gradient Descent",
    "nelder_mead": "Nelder-Mead simplex",
    "linear_regression": "Linear Regression",
    "svr": "SVM Regression",
    "hyperneat": "HyperNEAT",
}

#: the three starting parameter vectors of the report (starting_vectors.txt)
STARTING_VECTORS = {
    "a": dict(zip(SINE5, [216.73579793812775, 7.0866057846066202, 1.9633554978872967, 0.028244936922466657,
                          -0.42802372962551072])),
    "b": dict(zip(SINE5, [201.18060199999999, 1.8206720000000001, 1.6165849999999999, -0.403862,
                          0.75117999999999996])),
    "c": dict(zip(SINE5, [90.161608079059036, 2.0936276321011063, 0.40692057680126537, 0.70168527110547441,
                          0.29694496659796576])),
}
