"""The fitted mode of `bayesian`: a GP refitted to the data before every proposal.

Each ask: the scores (less any transferred prior mean) are standardised, the GP's length
scales and noise are fitted by maximum a posteriori (`gpfit`), and log-EI over the incumbent,
the best posterior mean at an observed point (robust to a lucky noisy measurement), is
maximised over the space (`acquisition.maximise`). Before there is a model, the `initial` sets
and then an initial design (uniform draws, or a scrambled Sobol sequence) are measured. Every
step is a pure function of the recipe, the seed and the tells, so a resumed run proposes what
the uninterrupted one would have.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import qmc

from gaitctl.bo.acquisition import MAX_EXACT, Encoding, maximise, ranked_exactly
from gaitctl.bo.gp import log_expected_improvement, log_expected_improvement_with_gradient
from gaitctl.bo.gpfit import FittedGP, fit_hyperparameters, length_scale_prior
from gaitctl.core.optimiser import structured_problem
from gaitctl.core.space import ParameterSpace
from gaitctl.core.trial import FinishedTrial, TrialStatus

#: options of mode: paper, idle in fitted mode, where the hyperparameters are fitted (`inapplicable`)
PAPER_ONLY = ("length_scales", "signal_variance", "body_length", "noise_variance", "stages", "fit_hyperparameters")
#: options of the fitted mode, idle in mode: paper, whose model is fixed by the paper
FITTED_ONLY = ("kernel", "initial_design", "design", "restarts", "length_scale_prior", "incumbent")
MIN_POINTS = 2  # a model needs this many completed trials; until then the design goes on
DESIGN_SIZE = 10  # Optuna's GPSampler's and gp_minimize's; measured against D + 1 in docs/bayesian.md


class FittedModel:
    def __init__(self, space: ParameterSpace, config, seed: int, initial: list[dict[str, Any]], prior=None):
        self.space, self.config, self.seed = space, config, seed
        self.encoding = Encoding(space)
        self.initial = initial
        self.prior = prior  # a TransferredPrior over the grid, or None
        free = self.encoding.width
        self.design_size = (config.initial_design if config.initial_design is not None
                            else (0 if initial else max(DESIGN_SIZE, free + 1)))
        self.told = 0
        self._x: list[np.ndarray] = []
        self._y: list[float] = []
        self._prior_at: list[float] = []
        self.excluded: set[tuple] = set()

    @staticmethod
    def check(config, space: ParameterSpace) -> list[tuple[tuple, str]]:
        problems = []
        if not space.is_vector:
            problems.append(((), structured_problem(space)))
        if not isinstance(config.prior_mean, (int, float)) and not ranked_exactly(space):
            problems.append((("prior_mean",), f"a transferred prior mean needs a discrete space of at most "
                                              f"{MAX_EXACT:,} feasible points"))
        return problems

    def describe(self) -> dict[str, Any]:
        c = self.config
        loc, spread = length_scale_prior(max(1, self.encoding.width))
        return {"mode": "fitted", "kernel": c.kernel, "xi": c.resolved_xi, "incumbent": c.incumbent, "initial": self.initial,
                "initial_design": {"size": self.design_size, "design": c.design},
                "priors": ({"log_length_scale": {"loc": loc, "scale": spread}, "log_noise": {"loc": -4.0, "scale": 1.0}}
                           if c.length_scale_prior else None),
                "prior_mean": {"sources": self.prior.sources} if self.prior is not None else float(c.prior_mean)}

    # -- ask / tell ------------------------------------------------------------------------
    def tell(self, trial: FinishedTrial) -> None:
        self.told += 1
        if trial.status is TrialStatus.COMPLETED:
            self._x.append(self.encoding.encode(trial.params))
            self._y.append(float(trial.score))
            self._prior_at.append(self._prior_of(trial.params))
        else:
            self.excluded.add(tuple(trial.params[n] for n in self.space.names))

    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        if self.told < len(self.initial):
            return dict(self.initial[self.told])
        index = self.told - len(self.initial)
        if index < self.design_size or len(self._y) < MIN_POINTS:
            return self._design_point(index, rng)
        return self._proposal(rng)

    # -- the model -------------------------------------------------------------------------
    def _proposal(self, rng: np.random.Generator) -> dict[str, Any]:
        posterior = self.posterior(rng)
        return maximise(self.encoding, posterior.log_ei, posterior.log_ei_with_gradient, rng, posterior.gp.x,
                        self.excluded)

    def posterior(self, rng: np.random.Generator) -> Posterior:
        """The GP fitted to the completed trials, with the incumbent EI improves on."""
        c = self.config
        x = np.array(self._x)
        prior_at = np.array(self._prior_at)
        residual = np.array(self._y) - prior_at
        centre, scale = float(residual.mean()), float(residual.std())
        scale = scale if scale > 1e-12 else 1.0
        standardised = (residual - centre) / scale
        gp = FittedGP(x, standardised, fit_hyperparameters(x, standardised, rng, c.kernel, c.restarts, c.length_scale_prior))
        observed_mean = prior_at + centre + scale * gp.predict(x)[0]
        best = float(observed_mean.max() if c.incumbent == "posterior_mean" else max(self._y))
        return Posterior(gp, centre, scale, best, c.resolved_xi, self.prior,
                         float(c.prior_mean) if self.prior is None else 0.0)

    def _prior_of(self, params: dict[str, Any]) -> float:
        if self.prior is None:
            return float(self.config.prior_mean)
        row = self.space.row(params)
        if row is not None:
            return float(self.prior.at_grid[row])
        return self.prior.at(np.array([float(params[n]) for n in self.space.names]))

    # -- the initial design ----------------------------------------------------------------
    def _design_point(self, index: int, rng: np.random.Generator) -> dict[str, Any]:
        """Point `index` of the design: a uniform draw from the ask's generator (or a scrambled
        Sobol sequence fixed by the seed), moved into the constraints by the nearest feasible
        point of the cube."""
        width = self.encoding.width
        if width == 0:
            return self.encoding.decode(np.zeros(0))
        if self.config.design == "sobol":
            sequence = qmc.Sobol(width, scramble=True, seed=np.random.default_rng([self.seed, 104729]))
            u = sequence.random_base2(max(0, int(np.ceil(np.log2(index + 1)))))[index]
        else:
            u = rng.random(width)
        return self.encoding.nearest_feasible(u, rng)


@dataclass(frozen=True)
class Posterior:
    """The fitted GP in score units: mean = prior + centre + scale * GP mean."""

    gp: FittedGP
    centre: float
    scale: float
    best: float  # the incumbent
    xi: float
    prior: Any  # a TransferredPrior over the grid, or None
    constant: float  # the prior mean where there is no transferred prior

    def mean_and_variance(self, points: np.ndarray, rows: slice | None = None) -> tuple[np.ndarray, np.ndarray]:
        mean, variance = self.gp.predict(points)
        offset = self.prior.at_grid[rows] if (self.prior is not None and rows is not None) else self.constant
        return offset + self.centre + self.scale * mean, self.scale**2 * variance

    def log_ei(self, points: np.ndarray, rows: slice | None = None) -> np.ndarray:
        return log_expected_improvement(*self.mean_and_variance(points, rows), self.best, self.xi)

    def log_ei_with_gradient(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        mean, variance, dmean, dvariance = self.gp.predict_with_gradient(points)
        log_ei, d_mean, d_variance = log_expected_improvement_with_gradient(
            self.constant + self.centre + self.scale * mean, self.scale**2 * variance, self.best, self.xi)
        return log_ei, (d_mean * self.scale)[:, None] * dmean + (d_variance * self.scale**2)[:, None] * dvariance
