"""The passive-dynamic biped (Toddler) walking on, one return-map step a trial, in either model
`model:` names (`walker_for`): the frontal-plane ODE (walker.py) or the 3-D MuJoCo model
(walker3d.py), which checks contact and limits the ankle servos.

A trial's `policy` parameter is a tile-coded ankle-roll law (`gaitctl.systems.biped.tiles`); the robot
runs it at 100 Hz for one step, from one crossing of theta_roll = 0 (rolling onto the left
foot) to the next, and keeps walking into the next trial. The reset controller places the robot
at a random return-map state, most likely the least visited so far, whenever it halts, falls
or has walked for `reset.every_s`: each reset is an `event`, after the step that ended (or,
the first, before the first step). The score is -g(x^), the cost of
the crossing it reached as the robot's own state estimate sees it (the paper's x^).

On resume `replay` restores the exact state the last logged step ended in, so a killed run
walks on exactly as the uninterrupted one would have.

With a `profile` of kind `biped` that is not simulated, the robot is the real one
(`rigrobot.RigWalk`): the policy runs at 100 Hz from its IMU to its ankle servos, and the
score is the same cost of the crossing its own IMU saw.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from gaitctl.core.errors import InputError, RobotFault
from gaitctl.core.extras import Extra
from gaitctl.core.profiles import load_profile, profile_problems
from gaitctl.core.robot import Robot
from gaitctl.core.space import Structured
from gaitctl.core.trial import Execution, FinishedTrial

from .body3d import Body3D, calibrated
from .model import Body, Terrain
from .tiles import TilePolicy
from .walker import Noise, State, Walker
from .walker3d import Walker3D

MUJOCO = Extra("biped", ("mujoco",), "MuJoCo")  # the 3-D model

# Each terrain field's range, once: the recipe's terrain and a change of it take the same.
LateralSlope = Annotated[float, Field(ge=-0.1, le=0.1)]
Ramp = Annotated[float, Field(ge=0.0, le=0.06)]
RollingDamping = Annotated[float, Field(ge=0.0, le=1.0)]
BumpsMm = Annotated[float, Field(ge=0.0, le=10.0)]


class TerrainConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    lateral_slope: LateralSlope = Field(0.0, description="rad, ground tilted about the walking direction")
    ramp: Ramp = Field(0.0, description="rad, downhill slope along the walking direction")
    rolling_damping: RollingDamping = Field(0.0, description="N m s/rad of extra rolling resistance (carpet)")
    bumps_mm: BumpsMm = Field(0.0, description="standard deviation of each foothold's height, mm")

    def terrain(self) -> Terrain:
        return Terrain(**self.model_dump())


class TerrainChange(BaseModel):
    """From a step on, the terrain fields it names change; the others stay as they were."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    from_step: int = Field(ge=1, description="the first step (trial index) walked on this terrain")
    lateral_slope: LateralSlope | None = Field(None, description="rad; unset: as before")
    ramp: Ramp | None = Field(None, description="rad; unset: as before")
    rolling_damping: RollingDamping | None = Field(None, description="N m s/rad; unset: as before")
    bumps_mm: BumpsMm | None = Field(None, description="mm; unset: as before")

    def applied_to(self, terrain: TerrainConfig) -> TerrainConfig:
        return terrain.model_copy(update=self.model_dump(exclude={"from_step"}, exclude_none=True))


class NoiseConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    torque_nm: float = Field(Noise.torque, ge=0.0, description="disturbance torque D(t), std per control period")
    roll_rad: float = Field(Noise.roll, ge=0.0, description="state estimate of theta_roll, std")
    roll_velocity_rad_s: float = Field(Noise.roll_velocity, ge=0.0, description="state estimate of its rate, std")


class ResetConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    every_s: float = Field(10.0, gt=0, description="reset after this long of walking since the last reset")
    halt_speed: float = Field(0.1, ge=0, description="rad/s: a crossing slower than this is too slow (`too_slow`)")
    too_slow: bool = Field(False, description="also reset after a crossing slower than `halt_speed`, which would "
                                              "halt soon after; off as in the paper, which resets on halting "
                                              "standing still or every 10 s: the slow rocking before a halt is "
                                              "the learner's to get out of")
    low: float = Field(0.1, ge=0, description="rad/s, lowest roll velocity a reset places the robot at")
    high: float = Field(1.4, gt=0, description="rad/s, highest")
    bins: int = Field(15, ge=1, le=200, description="return-map bins whose visits bias the resets")

    @model_validator(mode="after")
    def _order(self) -> ResetConfig:
        if self.high <= self.low:
            raise ValueError(f"`low < high` must hold, but got low={self.low}, high={self.high}")
        return self


class BodyConfig(BaseModel):
    """The 3-D model's physical options (`model: mujoco`; body3d.py has the rest and their sources)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    mu: float = Field(Body3D.mu, gt=0, description="sliding friction between sole and floor")
    servo_torque_nm: float = Field(Body3D.servo_torque, gt=0, description="the ankle servos' stall torque, N m")
    servo_speed_rpm: float = Field(round(Body3D.servo_speed * 60 / (2 * math.pi), 6), gt=0,
                                   description="the ankle servos' no-load speed, rpm")
    foot_spacing_m: float = Field(Body3D.foot_spacing, gt=0, description="between the two ankle-roll axes, m")
    foot_width_m: float = Field(Body3D.foot_width, gt=0, description="each sole across, m; below foot_spacing_m")

    @model_validator(mode="after")
    def _feet_apart(self) -> BodyConfig:
        if self.foot_width_m >= self.foot_spacing_m:
            raise ValueError(f"the feet overlap: foot_width_m ({self.foot_width_m:g}) must be less than "
                             f"foot_spacing_m ({self.foot_spacing_m:g}), the soles being centred on the ankles")
        return self

    def body(self) -> Body3D:
        """The calibrated 3-D body with these options."""
        return calibrated(mu=self.mu, servo_torque=self.servo_torque_nm,
                          servo_speed=self.servo_speed_rpm * 2 * math.pi / 60, foot_spacing=self.foot_spacing_m,
                          foot_width=self.foot_width_m)


class BipedConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    model: Literal["frontal", "mujoco"] = Field("frontal", description="the simulator: the frontal-plane ODE "
                                                                       "(walker.py) or the 3-D MuJoCo model "
                                                                       "(walker3d.py)")
    body: BodyConfig = BodyConfig()
    terrain: TerrainConfig = TerrainConfig()
    terrain_changes: list[TerrainChange] = Field([], description="later terrains, each from a step on")
    noise: NoiseConfig = NoiseConfig()
    reset: ResetConfig = ResetConfig()
    target_roll_velocity: float = Field(1.0, gt=0, description="rad/s at the crossing: the desired state x_d")
    start_roll_velocity: float | None = Field(None, ge=0, description="rad/s of the first step (default: a reset)")
    profile: str | None = Field(None, description="hardware profile of a biped rig (kind biped); unset: the "
                                                  "simulator")


def _load_rig_profile(path: str):
    from .rigprofile import BipedProfile

    return load_profile(path, BipedProfile)


def _rig_profile(config: BipedConfig):
    """The rig's profile when the robot is a real one; None for the simulator (or a bad profile,
    which check reports)."""
    if config.profile is None:
        return None
    try:
        profile = _load_rig_profile(config.profile)
    except InputError:
        return None
    return None if profile.simulated else profile


def walker_for(config: BipedConfig) -> Walker | Walker3D:
    """The simulator a config names, with its noise."""
    noise = Noise(config.noise.torque_nm, config.noise.roll_rad, config.noise.roll_velocity_rad_s)
    if config.model == "mujoco":
        return Walker3D(config.body.body(), noise=noise)
    return Walker(Body(), noise=noise)


def cost(roll: float, roll_velocity: float, target: float) -> float:
    """g(x) = 1/2 |x - x_d|^2 with x_d = (0 rad, target rad/s) at the crossing."""
    return 0.5 * (roll * roll + (roll_velocity - target) ** 2)


class Biped(Robot):
    Config = BipedConfig
    provides_truth = True
    simulator = tuple(f"systems/biped/{name}" for name in ("model.py", "servo.py", "tiles.py", "walker.py", "robot.py",
                                                           "body3d.py", "walker3d.py", "calibration3d.json"))
    units = {"roll_velocity": "rad/s", "crossing_velocity": "rad/s", "lateral_slope": "rad", "ramp": "rad",
             "rolling_damping": "N m s/rad", "bumps_mm": "mm"}

    @classmethod
    def has_truth(cls, config: BipedConfig) -> bool:
        return True  # the score is the robot's own estimate of its crossing, on the rig as in the simulator

    @classmethod
    def identity(cls, config: BipedConfig) -> dict[str, Any]:
        return {} if _rig_profile(config) is not None else super().identity(config)

    @classmethod
    def needs(cls, config: BipedConfig):
        profile = _rig_profile(config)
        if profile is None:
            return (MUJOCO,) if config.model == "mujoco" else ()
        if profile.servos.driver != "dynamixel":
            return ()
        from gaitctl.rigs.dynamixel import DYNAMIXEL_SDK

        return (DYNAMIXEL_SDK,)

    @classmethod
    def summary(cls, observations: dict[str, Any]) -> str:
        if "late_ticks" in observations and "roll_velocity" in observations:
            return (f"crossed at {observations['roll_velocity']:.2f} rad/s, worst tick "
                    f"{observations['max_late_ms']:.1f} ms late")
        if not {"outcome", "true_roll_velocity", "clearance_mm"} <= observations.keys():
            return ""
        clearance = f"clearance {observations['clearance_mm']:.1f} mm"
        if observations["outcome"] != "crossed":
            return f"{observations['outcome']}, {clearance}"
        return f"crossed at {observations['true_roll_velocity']:.2f} rad/s, {clearance}"

    @classmethod
    def check(cls, config: BipedConfig, space) -> list[tuple[tuple, str]]:
        if not isinstance(space.dimensions.get("policy"), Structured):
            return [((), "the biped runs a tile-coded ankle policy: the space needs policy: {structured: true}")]
        steps = [c.from_step for c in config.terrain_changes]
        if steps != sorted(set(steps)):
            return [(("terrain_changes",), f"from_step must increase, but got {steps}")]
        if config.profile is not None:
            try:
                _load_rig_profile(config.profile)
            except InputError as exc:
                return profile_problems(exc)
        return []

    def __init__(self, config: BipedConfig, *, space, seed: int = 0):
        super().__init__(config, space=space, seed=seed)
        self.walker = walker_for(config)
        self.visits = np.zeros(config.reset.bins)
        self.steps = 0
        self.since_reset = 0.0
        self.state: State | None = None
        self.estimate = (0.0, 0.0)
        self.rig = None

    def connect(self) -> None:
        profile = _rig_profile(self.config)
        if profile is not None:
            from .rigrobot import RigWalk

            self.rig = RigWalk(profile, self)
            self.rig.connect()

    def crossing_cost(self, roll: float, roll_velocity: float) -> float:
        """g(x) of a crossing against this run's target; the rig's steps (rigrobot) score by it too."""
        return cost(roll, roll_velocity, self.config.target_roll_velocity)

    def safe_state(self) -> None:
        if self.rig is not None:
            self.rig.safe_state()

    def close(self) -> None:
        if self.rig is not None:
            self.rig.close()

    def terrain(self, step: int) -> Terrain:
        return self._terrain_config(step).terrain()

    def _terrain_config(self, step: int) -> TerrainConfig:
        """The recipe's terrain with every change from a step at or before `step` applied in turn."""
        current = self.config.terrain
        for change in self.config.terrain_changes:
            if step >= change.from_step:
                current = change.applied_to(current)
        return current

    def execute(self, params: dict[str, Any], rng: np.random.Generator) -> Execution:
        if self.rig is not None:
            return self.rig.execute(params)
        try:
            policy = TilePolicy.from_params(params["policy"])
        except ValueError as exc:
            raise RobotFault(f"not a runnable ankle policy: {exc}") from None
        events = []
        if self.state is None:
            first = self.config.start_roll_velocity
            events.append(self._reset(rng, "start", "before") if first is None
                          else self._place(first, rng, "start", "before"))
        if any(change.from_step == self.steps for change in self.config.terrain_changes):
            events.append({"event": "terrain", "when": "before", **self._terrain_config(self.steps).model_dump()})
        start, start_estimate = self.state, self.estimate
        step, end = self.walker.step(start, policy, self.terrain(self.steps), rng)
        self.walked(step.duration)
        self.state, self.estimate = end, (step.roll, step.roll_velocity)
        self._visit(step.roll_velocity)
        g = cost(step.roll, step.roll_velocity, self.config.target_roll_velocity)
        reason = self.reset_reason(step.outcome, step.true_roll_velocity)
        if reason:
            slow = {"crossing_velocity": float(step.true_roll_velocity)} if reason == "too slow" else {}
            events.append(self._reset(rng, reason, "after", **slow))
        observations = {
            "roll": step.roll, "roll_velocity": step.roll_velocity, "true_roll_velocity": step.true_roll_velocity,
            "start_roll": start_estimate[0], "start_roll_velocity": start_estimate[1], "cost": g,
            "tiles": step.tiles, "outcome": step.outcome, "clearance_mm": 1000.0 * step.clearance,
            "duration_s": step.duration, "touchdowns": step.touchdowns, "airtime_s": step.airtime,
            "advance_mm": 1000.0 * step.advance, "friction_demand": step.friction_demand,
            "min_normal_n": step.min_normal, "max_ankle_torque_nm": step.max_ankle_torque, "slips": step.slips,
            "target_roll_velocity": self.config.target_roll_velocity,
            "state": self.state.as_list(), "next_start": list(self.estimate), "since_reset_s": self.since_reset}
        return Execution(truth=-g, observations=observations, events=events)

    def replay(self, trial: FinishedTrial) -> None:
        observations = trial.observations
        if "late_ticks" in observations:  # a step on the rig: no state to restore but the walking time
            self.steps, self.since_reset = trial.index + 1, observations["since_reset_s"]
            return
        if "state" not in observations:
            return
        self.steps = trial.index + 1
        self._visit(observations["roll_velocity"])
        self.state = State.from_list(observations["state"])
        self.estimate = tuple(observations["next_start"])
        self.since_reset = observations["since_reset_s"]

    # -- resets ----------------------------------------------------------------------------
    def walked(self, duration: float) -> None:
        """A step was walked (in the simulator or on the rig): counted, and its time since the last reset."""
        self.steps += 1
        self.since_reset += duration

    def reset_reason(self, outcome: str, crossing_velocity: float) -> str | None:
        """Why the robot is reset after a step, or None: the step's own outcome when it halted or
        fell; with `reset.too_slow`, "too slow" for a crossing below `reset.halt_speed`, which
        would halt soon after (the simulator's true velocity, the rig's measured one); then
        `walking_reset`. The simulator makes the reset, the rig asks its operator."""
        if outcome in ("fell", "halted"):
            return outcome
        if self.config.reset.too_slow and crossing_velocity < self.config.reset.halt_speed:
            return "too slow"
        return self.walking_reset()

    def walking_reset(self) -> str | None:
        """The reason "N s of walking" once the robot has walked `reset.every_s` since its last reset."""
        every = self.config.reset.every_s
        return f"{every:g} s of walking" if self.since_reset >= every else None

    def _reset(self, rng: np.random.Generator, reason: str, when: str, **why: float) -> dict[str, Any]:
        """Most likely the least visited bin: weights max(visits) - visits + 1, uniform inside."""
        r = self.config.reset
        weights = self.visits.max() - self.visits + 1.0
        bin_ = rng.choice(r.bins, p=weights / weights.sum())
        width = (r.high - r.low) / r.bins
        return self._place(r.low + width * (bin_ + rng.random()), rng, reason, when, **why)

    def _place(self, velocity: float, rng: np.random.Generator, reason: str, when: str,
               **why: float) -> dict[str, Any]:
        """The reset event: `when` it came ("before" the first step, "after" any other), its
        reason and what it measured (`why`), the roll velocity it placed the robot at."""
        self.state, self.since_reset = State.crossing(velocity), 0.0
        noise = self.walker.noise
        self.estimate = (noise.roll * rng.standard_normal(), velocity + noise.roll_velocity * rng.standard_normal())
        return {"event": "reset", "when": when, "reason": reason, **why, "roll_velocity": velocity}

    def _visit(self, velocity: float) -> None:
        r = self.config.reset
        if r.low <= velocity < r.high:
            self.visits[int((velocity - r.low) / (r.high - r.low) * r.bins)] += 1
