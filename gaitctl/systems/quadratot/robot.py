"""The QuadraTot quadruped: in MuJoCo when its hardware profile says `simulated`, else on its
Dynamixel servo bus; either way every command passes the same servo safety layer first.

In simulation:

A trial plays the motion model for 12 s through the servo safety layer (ramped in from rest
and back out, so a leaning end pose earns nothing), on a floor whose friction varies from
trial to trial, with noise on every servo command. The tracker sees the LED on the robot at
the start and at the end (after the return to rest) with pixel noise; the score is the
distance between them in body lengths per minute, as the report's Table 1. On the rig the
positions stream to the servos at the control rate and a real tracker (wiitrack) measures.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.errors import GaitctlError, InputError, RobotFault, RobotLost
from gaitctl.core.extras import Extra
from gaitctl.core.profiles import load_profile, profile_problems
from gaitctl.core.robot import Robot
from gaitctl.core.trial import Execution, Series
from gaitctl.rigs.dynamixel import DYNAMIXEL_SDK
from gaitctl.rigs.servo_profile import ServoProfile
from gaitctl.rigs.servo_safety import ServoSafety

from . import motion
from .simulator import NO_LOAD_RPM, calibrated_body, walk
from .space import SCORE_UNIT

MUJOCO = Extra("quadratot", ("mujoco",), "MuJoCo")
_MODEL_PARAMETERS = {"sine5": ["amplitude", "wavelength", "scale", "front_back", "left_right"],
                     "cppn": ["weights"]}
_MODEL_PARAMETERS["sine7"] = _MODEL_PARAMETERS["sine5"] + ["outer_phase", "back_phase"]


def scored_seconds(duration_s: float, ramp_s: float) -> float:
    """The time a run's distance is divided by: the gait between the ramps in and out, as the
    logs' factor 0.0838 does (the original played 1 s in, 10 s of gait, 1 s out and counted 10 s);
    a run of at most two ramps (a test's) has no such part and counts its whole length."""
    return duration_s - 2 * ramp_s if duration_s > 2 * ramp_s else duration_s


class BodyOptions(BaseModel):
    """Any of the simulator's `Body` parameters, each within its physical range."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    tilt: float | None = Field(None, ge=0, le=1)
    kp: float | None = Field(None, gt=0, description="servo stiffness, N m / rad")
    inner_sign: Literal[-1.0, 1.0] | None = None
    outer_sign: Literal[-1.0, 1.0] | None = None
    shank_m: float | None = Field(None, gt=0, le=0.3)
    friction: float | None = Field(None, gt=0)
    torque_scale: float | None = Field(None, gt=0, le=2, description="stall torque and no-load speed / the datasheet's")
    plate_kg: float | None = Field(None, gt=0, le=5)
    moving_speed_rpm: float | None = Field(None, gt=0, le=NO_LOAD_RPM)


class QuadratotConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    model: Literal["sine5", "sine7", "cppn"] = Field("sine5", description="cppn: a HyperNEAT substrate network")
    cppn_period_s: float = Field(1.5, gt=0, description="gait period of the cppn model's phase inputs")
    profile: str = Field("hardware_profiles/quadratot_sim.yaml", description="servo bus hardware profile")
    duration_s: float = Field(12.0, gt=0, le=120, description="length of one run")
    friction: float | None = Field(None, gt=0, description="mean floor friction; unset, the calibrated body's")
    friction_spread: float = Field(0.1, ge=0, lt=1, description="trial-to-trial friction variation (fraction)")
    servo_noise: float = Field(2.0, ge=0, description="noise on every servo command (AX-12 units)")
    tracker_pixel_m: float = Field(0.003, gt=0, description="overhead tracker resolution at the floor")
    tracker_noise_px: float = Field(0.5, ge=0)
    body: BodyOptions = Field(default_factory=lambda: BodyOptions(), description="the simulated body's parameters "
                              "in place of the calibrated ones (calibration.json); unset fields keep theirs")


class Quadratot(Robot):
    Config = QuadratotConfig
    provides_truth = True
    simulator = (*(f"systems/quadratot/{name}" for name in ("motion.py", "simulator.py", "space.py", "calibration.json",
                                                             "robot.py")), "rigs/servo_safety.py")

    @classmethod
    def score_unit(cls, config: QuadratotConfig) -> str:
        return SCORE_UNIT

    @classmethod
    def needs(cls, config: QuadratotConfig) -> tuple[Extra, ...]:
        """MuJoCo in simulation, the Dynamixel SDK on the rig."""
        try:
            simulated = load_profile(config.profile, ServoProfile).simulated
        except InputError:
            return ()  # reported by check
        return (MUJOCO,) if simulated else (DYNAMIXEL_SDK,)

    @classmethod
    def check(cls, config: QuadratotConfig, space) -> list[tuple[tuple, str]]:
        problems = [((), f"the {config.model} motion model needs a dimension {name!r}")
                    for name in _MODEL_PARAMETERS[config.model] if name not in space.dimensions]
        try:
            profile = load_profile(config.profile, ServoProfile)
            if [s.name for s in profile.servos] != motion.SERVOS:
                problems.append((("profile",), f"the servos must be {motion.SERVOS}, in that order"))
        except InputError as exc:
            problems.extend(profile_problems(exc))
        return problems

    @classmethod
    def warnings(cls, config: QuadratotConfig, space) -> list[tuple[tuple, str]]:
        try:
            ramp = load_profile(config.profile, ServoProfile).limits.ramp_s
        except InputError:
            return []  # an error of check's
        if config.duration_s > 2 * ramp:
            return []
        return [(("duration_s",), f"{config.duration_s:g} s is at most two ramps of ramp_s {ramp:g} s "
                                  f"({config.profile}), so the gait never plays at full amplitude and the speed "
                                  f"measured is mostly ramp; a gait's speed needs duration_s above {2 * ramp:g} s")]

    def connect(self) -> None:
        self.profile: ServoProfile = load_profile(self.config.profile, ServoProfile)
        self.safety = ServoSafety(self.profile)
        fitted = calibrated_body()  # the simulated robot's fitted model, with the recipe's own settings
        self.body = replace(fitted, **{k: float(v) for k, v in self.config.body.model_dump(exclude_none=True).items()})
        self.bus = None
        if not self.profile.simulated:
            from gaitctl.rigs.dynamixel import DynamixelBus

            self.bus = DynamixelBus(self.profile)
            self.bus.open()
            self.commanded = self.bus.rest(self.safety)
        if self.config.model == "cppn":
            low = np.array([s.min for s in self.profile.servos], dtype=float)
            high = np.array([s.max for s in self.profile.servos], dtype=float)
            self.model = lambda params, t: motion.substrate_controller(params["weights"], t, low, high,
                                                                       self.config.cppn_period_s)
        else:
            self.model = motion.MODELS[self.config.model]

    def execute(self, params: dict[str, Any], rng: np.random.Generator) -> Execution:
        c = self.config
        ticks = int(round(c.duration_s * self.profile.limits.control_hz))
        t = np.arange(ticks) / self.profile.limits.control_hz
        try:
            with np.errstate(all="ignore"):  # non-finite commands are held by the safety layer
                commands = self.model(params, t)
        except (ArithmeticError, ValueError) as exc:
            raise RobotFault(f"the {c.model} motion model cannot play {params}: {exc}") from None
        if self.bus is not None:
            if self.bus.broken:
                self.bus.reconnect()
                self.commanded = self.bus.rest(self.safety)
            elif not self.bus.armed:  # parked (torque off) since the last trial: arm again, explicitly
                self.bus.arm()
                self.commanded = self.bus.rest(self.safety)
            return self._play(self.safety.run(commands, c.duration_s, start=self.commanded))
        positions = self.safety.run(commands, c.duration_s)  # each simulated run starts at rest
        mean = self.body.friction if c.friction is None else c.friction
        friction = mean * (1 + rng.uniform(-c.friction_spread, c.friction_spread))
        result = walk(positions, self.profile, friction, c.servo_noise, rng, self.body)
        seen = [np.round(xy / c.tracker_pixel_m + rng.normal(0, c.tracker_noise_px, 2)) * c.tracker_pixel_m
                for xy in (result.start_xy, result.end_xy)]
        distance = float(np.linalg.norm(seen[1] - seen[0]))
        speed = distance / self.profile.body_length_m / (scored_seconds(c.duration_s, self.profile.limits.ramp_s) / 60.0)
        observations = {"distance_m": distance, "heading_deg": float(np.degrees(np.arctan2(*(seen[1] - seen[0])[::-1]))),
                        "fell": result.fell, "floor_friction": friction}
        raw = {**self._servo_series(positions, result.reads), "led": Series(("t_s", "x_m", "y_m"), result.track)}
        return Execution(truth=speed, observations=observations, raw=raw)

    def _play(self, positions: np.ndarray) -> Execution:
        late, reads = self._send(positions)
        final = self._settled()
        return Execution(observations={"duration_s": self.config.duration_s, "final_positions": final,
                                       "late_s": late}, raw=self._servo_series(positions, reads))

    def _servo_series(self, goals: np.ndarray, reads: np.ndarray) -> dict[str, Series]:
        """The goals sent at every control tick, and the present positions read during the run
        (rows (t, servo index, position)) as one column per servo, NaN where another was read."""
        names = tuple(s.name for s in self.profile.servos)
        t = np.arange(len(goals)) / self.profile.limits.control_hz
        present = np.full((len(reads), len(names)), np.nan)
        present[np.arange(len(reads)), reads[:, 1].astype(int)] = reads[:, 2]
        return {"servo_goals": Series(("t_s", *names), np.column_stack([t, goals])),
                "servo_present": Series(("t_s", *names), np.column_stack([reads[:, 0], present]))}

    def _settled(self) -> list[int]:
        """Where the servos came to rest; RobotLost when one is limp or in alarm, or cannot get
        to its goal (health check)."""
        limits = self.profile.limits
        problems = self.bus.health()
        if problems:
            raise RobotLost("; ".join(problems) + ": the run did not play as commanded")
        deadline = time.monotonic() + limits.settle_s
        while True:
            final = self.bus.read()
            miss = np.abs(np.array(final) - self.commanded)
            if np.all(miss <= limits.stall_units):
                return final
            if time.monotonic() >= deadline:
                worst = int(np.argmax(miss))
                raise RobotLost(f"servo {self.profile.servos[worst].name} is {int(miss[worst])} units from its goal "
                                f"after the run: a leg is stuck, or the robot has fallen")
            time.sleep(0.02)

    def _send(self, positions: np.ndarray) -> tuple[float, np.ndarray]:
        late, reads = self.bus.stream(positions, self.profile.limits.control_hz, self.profile.limits.read_hz)
        self.commanded = positions[-1]
        return late, reads

    def safe_state(self) -> None:
        bus = getattr(self, "bus", None)
        unconfirmed = bus.torque_off() if bus is not None else []
        if unconfirmed:
            raise GaitctlError(f"servo ids {unconfirmed} did not confirm torque off: they may still hold their "
                               "last goal; switch the rig's power off")

    def close(self) -> None:
        bus = getattr(self, "bus", None)
        if bus is not None:
            bus.close()
