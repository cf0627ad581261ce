"""Optuna's TPE and GP samplers as gaitctl optimisers (`optuna_tpe`, `optuna_gp`; the
`optuna` extra). Each ask builds an in-memory study from the tells (completed trials with
value -score, abandoned ones as FAIL, which both samplers leave out of their models) and asks
it once; gaitctl.optimisers.peers says why and how constraints are kept."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.extras import Extra

from .peers import PeerDimension, PeerOptimiser, to_peer

OPTUNA = Extra("optuna", ("optuna",), "Optuna")
OPTUNA_GP = Extra("optuna", ("optuna", "torch"), "Optuna and PyTorch")  # GPSampler's model is torch's


class TPEConfig(BaseModel):
    """Options of Optuna's TPESampler; its seed is drawn per ask from the run's seed."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    n_startup_trials: int = Field(10, ge=0, description="random trials before the model is used")
    n_ei_candidates: int = Field(24, ge=1, description="candidates drawn to choose each proposal from")
    multivariate: bool = Field(False, description="one joint density instead of one per dimension")


class GPConfig(BaseModel):
    """Options of Optuna's GPSampler; its seed is drawn per ask from the run's seed."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    n_startup_trials: int = Field(10, ge=0, description="random trials before the GP is used")
    deterministic_objective: bool = Field(False, description="the scores carry no noise (simulation)")


def _distributions(dims: list[PeerDimension]) -> dict[str, Any]:
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    return {d.name: FloatDistribution(d.low, d.high) if d.values is None
            else IntDistribution(0, len(d.values) - 1) if d.ordinal
            else CategoricalDistribution(list(range(len(d.values)))) for d in dims}


class _OptunaPeer(PeerOptimiser):
    requires = OPTUNA
    library = "optuna"

    def _sampler(self, seed: int):
        raise NotImplementedError

    def _propose(self, sampler_seed: int) -> dict[str, Any]:
        import optuna
        from optuna.trial import TrialState, create_trial

        optuna.logging.set_verbosity(optuna.logging.WARNING)  # optimisers never print
        distributions = _distributions(self.dims)
        study = optuna.create_study(sampler=self._sampler(sampler_seed))
        for trial in self.history:
            values = to_peer(self.dims, trial.params)
            study.add_trial(create_trial(params=values, distributions=distributions, value=-trial.score)
                            if trial.score is not None else
                            create_trial(state=TrialState.FAIL, params=values, distributions=distributions))
        return study.ask(distributions).params


class OptunaTPE(_OptunaPeer):
    Config = TPEConfig

    def _sampler(self, seed: int):
        import optuna

        c = self.config
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=c.n_startup_trials,
                                          n_ei_candidates=c.n_ei_candidates, multivariate=c.multivariate)


class OptunaGP(_OptunaPeer):
    Config = GPConfig
    requires = OPTUNA_GP

    def _sampler(self, seed: int):
        import optuna

        c = self.config
        return optuna.samplers.GPSampler(seed=seed, n_startup_trials=c.n_startup_trials,
                                         deterministic_objective=c.deterministic_objective)
