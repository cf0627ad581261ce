"""Layer 4, the general optimisers: ask/tell strategies behind `gaitctl.core.optimiser.Optimiser`
(random, grid, explore, bayesian, the hill climbers, Nelder-Mead, policy gradient, regression, and
the peers). They import the core, runs and bo, never a system."""

from gaitctl.core.optimiser import Optimiser, ask_rng

__all__ = ["Optimiser", "ask_rng"]
