"""The 3-D Toddler as a MuJoCo model, its MJCF built from `Body3D`.

Two legs joined at the hip by a passive pitch hinge (light damping), so each leg swings in the
sagittal plane; each leg ends in an ankle-roll hinge carrying a foot with a finite curved sole.
The left leg is the root (a free joint). World axes: x forward (down the ramp), y to the left,
z up; the floor is the plane z = 0 and a ramp or a lateral slope tilts gravity.

Each sole is a section of a doubly curved surface: radius `foot_radius` across the foot (the
frontal plane), its centre of curvature above the sole's inner edge, so standing upright the
two feet touch at their inner edges `foot_spacing - foot_width` apart and rolling onto a foot
moves the contact outward across it; radius `sagittal_radius` along it. A section of a sphere
is no MuJoCo primitive (a sphere or ellipsoid would reach past the sole's edges, and the two
feet's spheres would overlap), so the sole is the convex hull of that surface sampled on a grid,
built here from the parameters (MuJoCo takes the hull of the vertices it is given).

Contacts: elliptic friction cones with impratio 10 (MuJoCo's soft friction otherwise lets a loaded
sole creep at a few mm/s, the speed slips are counted from) and a 5 ms contact time constant (`contact_time`).

The ankle servos are position actuators with the AX-12A's stall torque as their force range and
its torque-speed line as joint damping; their target moves at most at the no-load speed
(an integrated-velocity actuator, the walker sets its rate each control period).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields, replace
from functools import cache
from pathlib import Path

import numpy as np

from gaitctl.core.errors import GaitctlError

from .model import G_EARTH, Terrain

CALIBRATION = Path(__file__).with_name("calibration3d.json")
TIMESTEP = 0.001  # s: at 2 ms the sagittal step moves by centimetres (tests/test_biped3d.py: 1 ms against 0.5 ms)
_GRID = (13, 9)  # sole vertices across x along: 5 mm apart across the foot, 15 mm along
SOLES = ("sole_left", "sole_right")


@dataclass(frozen=True)
class Body3D:
    # -- the paper --
    mass: float = 2.9  # kg, the whole robot
    height: float = 0.44  # m, standing
    # -- datasheets (Dynamixel AX-12A e-Manual, at 12 V) --
    servo_torque: float = 1.5  # N m, stall torque
    servo_speed: float = 59.0 * 2.0 * math.pi / 60.0  # rad/s, no-load speed (59 rpm)
    servo_stiffness: float = 36.7  # N m/rad: full torque over a compliance slope of 8 units (2.34 deg); the
    # default 32 (9.1 N m/rad) lets the stance ankle sag ~0.1 rad under the body
    servo_mass: float = 0.0546  # kg, one AX-12A
    # -- the floor --
    mu: float = 0.8  # sliding friction of a rubber sole on a hard floor (assumed, a common handbook value)
    torsion: float = 0.01  # m: the sole resists turning about the normal with up to torsion x N (a ~1.5 cm
    # contact patch, assumed); without it a point contact lets the rocking robot spin in yaw at up to 1.8 rad/s
    contact_time: float = 0.005  # s, the contact's time constant (MuJoCo's solref, critically damped)
    # -- assumed geometry (the paper gives none; docs/biped.md) --
    foot_spacing: float = 0.086  # m, between the two ankle-roll axes
    foot_width: float = 0.06  # m, each sole across, centred on its ankle: the inner edges 2.6 cm apart (the
    # frontal model's calibrated contact spacing); the feet overlap unless it is below foot_spacing
    foot_length: float = 0.12  # m, each sole along
    ankle_height: float = 0.04  # m, ankle-roll axis above the sole's lowest point (as the frontal model)
    hip_height: float = 0.36  # m, the hip pitch axis above the floor standing
    sole_mass: float = 0.05  # kg, each sole plate
    gyration: tuple[float, float, float] = (0.117, 0.119, 0.034)  # m, each leg about its centre of mass in
    # roll, pitch and yaw: a uniform 0.40 x 0.10 x 0.06 m frame, before gyration_scale
    # -- calibrated (recipes/biped/calibrate_3d.py -> calibration3d.json) --
    foot_radius: float = 0.30  # m, the sole across the foot (frontal plane)
    sagittal_radius: float = 0.30  # m, the sole along the foot
    com_height: float = 0.22  # m, each leg's centre of mass above the floor standing
    hip_damping: float = 0.01  # N m s/rad, the passive hip
    gyration_scale: float = 1.0  # the legs' roll and pitch gyration over the uniform frame's (mass spread)
    rolling_damping: float = 0.0  # N m s/rad, the floor's resistance to the stance foot's roll

    @property
    def foot_mass(self) -> float:
        """The ankle's two servos (roll and pitch) and the sole."""
        return 2 * self.servo_mass + self.sole_mass

    @property
    def leg_mass(self) -> float:
        return 0.5 * self.mass - self.foot_mass

    @property
    def gap(self) -> float:
        """Half the distance between the soles' inner edges."""
        return 0.5 * (self.foot_spacing - self.foot_width)

    @property
    def edge_roll(self) -> float:
        """The stance foot's roll at which its contact reaches the sole's outer edge."""
        return math.asin(min(1.0, self.foot_width / self.foot_radius))

    def with_changes(self, **changes) -> Body3D:
        return replace(self, **changes)


def calibrated(**changes) -> Body3D:
    """The body with the calibration's fitted values, then `changes`. A missing calibration is an
    error, never the unfitted body in its place: a run on it would measure another robot."""
    try:
        fitted = json.loads(CALIBRATION.read_text())["body"]
    except (OSError, ValueError, KeyError) as exc:
        raise GaitctlError(f"the 3-D biped's calibration {CALIBRATION} cannot be read ({exc}): reinstall gaitctl, "
                           "or write it again with recipes/biped/calibrate_3d.py") from None
    known = {f.name for f in fields(Body3D)}
    return Body3D(**{k: float(v) for k, v in fitted.items() if k in known}, **changes)


def sole_vertices(body: Body3D, side: int) -> np.ndarray:
    """The sole's bottom surface in the foot's frame (origin on the ankle axis), `side` +1 left."""
    across, along = _GRID
    inner = body.gap - 0.5 * body.foot_spacing  # the inner edge's y from the ankle, left foot
    y = np.linspace(inner, inner + body.foot_width, across)
    x = np.linspace(-0.5 * body.foot_length, 0.5 * body.foot_length, along)
    xx, yy = np.meshgrid(x, y)
    r, s = body.foot_radius, body.sagittal_radius
    z = (r - np.sqrt(r * r - (yy - inner) ** 2)) + (s - np.sqrt(s * s - xx ** 2)) - body.ankle_height
    points = np.column_stack([xx.ravel(), side * yy.ravel(), z.ravel()])
    return points


def _floats(values) -> str:
    return " ".join(f"{v:.6f}" for v in np.ravel(values))


def model_xml(body: Body3D, terrain: Terrain = Terrain(), lanes: bool = False, timestep: float = TIMESTEP) -> str:
    """The MJCF. `lanes`: the floor is two lanes (y > 0 and y < 0) whose heights the walker
    sets, one foothold at a time, instead of one plane."""
    half = 0.5 * body.foot_spacing
    a = body.ankle_height
    gx = G_EARTH * math.sin(terrain.ramp)
    gy = -G_EARTH * math.cos(terrain.ramp) * math.sin(terrain.lateral_slope)
    gz = -G_EARTH * math.cos(terrain.ramp) * math.cos(terrain.lateral_slope)
    kx, ky, kz = body.gyration_scale * body.gyration[0], body.gyration_scale * body.gyration[1], body.gyration[2]
    leg_inertia = _floats(body.leg_mass * np.square([kx, ky, kz]))
    # a sole plate's inertia about the ankle: a slab of the sole's size
    w, ln = body.foot_width, body.foot_length
    foot_inertia = _floats(body.foot_mass * np.array([w * w + a * a, ln * ln + a * a, w * w + ln * ln]) / 12)
    damping = body.servo_torque / body.servo_speed  # the torque-speed line: stall at 0, none at no-load speed

    def leg(side: int) -> str:
        name = "left" if side > 0 else "right"
        y = side * half
        top = body.height - 0.02
        top_vertices = sole_vertices(body, side).copy()
        top_vertices[:, 2] = -0.5 * a  # the sole plate's flat top, halfway up to the ankle
        vertices = np.vstack([sole_vertices(body, side), top_vertices])
        foot_y = y + side * (body.gap + 0.5 * body.foot_width - half)  # the sole's middle
        low, high = 2.2 * a - body.hip_height, top - body.hip_height  # the leg's frame, clear of the sole
        return f"""
      <inertial pos="0 {y:.6f} {body.com_height - body.hip_height:.6f}" mass="{body.leg_mass:.6f}"
                diaginertia="{leg_inertia}"/>
      <geom name="leg_{name}" type="capsule" fromto="0 {y:.6f} {low:.6f} 0 {y:.6f} {high:.6f}" size="0.015"
            contype="4" conaffinity="1"/>
      <geom name="hip_{name}" type="capsule" fromto="0 0 0 0 {y:.6f} 0" size="0.012" contype="4" conaffinity="1"/>
      <body name="foot_{name}" pos="0 {y:.6f} {a - body.hip_height:.6f}">
        <joint name="ankle_{name}" type="hinge" axis="{side} 0 0" damping="{damping:.6f}" armature="0.001"/>
        <inertial pos="0 {foot_y - y:.6f} {-0.5 * a:.6f}" mass="{body.foot_mass:.6f}"
                  diaginertia="{foot_inertia}"/>
        <geom name="sole_{name}" type="mesh" mesh="sole_{name}" contype="2" conaffinity="3"/>
      </body>""", f'<mesh name="sole_{name}" vertex="{_floats(vertices)}"/>'

    left, left_mesh = leg(1)
    right, right_mesh = leg(-1)
    if lanes:
        floor = "".join(f'<geom name="lane_{n}" type="box" pos="0 {y} -0.05" size="50 0.5 0.05" contype="1" '
                        f'conaffinity="0"/>' for n, y in (("left", 0.5), ("right", -0.5)))
    else:
        floor = '<geom name="floor" type="plane" size="0 0 1" contype="1" conaffinity="0"/>'
    torque = f"{body.servo_torque:.6f}"
    actuators = "".join(
        f'<intvelocity name="ankle_{n}" joint="ankle_{n}" kp="{body.servo_stiffness:.6f}" actrange="-0.6 0.6" '
        f'forcerange="-{torque} {torque}" ctrlrange="-{body.servo_speed:.6f} {body.servo_speed:.6f}"/>'
        for n in ("left", "right"))
    return f"""<mujoco model="toddler3d">
  <compiler angle="radian"/>
  <option timestep="{timestep}" integrator="implicitfast" cone="elliptic" impratio="10"
          gravity="{gx:.6f} {gy:.6f} {gz:.6f}"/>
  <default><geom condim="4" friction="{body.mu:.6f} {body.torsion:.6f} 0.0001"
                 solref="{body.contact_time:.6f} 1"/></default>
  <asset>{left_mesh}{right_mesh}</asset>
  <worldbody>
    {floor}
    <body name="leg_left" pos="0 0 {body.hip_height:.6f}">
      <freejoint name="root"/>{left}
      <body name="leg_right">
        <joint name="hip" type="hinge" axis="0 1 0" damping="{body.hip_damping:.6f}"/>{right}
      </body>
    </body>
  </worldbody>
  <actuator>{actuators}</actuator>
</mujoco>"""


@cache
def compiled(body: Body3D, terrain: Terrain, lanes: bool, timestep: float = TIMESTEP):
    import mujoco

    return mujoco.MjModel.from_xml_string(model_xml(body, terrain, lanes, timestep))

