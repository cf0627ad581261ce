"""Every feasible point of a discrete space once: sweeps, hand-tuned references, calibration."""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.optimiser import Optimiser
from gaitctl.core.space import ParameterSpace


class GridConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    order: Literal["shuffled", "ascending"] = Field(
        "shuffled", description="shuffled (seeded) guards against drift over a session; ascending sweeps in grid order")


class GridSweep(Optimiser):
    Config = GridConfig

    @classmethod
    def check(cls, config: GridConfig, space: ParameterSpace) -> list[tuple[tuple, str]]:
        if not space.is_discrete:
            return [((), "a grid sweep needs a discrete space")]
        too_many = space.enumeration_problem()
        return [((), f"a grid sweep lists every point, but {too_many}")] if too_many else []

    def __init__(self, config: GridConfig | None = None, *, space: ParameterSpace, seed: int = 0):
        super().__init__(config, space=space, seed=seed)
        size = space.grid_size()
        self._order = (np.random.default_rng(np.random.SeedSequence([seed, 4])).permutation(size)
                       if self.config.order == "shuffled" else np.arange(size))

    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        return self.space.point(int(self._order[len(self.history) % len(self._order)]))

    def stop_reason(self) -> str | None:
        if len(self.history) >= len(self._order):
            return f"all {len(self._order)} grid points measured"
        return None
