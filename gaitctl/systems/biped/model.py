"""Frontal-plane dynamics of a Toddler-like walker rocking on circular-arc feet.

Everything is written in the *stance frame*: the stance foot is the left one, the origin is
its contact point, x points from the stance foot towards the swing foot's side and y up; the
right stance is the mirror image. phi is the stance foot's roll, alpha the stance ankle's
angle (positive tilts the body towards the stance side), theta = phi + alpha the body's roll
(positive leaning onto the stance foot). The foot is massless; the body (mass m, inertia m k^2
about its centre of mass G) is carried by the position-controlled stance ankle, so alpha(t)
is prescribed by the servo and phi is the one degree of freedom:

    G        = A(phi) + Rot(theta) (d, h - a)        A = (L sin phi, R - L cos phi), L = R - a
    J        = dG/dphi = perp(G)                     (the foot rolls without slipping)
    (m |G|^2 + I) phi'' = m g.J - m J.(dJ/dt phi' + perp(Q) alpha'' - Q theta' alpha')
                          - I alpha'' - c phi' + tau_D,      Q = Rot(theta) (d, h - a)

At the swing foot's touch-down, angular momentum about the new contact point is conserved and
the old stance foot leaves the ground (`impact`). Parameters and their sources: docs/biped.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

G_EARTH = 9.81


@dataclass(frozen=True)
class Body:
    mass: float = 2.9  # kg, the paper
    height: float = 0.44  # m, standing height (the paper)
    com_height: float = 0.22  # m, centre of mass above the ground when standing
    gyration: float = 0.134  # m, radius of gyration about G in roll (a 0.44 x 0.2 m slab)
    foot_radius: float = 0.30  # m, frontal-plane radius of the foot arcs (assumed: ~0.7 of the height)
    half_spacing: float = 0.01276  # m, half the distance between the two contact points at theta = 0 (calibrated)
    ankle_height: float = 0.04  # m, ankle-roll axis above the sole
    rolling_damping: float = 0.01719  # N m s/rad, rolling resistance on a hard floor (calibrated)
    sagittal_coupling: float = 0.0900  # share of the sagittal potential drop per step that reaches the roll mode (calibrated)
    step_length: float = 0.065  # m, the paper: 6.5 cm steps down a 0.03 rad ramp

    @property
    def inertia(self) -> float:
        return self.mass * self.gyration ** 2


@dataclass(frozen=True)
class Terrain:
    """The ground under the walker: a lateral tilt, a sagittal ramp (the passive walker's
    energy source), extra rolling resistance (carpet) and random foothold heights."""

    lateral_slope: float = 0.0  # rad, ground tilted about the walking direction
    ramp: float = 0.0  # rad, downhill slope in the walking direction
    rolling_damping: float = 0.0  # N m s/rad added to the body's
    bumps_mm: float = 0.0  # standard deviation of each foothold's height

    def with_changes(self, **changes) -> Terrain:
        return replace(self, **changes)


FLAT = Terrain()


class Plant:
    """The equations of one body on one terrain, in the stance frame (`side` +1 for the left
    stance, -1 for the right: the mirror flips the lateral slope)."""

    def __init__(self, body: Body, terrain: Terrain):
        self.body, self.terrain = body, terrain
        self.m, self.I = body.mass, body.inertia
        self.R, self.d = body.foot_radius, body.half_spacing
        self.L = body.foot_radius - body.ankle_height
        self.H = body.com_height - body.ankle_height
        self.c = body.rolling_damping + terrain.rolling_damping
        self.gx_left = -G_EARTH * math.sin(terrain.lateral_slope)
        self.gy = -G_EARTH * math.cos(terrain.lateral_slope)

    def com(self, phi: float, theta: float) -> tuple[float, float, float, float]:
        """G and Q = G - A (the ankle-to-COM vector) in the stance frame."""
        qx = self.d * math.cos(theta) - self.H * math.sin(theta)
        qy = self.d * math.sin(theta) + self.H * math.cos(theta)
        return self.L * math.sin(phi) + qx, self.R - self.L * math.cos(phi) + qy, qx, qy

    def acceleration(self, side: int):
        """phi'' as a function of (phi, phi', alpha, alpha', alpha'', torque) on this side's
        stance: the equation of motion above with every constant bound locally."""
        m, inertia, R, L, d, H, c = self.m, self.I, self.R, self.L, self.d, self.H, self.c
        gx0, gy0 = side * self.gx_left, self.gy
        sin, cos = math.sin, math.cos

        def f(p, v, a, da, dda, torque):
            t = p + a
            ct, st = cos(t), sin(t)
            qx, qy = d * ct - H * st, d * st + H * ct
            gx, gy = L * sin(p) + qx, R - L * cos(p) + qy
            vx, vy = -gy * v - qy * da, gx * v + qx * da
            dt = v + da
            ax = -vy * v - qy * dda - qx * dt * da
            ay = (vx + R * v) * v + qx * dda - qy * dt * da
            force = m * (-gx0 * gy + gy0 * gx) - m * (-gy * ax + gx * ay)
            return (force - inertia * dda - c * v + torque) / (m * (gx * gx + gy * gy) + inertia)

        return f

    def stepper(self, side: int):
        """A fused classical RK4 step of (phi, phi') with the stance ankle's angle, rate and
        acceleration given at the step's start (a0, r0, c0), middle (a1, ...) and end (a2, ...):
        the integrator's inner loop (~150 calls a step), taking plain floats, not tuples."""
        f = self.acceleration(side)

        def step(p, v, h, a0, r0, c0, a1, r1, c1, a2, r2, c2, torque):
            k1 = f(p, v, a0, r0, c0, torque)
            v2 = v + 0.5 * h * k1
            k2 = f(p + 0.5 * h * v, v2, a1, r1, c1, torque)
            v3 = v + 0.5 * h * k2
            k3 = f(p + 0.5 * h * v2, v3, a1, r1, c1, torque)
            v4 = v + h * k3
            k4 = f(p + h * v3, v4, a2, r2, c2, torque)
            return p + h / 6.0 * (v + 2 * v2 + 2 * v3 + v4), v + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)

        return step

    def lift(self, phi: float, alpha: float, alpha_swing: float) -> float:
        """The swing foot's lowest point above the stance ground (`swing_lift`'s height, with
        each sine and cosine taken once: it runs at every sub-step)."""
        theta = phi + alpha
        ct, st = math.cos(theta), math.sin(theta)
        d, H = self.d, self.H
        qy = d * st + H * ct
        gy = self.R - self.L * math.cos(phi) + qy
        ay = gy + d * st - H * ct
        return ay + self.L * math.cos(theta + alpha_swing) - self.R

    def lift_rate(self, phi: float, dphi: float, alpha: float, dalpha: float, alpha_swing: float,
                  dalpha_swing: float) -> float:
        """d/dt of `lift`: the swing foot's vertical speed; just after a touch-down, whether the
        old stance foot leaves the ground (> 0) or is driven into it."""
        theta, dtheta = phi + alpha, dphi + dalpha
        return (2.0 * self.d * math.cos(theta) * dtheta - self.L * math.sin(theta + alpha_swing) * (dtheta + dalpha_swing)
                + self.L * math.sin(phi) * dphi)

    def swing_lift(self, phi: float, alpha: float, alpha_swing: float) -> tuple[float, float]:
        """Height of the swing foot's lowest point above the stance ground, and its x."""
        theta = phi + alpha
        gx, gy, _, _ = self.com(phi, theta)
        ax = gx + self.d * math.cos(theta) + self.H * math.sin(theta)
        ay = gy + self.d * math.sin(theta) - self.H * math.cos(theta)
        foot = theta + alpha_swing
        return ay + self.L * math.cos(foot) - self.R, ax - self.L * math.sin(foot)

    def impact(self, phi: float, dphi: float, alpha: float, dalpha: float, alpha_swing: float,
               dalpha_swing: float, foothold: float) -> tuple[float, float]:
        """The new stance foot's (phi, phi') just after touch-down, in the new stance frame."""
        theta, dtheta = phi + alpha, dphi + dalpha
        gx, gy, qx, qy = self.com(phi, theta)
        _, contact_x = self.swing_lift(phi, alpha, alpha_swing)
        rx, ry = gx - contact_x, gy - foothold
        vx = -gy * dphi - qy * dalpha
        vy = gx * dphi + qx * dalpha
        momentum = self.m * (rx * vy - ry * vx) + self.I * dtheta
        # G - A_swing, the COM seen from the new stance ankle
        q2x = -self.d * math.cos(theta) - self.H * math.sin(theta)
        q2y = -self.d * math.sin(theta) + self.H * math.cos(theta)
        new_dphi = (momentum + (self.m * (rx * q2x + ry * q2y) + self.I) * dalpha_swing) / (
            self.m * (rx * rx + ry * ry) + self.I)
        return -(theta + alpha_swing), -new_dphi

    def roll_inertia(self) -> float:
        """Moment of inertia about the contact point when standing (theta = 0)."""
        return self.m * (self.d ** 2 + self.body.com_height ** 2) + self.I
