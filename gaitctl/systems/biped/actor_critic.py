"""Tedrake, Zhang and Seung's stochastic policy gradient with eligibility traces (Kimura and
Kobayashi's actor-critic) on the biped's return map: one small change to the ankle policy on
every step.

Policy u = sum_i w_i phi_i(theta_roll, theta_roll') over non-overlapping tiles (5 x 7), one
output mirrored to both ankles; value J_v = sum_i v_i psi_i(theta_roll') over 11 tiles. Step n
runs w + z(n), z ~ N(0, sigma^2 I), from crossing x(n) to crossing x(n+1); then (eq. 8-11)

    delta(n) = g(n) + gamma J_v(x(n+1)) - J_v(x(n))
    e_i(n)   = gamma e_i(n-1) + b_i(n) z_i(n)
    w       <- w - eta_w delta(n) e(n), each w_i kept within the servos' +-command_limit
    v_i     <- v_i + eta_v delta(n) psi_i(x(n))

with w(0) = e(0) = 0 and v(0) such that J_v(x) = g(x) / (1 - gamma). g(n) = -score is the
cost of the crossing the step reached, the one z(n) can influence (docs/biped.md says why).
b_i(n) (tiles used in the step) and x(n), x(n+1) come from the trial's observations, z(n)
from its `noise` parameter: the log alone replays the whole learning history.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from gaitctl.core.errors import InputError, Problem
from gaitctl.core.optimiser import Optimiser
from gaitctl.core.space import ParameterSpace, Structured
from gaitctl.core.trial import FinishedTrial
from gaitctl.runs.log import LOG_NAME
from gaitctl.runs.sources import RunSource, SourceRun, read_run, unreadable_source
from gaitctl.runs.state import finished_trial

from .servo import Servo
from .tiles import Axis, TilePolicy

DIMENSIONS = ("policy", "noise")
TILINGS = ("policy_roll", "policy_roll_velocity", "value_roll_velocity")
# The states the walker visits below falling: each tiling must cover them.
ROLL_RANGE = (-0.25, 0.25)
VELOCITY_RANGE = (-1.8, 1.8)
VALUE_RANGE = (0.0, 1.8)


class Tiling(BaseModel):
    """One axis of a tile coding; `covers` is the range of states it must span."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    low: float
    high: float
    tiles: int = Field(ge=1, le=200)
    covers: ClassVar[tuple[float, float]] = (0.0, 0.0)
    unit: ClassVar[str] = ""

    @model_validator(mode="after")
    def _check(self) -> Tiling:
        if not self.low < self.high:
            raise ValueError(f"`low < high` must hold, but got low={self.low}, high={self.high}")
        low, high = self.covers
        if self.low > low or self.high < high:
            raise ValueError(f"the tiling spans {self.low:g} .. {self.high:g} {self.unit} but the walker's states "
                             f"span {low:g} .. {high:g} {self.unit}; states outside it would activate no tile")
        return self

    def axis(self) -> Axis:
        return Axis(self.low, self.high, self.tiles)


class RollTiling(Tiling):
    covers, unit = ROLL_RANGE, "rad"


class VelocityTiling(Tiling):
    covers, unit = VELOCITY_RANGE, "rad/s"


class ValueTiling(Tiling):
    covers, unit = VALUE_RANGE, "rad/s"


class ActorCriticConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    sigma: float = Field(0.02, ge=0, description="rad, std of the exploration z_i added to each weight per step")
    eta_w: float = Field(2.0, ge=0, description="policy learning rate eta_w")
    eta_v: float = Field(0.1, ge=0, description="value learning rate eta_v")
    gamma: float = Field(0.1, ge=0, json_schema_extra={"exclusiveMaximum": 1},
                         description="eligibility discount, below 1 (the paper: best in 0 .. 0.2)")
    policy_roll: RollTiling = RollTiling(low=-0.3, high=0.3, tiles=5)
    policy_roll_velocity: VelocityTiling = VelocityTiling(low=-2.0, high=2.0, tiles=7)
    value_roll_velocity: ValueTiling = ValueTiling(low=-0.2, high=2.0, tiles=11)
    command_limit: float = Field(Servo.limit, gt=0, description="rad: the ankle command range the robot executes "
                                 "(its servos'); each w_i is kept within it")
    learn: bool = Field(True, description="false: run the policy frozen (evaluation)")
    start_from: RunSource | None = Field(None, description="a run whose learned w and v are the starting point")

    @field_validator("gamma")
    @classmethod
    def _below_one(cls, gamma: float) -> float:
        if gamma >= 1:
            raise ValueError(f"must be less than 1, but got {gamma:g}: the critic starts at v(0), J_v = g / (1 - gamma), "
                             "a cost discounted over the steps to come, finite only below 1; the paper's "
                             "0 <= gamma <= 1 is the range of its derivation, and it learns best with 0 .. 0.2")
        return gamma


class ActorCritic(Optimiser):
    Config = ActorCriticConfig
    online = True
    handles_structured = True  # ask() builds the policy and noise itself

    @classmethod
    def check(cls, config: ActorCriticConfig, space: ParameterSpace) -> list[tuple[tuple, str]]:
        if set(space.dimensions) != set(DIMENSIONS) or not all(isinstance(space.dimensions[n], Structured)
                                                               for n in DIMENSIONS):
            return [((), "actor_critic searches a space of exactly two structured dimensions, "
                          "policy: {structured: true} and noise: {structured: true}")]
        source = getattr(config, "start_from", None)  # biped_feedback shares this check and reads no run
        if source is None:
            return []
        missing = unreadable_source(source)
        if missing:
            return [(("start_from", "run"), missing)]
        if (Path(source.run) / LOG_NAME).is_file():  # one its recipe makes first is checked when read
            problem = source_problem(read_run(source.run), config)
            if problem:
                return [(("start_from",), f"{source.run}: {problem}")]
        return []

    @classmethod
    def warnings(cls, config: ActorCriticConfig, space: ParameterSpace) -> list[tuple[tuple, str]]:
        # w changes by eta_w * delta * e, and e is built from z ~ N(0, sigma^2): either at 0 keeps w
        wide = [(("command_limit",), f"is {config.command_limit:g} rad, beyond the biped's servos' "
                                     f"{Servo.limit:g} rad: the simulated biped clips every command to that, so a "
                                     "weight past it commands nothing more and only drifts")] \
            if config.command_limit > Servo.limit else []
        if not config.learn:
            return wide
        return wide + [((name,), "is 0 while learn is true, so the policy never changes and nothing is learned; "
                                 "set learn: false to run the policy frozen")
                       for name in ("sigma", "eta_w") if getattr(config, name) == 0]

    @classmethod
    def prerequisites(cls, config: ActorCriticConfig) -> list[tuple[str, str]]:
        source = config.start_from
        return [(source.run, source.recipe)] if source and source.recipe else []

    def __init__(self, config: ActorCriticConfig | None = None, *, space: ParameterSpace, seed: int = 0):
        super().__init__(config, space=space, seed=seed)
        c = self.config
        self.roll, self.velocity = c.policy_roll.axis(), c.policy_roll_velocity.axis()
        self.value_axis = c.value_roll_velocity.axis()
        self.weights = np.zeros(self.roll.tiles * self.velocity.tiles)
        self.trace = np.zeros_like(self.weights)
        self.value: np.ndarray | None = None  # set from the first step's target (x_d is the robot's)
        self.source: dict[str, Any] | None = None
        if c.start_from is not None:
            problem = source_problem(read_run(c.start_from.run), c)
            if problem:  # a run made before this one started (a prerequisite)
                raise InputError(Problem(c.start_from.run, problem))
            self.weights, self.value, self.source = learned(c.start_from.run, space)

    def policy(self, weights: np.ndarray | None = None) -> TilePolicy:
        return TilePolicy(self.roll, self.velocity, list(self.weights if weights is None else weights))

    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        sigma = self.config.sigma if self.config.learn else 0.0
        z = rng.normal(0.0, sigma, self.weights.size) if sigma > 0 else np.zeros(self.weights.size)
        return {"policy": self.policy(self.weights + z).as_params(), "noise": z.tolist()}

    def tell(self, trial: FinishedTrial) -> None:
        super().tell(trial)
        seen = trial.observations
        if trial.score is None or "roll_velocity" not in seen:
            return
        c = self.config
        if self.value is None:
            self.value = initial_value(self.value_axis, seen["target_roll_velocity"], c.gamma)
        if not c.learn:
            return
        delta = -trial.score + c.gamma * self.estimate(seen["roll_velocity"]) - self.estimate(
            seen["start_roll_velocity"])
        used = np.zeros_like(self.weights)
        used[seen["tiles"]] = 1.0
        self.trace = c.gamma * self.trace + used * np.asarray(trial.params["noise"])
        # Projected onto the commands the robot executes: beyond the servo's range a weight
        # commands nothing more, its noise changes no outcome and its updates would only
        # random-walk it away, from where it returns slowly when the terrain asks for less.
        self.weights = np.clip(self.weights - c.eta_w * delta * self.trace, -c.command_limit, c.command_limit)
        k = self.value_axis.index(seen["start_roll_velocity"])
        if k >= 0:
            self.value[k] += c.eta_v * delta

    def estimate(self, roll_velocity: float) -> float:
        """J_v at a crossing with this roll velocity (0 outside the value tiling)."""
        k = self.value_axis.index(roll_velocity)
        return float(self.value[k]) if k >= 0 and self.value is not None else 0.0

    def describe(self) -> dict[str, Any]:
        return {"sources": [self.source]} if self.source else {}

    def final_params(self) -> dict[str, Any]:
        """The policy w as learnt so far (without the exploration z)."""
        return {"policy": self.policy().as_params()}


def initial_value(axis: Axis, target: float, gamma: float) -> np.ndarray:
    """v with J_v = g / (1 - gamma) at each tile's centre (roll 0 at the crossing)."""
    return np.array([0.5 * (centre - target) ** 2 / (1.0 - gamma) for centre in axis.centres()])


def source_problem(run: SourceRun, config: ActorCriticConfig | None = None) -> str | None:
    """Why `run` cannot give its learned w and v (to a learner with `config`'s tilings, if given):
    a weight is a tile's, so the tilings must be the same; the learning rates need not be."""
    logged = run.recipe.get("optimiser") or {}
    if logged.get("kind") != "actor_critic":
        return "a learned policy is taken from a run of the actor_critic optimiser"
    for name in TILINGS if config is not None else ():
        mine = getattr(config, name).model_dump()
        if logged.get(name, mine) != mine:
            return (f"it learned on the tiling {name}: {_tiling(logged[name])}, not this recipe's "
                    f"{_tiling(mine)}; its weights and values belong to its own tiles")
    return None


def _tiling(values: dict[str, Any]) -> str:
    return "{" + ", ".join(f"{k}: {v:g}" for k, v in values.items()) + "}"


def learned(path: str, space: ParameterSpace) -> tuple[np.ndarray, np.ndarray | None, dict[str, Any]]:
    """The w and v an actor_critic run ended with: its logged trials replayed through it."""
    run = read_run(path)
    problem = source_problem(run)
    if problem:
        raise InputError(Problem(path, problem))
    options = {k: v for k, v in run.recipe["optimiser"].items() if k != "kind"}
    learner = ActorCritic(ActorCriticConfig(**{**options, "start_from": None}), space=space,
                          seed=run.recipe.get("seed", 0))
    for _, record in sorted(run.state.final.items()):
        learner.tell(finished_trial(record, run.path))
    return learner.weights, learner.value, {"run": path, "log_sha256": run.log_sha256, "trials": len(run.state.final)}
