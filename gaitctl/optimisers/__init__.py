"""Optimisers: ask/tell strategies behind one base class (see `base.Optimiser`)."""

from .base import Optimiser, ask_rng

__all__ = ["Optimiser", "ask_rng"]
