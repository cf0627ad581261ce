"""A MuJoCo model of the 9-servo QuadraTot and one 12 s run of it.

The body is two plates joined by the centre hip (a vertical hinge). Four legs sit at the
plates' corners pointing diagonally outward; each has an inner joint at the body (its axis
leaning from across the leg toward vertical, so it lifts and swings the leg) and an outer
joint at the knee (across the leg). Servos are MuJoCo position actuators with the AX-12's
stall torque and torque-speed line; joint angle = (position - rest position) x 300 deg / 1023,
turned the way the servo's mounting turns it. Each servo's own controller moves its goal at
the moving speed the original code wrote into it (register 32 = 90, about 10 rpm, in every
version of Robot.py from October 2010 on), so a gait faster than that plays as the servo can
follow it. The free parameters (`Body`) are fitted to the real robot's logs; the fixed ones
are the AX-12 datasheet's. The positions `walk` receives have passed `ServoSafety` already.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields
from functools import cache
from pathlib import Path

import numpy as np

from gaitctl.rigs.servo_profile import ServoProfile

TIMESTEP = 0.002
UNITS_TO_RAD = math.radians(300.0 / 1023.0)
STALL_TORQUE = 1.5  # N m, AX-12 datasheet at 12 V
NO_LOAD_RPM = 114.0  # AX-12 datasheet at 12 V
RPM_PER_SPEED_UNIT = 0.111  # AX-12 moving-speed register (32): 1023 is 114 rpm
ORIGINAL_MOVING_SPEED = 90  # what Robot.py wrote into register 32 while the 2010 logs were recorded
_CORNERS = {"fl": (1, 1), "fr": (1, -1), "bl": (-1, 1), "br": (-1, -1)}
CALIBRATION = Path(__file__).with_name("calibration.json")


@dataclass(frozen=True)
class Body:
    """The model's free parameters, fitted to the real robot's logs by
    recipes/quadratot/fit_model.py (gaitctl/systems/quadratot/calibration.json)."""

    tilt: float = 0.6  # the inner joint's axis leans from horizontal toward vertical: it lifts and swings the leg
    kp: float = 12.0  # position-servo stiffness, N m / rad (the AX-12's compliance slope under load)
    inner_sign: float = 1.0  # which way a rising inner position turns the joint (the servos' mounting)
    outer_sign: float = 1.0
    shank_m: float = 0.11  # knee to foot
    friction: float = 0.9  # mean floor friction the feet meet (a recipe's robot.friction overrides it)
    torque_scale: float = 1.0  # the servos' stall torque and no-load speed over the datasheet's (supply voltage / 12 V)
    plate_kg: float = 0.55  # each body plate with what it carries (battery, computer); the legs are fixed
    moving_speed_rpm: float = ORIGINAL_MOVING_SPEED * RPM_PER_SPEED_UNIT  # the servos' own goal speed

    @property
    def signs(self) -> np.ndarray:
        return np.array([self.inner_sign] * 4 + [self.outer_sign] * 4 + [1.0])

    @property
    def stall_torque(self) -> float:
        return STALL_TORQUE * self.torque_scale

    @property
    def back_emf(self) -> float:
        """N m s / rad: the joint damping that makes the saturated servo's torque fall on the
        datasheet's line from stall to zero at the no-load speed (both scale with the voltage)."""
        return self.stall_torque / (NO_LOAD_RPM * self.torque_scale * 2 * math.pi / 60)


def calibrated_body() -> Body:
    """The fitted body, or the unfitted defaults before a fit has been written."""
    if not CALIBRATION.exists():
        return Body()
    fitted = json.loads(CALIBRATION.read_text())["body"]
    return Body(**{f.name: float(fitted[f.name]) for f in fields(Body) if f.name in fitted})


def _leg(body: Body, name: str, sx: int, sy: int) -> str:
    direction = np.array([sx, sy]) / math.sqrt(2)
    across = np.array([-direction[1], direction[0], 0.0])
    tilted = (1 - body.tilt) * across + body.tilt * np.array([0.0, 0.0, 1.0])
    tilted /= np.linalg.norm(tilted)
    inner_axis = f"{tilted[0]:.4f} {tilted[1]:.4f} {tilted[2]:.4f}"
    axis = f"{across[0]:.4f} {across[1]:.4f} 0"
    thigh = direction * 0.10
    return f"""
      <body name="thigh_{name}" pos="{0.09 * sx} {0.11 * sy} 0">
        <joint name="inner_{name}" type="hinge" axis="{inner_axis}" range="-3 3" damping="{body.back_emf:.4f}" armature="0.005"/>
        <geom type="capsule" fromto="0 0 0 {thigh[0]:.4f} {thigh[1]:.4f} -0.03" size="0.015" mass="0.08"/>
        <body name="shank_{name}" pos="{thigh[0]:.4f} {thigh[1]:.4f} -0.03">
          <joint name="outer_{name}" type="hinge" axis="{axis}" range="-3 3" damping="{body.back_emf:.4f}" armature="0.005"/>
          <geom name="foot_{name}" type="capsule" fromto="0 0 0 {0.03 * direction[0]:.4f} {0.03 * direction[1]:.4f} {-body.shank_m:.4f}"
                size="0.014" mass="0.06" friction="1 0.005 0.0001"/>
        </body>
      </body>"""


@cache
def model_xml(body: Body = Body()) -> str:
    front = "".join(_leg(body, n, sx, sy) for n, (sx, sy) in _CORNERS.items() if sx > 0)
    back = "".join(_leg(body, n, sx, sy) for n, (sx, sy) in _CORNERS.items() if sx < 0)
    torque = f"{body.stall_torque:.4f}"
    actuators = "".join(f'<position name="{kind}_{leg}" joint="{kind}_{leg}" kp="{body.kp:.4f}" forcerange="-{torque} {torque}"/>'
                        for kind in ("inner", "outer") for leg in _CORNERS)
    return f"""<mujoco model="quadratot">
  <compiler angle="radian"/>
  <option timestep="{TIMESTEP}" integrator="implicitfast"/>
  <default><geom condim="3" solref="0.004 1"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="20 20 0.1" friction="0.9 0.005 0.0001" priority="1"/>
    <body name="front" pos="0 0 {0.05 + body.shank_m:.4f}">
      <freejoint/>
      <geom type="box" size="0.06 0.12 0.025" pos="0.05 0 0" mass="{body.plate_kg:.4f}"/>
      <site name="led" pos="0 0 0.03"/>
      {front}
      <body name="back" pos="0 0 0">
        <joint name="centre" type="hinge" axis="0 0 1" range="-1 1" damping="{body.back_emf:.4f}" armature="0.005"/>
        <geom type="box" size="0.06 0.12 0.025" pos="-0.05 0 0" mass="{body.plate_kg:.4f}"/>
        {back}
      </body>
    </body>
  </worldbody>
  <actuator>{actuators}<position name="centre" joint="centre" kp="{body.kp:.4f}" forcerange="-{torque} {torque}"/></actuator>
</mujoco>"""


@cache
def _model(body: Body):
    import mujoco

    return mujoco.MjModel.from_xml_string(model_xml(body))


@dataclass(frozen=True)
class Walk:
    start_xy: np.ndarray
    end_xy: np.ndarray
    fell: bool
    track: np.ndarray  # t (s), LED x, y (m) at 10 Hz
    reads: np.ndarray  # t (s), servo index, present position (units): what the rig's bus reads would see


def walk(positions: np.ndarray, profile: ServoProfile, friction: float, servo_noise: float,
         rng: np.random.Generator, body: Body | None = None) -> Walk:
    """Simulate commanded positions (one row per control tick, 9 servos, already made safe);
    present positions are read as the rig reads them, one servo in turn at `limits.read_hz`."""
    import mujoco

    body = body or calibrated_body()
    model = _model(body)
    data = mujoco.MjData(model)
    model.geom("floor").friction[0] = friction
    order = [model.actuator(s.name).id for s in profile.servos]
    home = np.array([s.home for s in profile.servos], dtype=float)
    signs = body.signs
    # the servo's own controller: its goal moves toward the command at the moving speed
    max_step = body.moving_speed_rpm * 2 * math.pi / 60 / profile.limits.control_hz
    goal = np.zeros(len(order))
    steps_per_tick = max(1, int(round(1.0 / (profile.limits.control_hz * TIMESTEP))))
    mujoco.mj_forward(model, data)
    for _ in range(250):  # settle on the floor at rest
        mujoco.mj_step(model, data)
    led = model.site("led").id
    joints = [model.jnt_qposadr[model.joint(s.name).id] for s in profile.servos]
    start = data.site_xpos[led][:2].copy()
    period, read_hz = 1.0 / profile.limits.control_hz, profile.limits.read_hz
    track, reads = [(0.0, *start)], []
    for tick, row in enumerate(positions):
        noisy = row + rng.normal(0.0, servo_noise, len(row)) if servo_noise else row
        goal += np.clip((noisy - home) * UNITS_TO_RAD * signs - goal, -max_step, max_step)
        data.ctrl[order] = goal
        for _ in range(steps_per_tick):
            mujoco.mj_step(model, data)
        if tick % max(1, int(profile.limits.control_hz / 10)) == 0:
            track.append(((tick + 1) * period, *data.site_xpos[led][:2]))
        if read_hz > 0 and len(reads) < (tick + 1) * period * read_hz:
            servo = len(reads) % len(joints)
            reads.append(((tick + 1) * period, servo, round(data.qpos[joints[servo]] * signs[servo] / UNITS_TO_RAD + home[servo])))
    up = data.xmat[model.body("front").id].reshape(3, 3)[2, 2]
    return Walk(start, data.site_xpos[led][:2].copy(), bool(up < 0.3), np.array(track),
                np.array(reads, dtype=float).reshape(-1, 3))
