"""A data-driven QuadraTot: a Gaussian process fitted to the real robot's 2010 logs
(`robot: {kind: quadratot_surrogate}`), for benchmarking SineModel5 strategies against what
the robot itself measured rather than against a physics model.

`recipes/quadratot/fit_surrogate.py` fits it and writes everything it needs to
`surrogate.json` beside this file (the kernel's hyperparameters, the training gaits and
speeds, the repeat-noise model, the split and its held-out metrics, the logs' hash), so an
installed package needs no logs. Here the GP is rebuilt from that file with its
hyperparameters fixed (never re-optimised), and a trial's score is the GP's mean at the gait
plus the robot's measured repeat noise, drawn from the run's seeded random stream, in body
lengths per minute; a speed is a distance, so a score below zero is zero.

What it can stand in for: a strategy searching SineModel5's five parameters over their
original ranges, scored as the robot's tracker scored it, with the robot's repeat noise
(which grows with speed). What it cannot: any other motion model (SineModel7, HyperNEAT's
CPPNs: it knows only the five sine parameters), falls, servo faults, overheating, the
operator carrying the robot back; the robot's drift over a day of runs is only in the noise,
never a trend. It knows the robot where the robot was measured: a gait outside the training
gaits' range is answered with what the GP gives there, and the trial says so in an
`extrapolation` event and its observations, never silently. Like the simulated QuadraTot
it does not sleep: a trial takes the time its arithmetic takes.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.robot import Robot
from gaitctl.core.trial import Execution

from .space import SCORE_UNIT, SINE5, SINE5_DIMENSIONS

SURROGATE = Path(__file__).with_name("surrogate.json")
_LOW = np.array([SINE5_DIMENSIONS[n]["low"] for n in SINE5], dtype=float)
_HIGH = np.array([SINE5_DIMENSIONS[n]["high"] for n in SINE5], dtype=float)


def to_unit(params: np.ndarray) -> np.ndarray:
    """SineModel5 parameters (rows in SINE5's order) scaled to [0, 1] by their original ranges."""
    return (np.asarray(params, dtype=float) - _LOW) / (_HIGH - _LOW)


def kernel(length_scales=None, amplitude: float = 1.0, noise: float = 0.1, fixed: bool = False):
    """Constant x Matern(5/2) with one length scale per sine parameter (ARD) + white noise; the
    fit's starting point, or (`fixed`) a stored fit that is not to be optimised again."""
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    def bounds(free):
        return "fixed" if fixed else free

    scales = np.ones(len(SINE5)) if length_scales is None else np.asarray(length_scales, dtype=float)
    return (ConstantKernel(amplitude, constant_value_bounds=bounds((1e-3, 1e3)))
            * Matern(scales, nu=2.5, length_scale_bounds=bounds((1e-2, 1e2)))
            + WhiteKernel(noise, noise_level_bounds=bounds((1e-4, 1e1))))


def hyperparameters(fitted_kernel) -> dict[str, Any]:
    """A fitted `kernel()`'s values, as stored in surrogate.json."""
    product, white = fitted_kernel.k1, fitted_kernel.k2
    return {"amplitude": float(product.k1.constant_value),
            "length_scales": dict(zip(SINE5, map(float, np.atleast_1d(product.k2.length_scale)))),
            "nu": float(product.k2.nu), "white_noise": float(white.noise_level)}


def regressor(hyper: dict[str, Any] | None = None):
    """The GP: fitted to its training data when `hyper` is None, else with `hyper` held fixed.
    Targets are normalised (mean 0, std 1) before the kernel sees them, as the fit did."""
    from sklearn.gaussian_process import GaussianProcessRegressor

    if hyper is None:
        return GaussianProcessRegressor(kernel(), normalize_y=True, n_restarts_optimizer=4, random_state=0)
    return GaussianProcessRegressor(kernel([hyper["length_scales"][n] for n in SINE5], hyper["amplitude"],
                                           hyper["white_noise"], fixed=True), normalize_y=True, optimizer=None)


def noise_sd(mean: np.ndarray | float, noise: dict[str, Any]) -> np.ndarray:
    """The robot's repeat noise at a speed (body lengths/min): the std of the explore logs'
    duplicate pairs whose mean speed is in the same band (surrogate.json's noise.bands)."""
    lows = [band["low"] for band in noise["bands"]]
    index = np.searchsorted(lows, np.maximum(mean, 0.0), side="right") - 1
    return np.array([band["sd"] for band in noise["bands"]])[index]


@cache
def stored() -> tuple[Any, dict[str, Any]]:
    """The GP of surrogate.json, rebuilt with its stored hyperparameters, and the file's content."""
    fitted = json.loads(SURROGATE.read_text())
    gp = regressor(fitted["kernel"])
    gp.fit(to_unit(fitted["training"]["inputs"]), np.array(fitted["training"]["targets"]))
    return gp, fitted


class QuadratotSurrogateConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    noise_scale: float = Field(1.0, ge=0, description="multiplies the robot's measured repeat noise; 0: the GP's "
                                                      "mean alone")


class QuadratotSurrogate(Robot):
    Config = QuadratotSurrogateConfig
    provides_truth = True
    simulator = tuple(f"systems/quadratot/{name}" for name in ("surrogate.py", "surrogate.json", "space.py"))

    @classmethod
    def score_unit(cls, config: QuadratotSurrogateConfig) -> str:
        return SCORE_UNIT

    @classmethod
    def check(cls, config: QuadratotSurrogateConfig, space) -> list[tuple[tuple, str]]:
        return [((), f"the surrogate knows SineModel5 gaits only: it needs a dimension {name!r}")
                for name in SINE5 if name not in space.dimensions]

    def connect(self) -> None:
        self.gp, fitted = stored()
        self.noise = fitted["noise"]
        inputs = np.array(fitted["training"]["inputs"])
        self.seen = dict(zip(SINE5, zip(inputs.min(axis=0), inputs.max(axis=0))))

    def execute(self, params: dict[str, Any], rng: np.random.Generator) -> Execution:
        x = np.array([[float(params[n]) for n in SINE5]])
        mean = float(self.gp.predict(to_unit(x))[0])
        noise = float(noise_sd(mean, self.noise)) * self.config.noise_scale
        speed = max(0.0, mean + float(rng.normal(0.0, noise)))
        outside = {n: params[n] for n, (low, high) in self.seen.items() if not low <= float(params[n]) <= high}
        events = []
        if outside:
            events.append({"event": "extrapolation", "when": "before", "outside": outside,
                           "reason": "outside the training gaits' range (" + ", ".join(
                               f"{n} {self.seen[n][0]:.4g}..{self.seen[n][1]:.4g}" for n in outside) +
                           "): what the GP gives there, far from any gait the robot walked"})
        return Execution(truth=speed, observations={"gp_mean": mean, "noise_sd": noise,
                                                    "extrapolated": sorted(outside)}, events=events)
