"""Optimisers: ask/tell strategies behind one base class (see `base.Optimiser`)."""

from gaitctl.core.optimiser import Optimiser, ask_rng

__all__ = ["Optimiser", "ask_rng"]
