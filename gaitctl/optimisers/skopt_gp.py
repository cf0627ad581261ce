"""scikit-optimize's GP optimiser as a gaitctl optimiser (`skopt_gp`; the `skopt` extra):
`skopt.Optimizer` with the GP `gp_minimize` builds, asked and told. Each ask builds it afresh
and tells it every trial at once (one fit); gaitctl.optimisers.peers says why and how
constraints are kept. scikit-optimize has no failed trials: an abandoned one is told the
worst value seen so far, so the model steers away from it (left out while nothing completed)."""

from __future__ import annotations

import warnings
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.extras import Extra

from .peers import PeerDimension, PeerOptimiser, to_peer


class SkoptGPConfig(BaseModel):
    """Options of gp_minimize's ask/tell; its random state is drawn per ask from the run's seed."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    n_initial_points: int = Field(10, ge=0, description="random points before the GP is used")
    acq_func: Literal["gp_hedge", "EI", "PI", "LCB"] = Field("gp_hedge", description="acquisition function")
    acq_optimizer: Literal["auto", "sampling", "lbfgs"] = Field("lbfgs", description="how the acquisition is "
                                                                                     "maximised")
    xi: float = Field(0.01, ge=0, description="EI and PI: improvement wanted over the best")
    kappa: float = Field(1.96, ge=0, description="LCB: weight of the standard deviation")
    noise: Literal["gaussian"] | float = Field("gaussian", description='"gaussian": the GP fits the noise; '
                                                                        "a number: its variance")


def _dimensions(dims: list[PeerDimension]) -> list[Any]:
    from skopt.space import Categorical, Integer, Real

    return [Real(d.low, d.high, name=d.name) if d.values is None
            else Integer(0, len(d.values) - 1, name=d.name) if d.ordinal
            else Categorical(list(range(len(d.values))), name=d.name) for d in dims]


class SkoptGP(PeerOptimiser):
    Config = SkoptGPConfig
    requires = Extra("skopt", ("skopt",), "scikit-optimize")
    library = "scikit-optimize"

    def _propose(self, sampler_seed: int) -> dict[str, Any]:
        with warnings.catch_warnings():  # optimisers never print: a repeated point is redrawn by skopt itself
            warnings.simplefilter("ignore", UserWarning)
            return self._ask_skopt(sampler_seed)

    def _ask_skopt(self, sampler_seed: int) -> dict[str, Any]:
        from skopt import Optimizer
        from skopt.utils import cook_estimator, normalize_dimensions

        c = self.config
        space = normalize_dimensions(_dimensions(self.dims))
        seed = sampler_seed % 2**31
        estimator = cook_estimator("GP", space=space, random_state=seed, noise=c.noise)
        peer = Optimizer(space, base_estimator=estimator, n_initial_points=c.n_initial_points, acq_func=c.acq_func,
                         acq_optimizer=c.acq_optimizer, random_state=seed,
                         acq_func_kwargs={"xi": c.xi, "kappa": c.kappa})
        losses = [-t.score for t in self.completed]
        told = [t for t in self.history if t.score is not None or losses]
        if told:
            worst = max(losses, default=0.0)
            peer.tell([[to_peer(self.dims, t.params)[d.name] for d in self.dims] for t in told],
                      [-t.score if t.score is not None else worst for t in told])
        return dict(zip([d.name for d in self.dims], peer.ask()))
