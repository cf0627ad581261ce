"""GP Bayesian optimisation with expected improvement, in two modes (docs/bayesian.md).

`mode: fitted` (the default) works on any space of numbers and choices: hyperparameters fitted
by maximum a posteriori under current BO practice's priors, inputs in the unit cube, outputs
standardised, the incumbent the best posterior mean at an observed point, a Sobol initial
design, and log-EI maximised exactly over a grid or by gradient search
(`bayesian_fitted.FittedModel`).

`mode: paper` is the millirobot paper's (section III), on a discrete grid: squared-exponential
kernel, hyperparameters by the paper's rules, the best observation as incumbent, log-EI
maximised over every feasible point, a prior mean transferred from earlier runs, and staged
exploration for generating that prior."""

from __future__ import annotations

import warnings
from typing import Any, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.bo.gp import GridGP, grid_gp, log_expected_improvement
from gaitctl.bo.priors import TransferredPrior, best_parameters, constant_prior, max_repeat_variance, transferred_prior
from gaitctl.core.optimiser import Optimiser
from gaitctl.core.registry import Inapplicable
from gaitctl.core.space import ParameterSpace, Value
from gaitctl.core.threads import single_threaded
from gaitctl.core.trial import FinishedTrial, TrialStatus
from gaitctl.runs.sources import RunRef, RunSource, run_path, unreadable_source

from .bayesian_fitted import FITTED_ONLY, PAPER_ONLY, FittedModel


class _Options(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class FromRepeats(_Options):
    from_repeats: RunRef = Field(description="run whose largest repeat variance is the noise variance")


class FromRuns(_Options):
    from_runs: list[RunRef] = Field(min_length=1, description="runs whose GP posterior mean is the prior")


class Stage(_Options):
    fix: dict[str, Value] = Field(default_factory=dict, description="dimensions held at a value in this stage")
    trials: int = Field(ge=1, description="most trials in this stage")
    converge_after: int | None = Field(3, ge=2, description="end the stage when the same point is proposed this many times in a row")


class BayesianConfig(_Options):
    mode: Literal["fitted", "paper"] = Field(
        "fitted", description="fitted: hyperparameters fitted to the data, any space; paper: the millirobot "
                              "paper's fixed rules on a discrete grid")
    xi: float | None = Field(None, ge=0, description="EI exploration margin in score units; default 0.1 in paper "
                                                     "mode (the paper's), 0 in fitted mode")
    initial_design: int | None = Field(None, ge=0, description="fitted mode: points measured first when no `initial` "
                                                               "is given; default 10, or one more than the number of "
                                                               "free dimensions where that is more")
    design: Literal["random", "sobol"] = Field("random", description="fitted mode: how the initial design is drawn: "
                                                                     "uniform draws or a scrambled Sobol sequence")
    kernel: Literal["matern52", "rbf"] = Field("matern52", description="fitted mode: the GP's kernel, Matern 5/2 or "
                                                                       "squared-exponential, one length scale per input")
    restarts: int = Field(3, ge=1, description="fitted mode: starts of the hyperparameter fit")
    length_scale_prior: bool = Field(True, description="fitted mode: log-normal priors on length scales and noise "
                                                       "(false: plain maximum likelihood)")
    incumbent: Literal["posterior_mean", "observed"] = Field(
        "posterior_mean", description="fitted mode: EI improves on the best posterior mean at an observed point, "
                                      "or on the best noisy observation")
    length_scales: Union[float, dict[str, float], None] = Field(
        None, description="per dimension; default a quarter of each dimension's range")
    signal_variance: float | None = Field(None, gt=0, description="default half the body length")
    body_length: float = Field(3.7, gt=0, description="robot body length (mm), for the signal-variance rule")
    noise_variance: Union[float, FromRepeats] = Field(0.1444, description="a number, or {from_repeats: RUN_DIR}")
    prior_mean: Union[float, FromRuns] = Field(0.0, description="a number, or {from_runs: [RUN_DIR, ...]}")
    initial: list[dict[str, Value]] = Field(default_factory=list, description="parameter sets evaluated first")
    initial_best_of: list[RunRef] = Field(default_factory=list,
                                          description="also evaluate first the best parameters found across these runs")
    initial_repeats: int = Field(1, ge=1, description="trials of each initial set")
    stages: list[Stage] = Field(default_factory=list, description="staged exploration; empty: the full space")
    fit_hyperparameters: bool = Field(False, description="paper mode: refit kernel hyperparameters by marginal "
                                                         "likelihood")

    @property
    def resolved_xi(self) -> float:
        return self.xi if self.xi is not None else (0.1 if self.mode == "paper" else 0.0)

    @property
    def resolved_signal_variance(self) -> float:
        """Paper mode's signal variance: as given, else half the body length."""
        return self.signal_variance if self.signal_variance is not None else self.body_length / 2


class BayesianOptimisation(Optimiser):
    Config = BayesianConfig

    @classmethod
    def check(cls, config: BayesianConfig, space: ParameterSpace) -> list[tuple[tuple, str]]:
        problems = (FittedModel.check(config, space) if config.mode == "fitted"
                    else cls._check_paper(config, space))
        for i, params in enumerate(config.initial):
            problem = space.violation(params)
            if problem:
                problems.append((("initial", i), problem))
        for loc, ref in _sources(config):
            problem = unreadable_source(ref)
            if problem:
                problems.append((loc, problem))
        return problems

    @classmethod
    def _check_paper(cls, config: BayesianConfig, space: ParameterSpace) -> list[tuple[tuple, str]]:
        if not space.is_discrete or not all(d.is_numeric for d in space.dimensions.values()):
            return [(("mode",), "mode: paper needs a discrete numeric space (stepped, piecewise, numeric choices or "
                                "fixed dimensions); the default mode (fitted) works on any space")]
        too_many = space.enumeration_problem()
        if too_many:
            return [(("mode",), f"mode: paper models every grid point, but {too_many}")]
        problems = []
        if isinstance(config.length_scales, dict):
            unknown = set(config.length_scales) - set(space.names)
            missing = set(space.names) - set(config.length_scales)
            if unknown or missing:
                problems.append((("length_scales",), f"give every dimension; unknown {sorted(unknown)}, "
                                                     f"missing {sorted(missing)}"))
        for i, stage in enumerate(config.stages):
            problems += [(("stages", i, "fix", name), f"{value!r} is not a value of {name}")
                         for name, value in stage.fix.items()
                         if name not in space.dimensions or not space.dimensions[name].contains(value)]
        return problems

    @classmethod
    def inapplicable(cls, config: BayesianConfig) -> list[Inapplicable]:
        """Each mode's own options, given in the other mode."""
        if config.mode == "fitted":
            return [Inapplicable(name, "mode: fitted", f"`{name}` belongs to mode: paper; in fitted mode the "
                                 "hyperparameters are fitted (set mode: paper to use the paper's fixed rules)")
                    for name in sorted(config.model_fields_set) if name in PAPER_ONLY]
        return [Inapplicable(name, "mode: paper", f"`{name}` belongs to the fitted mode; mode: paper keeps the "
                             "paper's model (leave out mode: paper to use the fitted mode)")
                for name in sorted(config.model_fields_set) if name in FITTED_ONLY]

    @classmethod
    def options_in_use(cls, config: BayesianConfig) -> dict[str, Any]:
        other = PAPER_ONLY if config.mode == "fitted" else FITTED_ONLY
        options = {k: v for k, v in config.model_dump(mode="json").items() if k not in other}
        # the defaults each mode computes, as the run uses them (length scales need the space)
        resolved = {"xi": config.resolved_xi, "signal_variance": config.resolved_signal_variance}
        return {k: resolved.get(k, v) if v is None else v for k, v in options.items()}

    @classmethod
    def preparation(cls, config: BayesianConfig, space: ParameterSpace) -> str:
        """A transferred prior is the source runs' GP posterior at every grid point: seconds
        for the millirobot's 203,520."""
        if not isinstance(config.prior_mean, FromRuns):
            return ""
        runs = ", ".join(run_path(ref) for ref in config.prior_mean.from_runs)
        where = f" over {space.grid_size():,} grid points" if space.is_discrete else ""
        return f"computing the transferred prior mean: the GP posterior of {runs}{where}"

    @classmethod
    def prerequisites(cls, config: BayesianConfig) -> list[tuple[str, str]]:
        return [(ref.run, ref.recipe) for _, ref in _sources(config) if isinstance(ref, RunSource) and ref.recipe]

    def __init__(self, config: BayesianConfig | None = None, *, space: ParameterSpace, seed: int = 0):
        super().__init__(config, space=space, seed=seed)
        c = self.config
        starts = [*c.initial, *([best_parameters([run_path(r) for r in c.initial_best_of])] if c.initial_best_of else [])]
        self._initial = [p for p in starts for _ in range(c.initial_repeats)]
        if c.mode == "fitted":
            prior = (transferred_prior([run_path(r) for r in c.prior_mean.from_runs], space)
                     if isinstance(c.prior_mean, FromRuns) else None)
            self.fitted = FittedModel(space, c, seed, self._initial, prior)
            return
        self.fitted = None
        levels = space.levels()
        if isinstance(c.length_scales, dict):
            scales = [c.length_scales[n] for n in space.names]
        elif c.length_scales is not None:
            scales = [c.length_scales] * len(space.names)
        else:  # paper: a quarter of each dimension's range (fixed dimensions: any positive value)
            scales = [(lv[-1] - lv[0]) / 4 if lv[-1] > lv[0] else 1.0 for lv in levels]
        self.length_scales = dict(zip(space.names, map(float, scales)))
        self.signal_variance = c.resolved_signal_variance
        self.noise_variance = (max_repeat_variance(run_path(c.noise_variance.from_repeats))
                               if isinstance(c.noise_variance, FromRepeats) else float(c.noise_variance))
        self.prior = (transferred_prior([run_path(r) for r in c.prior_mean.from_runs], space)
                      if isinstance(c.prior_mean, FromRuns) else constant_prior(c.prior_mean, space))
        self.gp = self._new_gp(self.length_scales, self.signal_variance, self.noise_variance)
        self._excluded = np.zeros(space.grid_size(), dtype=bool)
        self._stage, self._in_stage, self._stage_proposals = 0, 0, []
        self._masks: dict[int, np.ndarray] = {}

    def _new_gp(self, scales: dict[str, float], signal: float, noise: float) -> GridGP:
        return grid_gp(self.space, [scales[n] for n in self.space.names], signal, noise, self.prior.at_grid)

    def describe(self) -> dict[str, Any]:
        if self.fitted is not None:
            return self.fitted.describe()
        prior = {"sources": self.prior.sources} if isinstance(self.prior, TransferredPrior) else float(self.config.prior_mean)
        return {"hyperparameters": {
            "length_scales": self.length_scales, "signal_variance": self.signal_variance,
            "noise_variance": self.noise_variance, "xi": self.config.resolved_xi, "prior_mean": prior},
            "initial": self._initial}

    # -- ask / tell ------------------------------------------------------------------------
    @single_threaded
    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        if self.fitted is not None:
            return self.fitted.ask(rng)
        told = len(self.history)
        if told < len(self._initial):
            return dict(self._initial[told])
        gp = self.model()
        candidates = self._stage_mask() & ~self._excluded
        if not candidates.any():
            candidates = ~self._excluded
        best = float(np.max(gp.y)) if gp.n else float(np.max(self.prior.at_grid))
        score = log_expected_improvement(gp.mean, gp.variance, best, self.config.resolved_xi)
        score[~candidates] = -np.inf
        return self.space.point(int(np.argmax(score)))

    def model(self) -> GridGP:
        """The GP posterior the next ask ranks the grid with in mode: paper (refitted, if so
        configured); the fitted mode's is `fitted.posterior`."""
        return self._fitted_gp() if self.config.fit_hyperparameters else self.gp

    @single_threaded
    def tell(self, trial: FinishedTrial) -> None:
        is_initial = len(self.history) < len(self._initial)
        super().tell(trial)
        if self.fitted is not None:
            self.fitted.tell(trial)
            return
        row = self.space.row(trial.params)  # None for an off-grid point such as a hand-tuned 11 Hz
        if trial.status is TrialStatus.COMPLETED:
            x = np.array([float(trial.params[n]) for n in self.space.names])
            self.gp.add(x, trial.score, self.prior.at_grid[row] if row is not None else self.prior.at(x))
        elif row is not None:
            self._excluded[row] = True
        if not is_initial and self._stage < len(self.config.stages):
            self._advance_stage(trial.params)

    def stop_reason(self) -> str | None:
        if self.config.stages and self._stage >= len(self.config.stages):
            return f"all {len(self.config.stages)} exploration stages finished"
        return None

    # -- stages ----------------------------------------------------------------------------
    def _advance_stage(self, params: dict[str, Any]) -> None:
        stage = self.config.stages[self._stage]
        self._in_stage += 1
        self._stage_proposals.append(params)
        k = stage.converge_after
        converged = k is not None and len(self._stage_proposals) >= k and all(
            p == params for p in self._stage_proposals[-k:])
        if converged or self._in_stage >= stage.trials:
            self._stage, self._in_stage, self._stage_proposals = self._stage + 1, 0, []

    def _stage_mask(self) -> np.ndarray:
        if self._stage >= len(self.config.stages):
            return np.ones(len(self._excluded), dtype=bool)
        if self._stage not in self._masks:
            mask = np.ones(len(self._excluded), dtype=bool)
            for name, value in self.config.stages[self._stage].fix.items():
                mask &= self.gp.points[:, self.space.names.index(name)] == float(value)
            self._masks[self._stage] = mask
        return self._masks[self._stage]

    # -- hyperparameter fitting (an extension beyond the paper) ----------------------------
    def _fitted_gp(self) -> GridGP:
        if self.gp.n < 3:
            return self.gp
        from sklearn.exceptions import ConvergenceWarning
        from sklearn.gaussian_process import GaussianProcessRegressor
        from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

        scales = np.array([self.length_scales[n] for n in self.space.names])
        kernel = (ConstantKernel(self.signal_variance, (1e-3, 1e3)) * RBF(scales, np.stack([1e-2 * scales, 1e2 * scales], axis=1))
                  + WhiteKernel(max(self.noise_variance, 1e-6), (1e-8, 1e2)))
        residual = self.gp.y - self.gp._prior_at_x
        with warnings.catch_warnings():  # with few points a hyperparameter at its bound is expected
            warnings.simplefilter("ignore", ConvergenceWarning)
            fitted = GaussianProcessRegressor(kernel, alpha=1e-10).fit(self.gp.x, residual).kernel_
        signal, rbf, white = fitted.k1.k1.constant_value, fitted.k1.k2.length_scale, fitted.k2.noise_level
        gp = self._new_gp(dict(zip(self.space.names, np.atleast_1d(rbf).astype(float))), signal, white)
        for x, y, m in zip(self.gp.x, self.gp.y, self.gp._prior_at_x):
            gp.add(x, y, m)
        return gp


def _sources(config: BayesianConfig) -> list[tuple[tuple, RunRef]]:
    """Every earlier run the configuration reads, with its field path."""
    found: list[tuple[tuple, RunRef]] = []
    if isinstance(config.noise_variance, FromRepeats):
        found.append((("noise_variance", "from_repeats"), config.noise_variance.from_repeats))
    if isinstance(config.prior_mean, FromRuns):
        found += [(("prior_mean", "from_runs", i), r) for i, r in enumerate(config.prior_mean.from_runs)]
    found += [(("initial_best_of", i), r) for i, r in enumerate(config.initial_best_of)]
    return found
