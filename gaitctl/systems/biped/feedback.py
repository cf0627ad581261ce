"""The hand-designed ankle-roll feedback the learned policy is compared with: it needs no
learning, so every step runs the same law, sampled on a fine tiling of (roll, roll velocity).

In each ankle's own (mirrored) frame, roll < 0 means leaning onto that foot. While a foot is
the stance foot the law pumps the rocking towards the energy of the desired crossing:

    u = -sign(roll') clip(k (v_d - v_eq), 0, u_max)
    v_eq^2 = roll'^2 + 2 m g (d |roll| + (R - h) roll^2 / 2) / I_c

(v_eq is the crossing velocity the present energy would give: the potential energy of the
rocking body on its foot to second order in the roll); the swing ankle holds zero. It only
pumps: above the target the touch-downs and rolling resistance take the energy out. Tilting the body outward
while it rolls out and inward while it rolls in both do positive work.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.optimiser import Optimiser

from .actor_critic import ActorCritic
from .model import FLAT, G_EARTH, Body, Plant
from .servo import Servo
from .tiles import Axis, TilePolicy


class BipedFeedbackConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    gain: float = Field(0.1, ge=0, description="k, rad of ankle per rad/s of crossing-velocity error")
    limit: float = Field(0.05, ge=0, le=Servo.limit, description="u_max, rad (at most the servo's range)")
    target_roll_velocity: float = Field(1.0, gt=0, description="v_d, rad/s")
    roll_tiles: int = Field(41, ge=5, le=400, description="tiles over roll the law is sampled on")
    velocity_tiles: int = Field(41, ge=5, le=400, description="tiles over roll velocity")


def law(config: BipedFeedbackConfig, body: Body = Body()):
    scale = 2.0 * body.mass * G_EARTH / Plant(body, FLAT).roll_inertia()
    offset, curvature = body.half_spacing, 0.5 * (body.foot_radius - body.com_height)

    def u(roll: float, rate: float) -> float:
        if roll >= 0.0:
            return 0.0
        v_eq = math.sqrt(rate * rate + scale * (offset * -roll + curvature * roll * roll))
        push = min(max(config.gain * (config.target_roll_velocity - v_eq), 0.0), config.limit)
        return -math.copysign(push, rate)

    return u


class BipedFeedback(Optimiser):
    Config = BipedFeedbackConfig
    check = ActorCritic.check
    handles_structured = True  # ask() builds the policy and noise itself
    online = True  # one step a trial, as the learner it is compared with

    @classmethod
    def check_with(cls, config: BipedFeedbackConfig, others) -> list[tuple[tuple, str]]:
        kind, robot = others.get("robot", ("", None))
        target = getattr(robot, "target_roll_velocity", None)
        if kind != "biped" or target is None or target == config.target_roll_velocity:
            return []
        return [(("target_roll_velocity",), f"the law's target_roll_velocity is {config.target_roll_velocity:g} "
                 f"rad/s, but the robot's is {target:g} rad/s: the law would pump towards another crossing velocity "
                 "than the one each step is scored against; set them alike")]

    def policy(self) -> TilePolicy:
        c = self.config
        return TilePolicy.of(law(c), Axis(-0.3, 0.3, c.roll_tiles), Axis(-2.0, 2.0, c.velocity_tiles))

    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        policy = self.policy()
        return {"policy": policy.as_params(), "noise": [0.0] * policy.size}

    def final_params(self) -> dict[str, Any]:
        return {"policy": self.policy().as_params()}
