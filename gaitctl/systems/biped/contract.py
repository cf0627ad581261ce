"""What the optimiser contract (`gaitctl.testing.OptimiserContract`) drives the biped's
learners on: the space of a tile-coded ankle policy (`ANKLE_POLICY`), scored by how close its
commands are to the hand-designed law's, and a policy chosen with no search as the baseline
(tests/test_contracts.py's `PolicyContract` offers them)."""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from .feedback import BipedFeedbackConfig, law
from .tiles import ZERO_ROLL, ZERO_VELOCITY, TilePolicy


ANKLE_POLICY = {"dimensions": {"policy": {"structured": True}, "noise": {"structured": True}}}  # a SpaceSpec


def ankle_policy_bump() -> Callable[[dict[str, Any]], float]:
    """How close a policy's ankle commands are to the hand-designed law's, over a grid of states
    (whatever tiling either uses)."""
    target = law(BipedFeedbackConfig())
    states = [(r, v) for r in np.linspace(-0.25, 0.25, 9) for v in np.linspace(-1.8, 1.8, 9)]
    wanted = np.array([target(r, v) for r, v in states])

    def objective(params: dict[str, Any]) -> float:
        policy = TilePolicy.from_params(params["policy"])
        got = np.array([policy.command(r, v)[0] for r, v in states])
        return math.exp(-float(np.mean((got - wanted) ** 2)) / (2 * 0.05**2))
    return objective


def blind_policy(rng: np.random.Generator) -> dict[str, Any]:
    """A random policy within the servos' range and no exploration noise."""
    policy = TilePolicy(ZERO_ROLL, ZERO_VELOCITY, rng.uniform(-0.15, 0.15, 35).tolist())
    return {"policy": policy.as_params(), "noise": [0.0] * 35}
