"""A reduced-order simulator of a two-module, six-chamber pneumatic soft arm (I-Support-like):
the linear plant (`plant: linear`), and the kinematics the nonlinear plant (plant.py) shares.

Written by hand: no rigid-body engine models a pressurised elastomer, and a Cosserat-rod or
finite-element model would cost seconds per gait cycle. Per chamber pressure command u (kPa),
sampled at `rate_hz`, for each module i with chambers at angles theta_j:

  valves      u_d(t)   = clip(u(t - tau_d), 0, 90)                     (transport delay of the lines)
              dp/dt    = (u_d - p) / tau_p                             (pneumatic lag, exact ZOH step)
  bending     b*       = g_b sum_j p_j (cos theta_j, sin theta_j)      (differential pressure bends)
              e*       = g_e mean_j p_j                                (mean pressure elongates)
  hysteresis  b_h      = play(b*, r)                                   (vector play operator: b_h moves
                         only when b* leaves the disc of radius r around it, so loops are not retraced)
  dynamics    b, e     = b_h, e* through w0^2 / (s^2 + 2 zeta w0 s + w0^2)  (first bending mode; the
                         distal drive also gets -c (b_1 - b_1h): the proximal's swing whips the distal)
  sag         L_i(t)   = L_i (1 + e) (1 - s (1 - exp(-t / tau_s)))    (slow creep over a session)
  kinematics  piecewise constant curvature: bending angle |b| L_i in direction atan2(b), chained
  sensor      the XY of both module tips (N = 4), plus Gaussian noise (the tracker's)

b is the bending angle per unit length (rad/mm), so the tip of a module bent by angle a in
direction d is r (1 - cos a) (cos d, sin d) and r sin a along its axis, r = L / a. Every
linear stage is a discrete filter over the whole command array (scipy.signal), so one 1.4 s
cycle costs well under a millisecond; only the play operator steps in Python.
Parameters and their sources: docs/soft_arm.md; `gaitctl.systems.soft_arm.calibrate` fits them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import signal

P_MAX_KPA = 90.0
CHAMBERS = 3


@dataclass(frozen=True)
class Arm:
    """One arm. Lengths in mm, times in s, pressures in kPa."""

    lengths_mm: tuple[float, float] = (180.0, 160.0)
    chamber_offsets_deg: tuple[float, float] = (90.0, 150.0)  # the distal module is turned by 60 deg
    bend_rad_per_kpa: tuple[float, float] = (0.0075, 0.0085)  # bending angle per kPa of differential pressure
    elongation_per_kpa: float = 0.0016
    transport_delay_s: float = 0.03
    lag_s: float = 0.005
    natural_rad_s: float = 4.66
    damping: float = 0.25
    whip: float = 0.35
    play_kpa: float = 4.0  # hysteresis half-width, as an equivalent differential pressure
    sag: float = 0.025
    sag_s: float = 90.0
    noise_mm: float = 0.3


def chamber_directions(arm: Arm) -> np.ndarray:
    """(module, chamber, xy) unit vectors of the chambers' bending directions."""
    angles = np.radians(np.array(arm.chamber_offsets_deg)[:, None] + 120.0 * np.arange(CHAMBERS))
    return np.stack([np.cos(angles), np.sin(angles)], axis=-1)


def _lagged_pressures(arm: Arm, commands: np.ndarray, dt: float) -> np.ndarray:
    delay = int(round(arm.transport_delay_s / dt))
    delayed = np.concatenate([np.zeros((delay, commands.shape[1])), commands[:len(commands) - delay]])
    delayed = np.clip(delayed, 0.0, P_MAX_KPA)
    a = np.exp(-dt / arm.lag_s)
    return signal.lfilter([0.0, 1.0 - a], [1.0, -a], delayed, axis=0)


def play_from(drive: np.ndarray, radius: float, centre=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Vector play (backlash) operator over time (axis 0) on 2-D points, started from `centre`;
    returns the output and the centre it ends at. Sequential by nature, so a Python loop."""
    out = np.empty_like(drive)
    hx, hy = float(centre[0]), float(centre[1])
    for n, (x, y) in enumerate(drive.tolist()):
        dx, dy = x - hx, y - hy
        d = (dx * dx + dy * dy) ** 0.5
        if d > radius:
            k = (d - radius) / d
            hx, hy = hx + k * dx, hy + k * dy
        out[n, 0], out[n, 1] = hx, hy
    return out, np.array([hx, hy])


@lru_cache(maxsize=64)
def _mode_filter(w0: float, z: float, dt: float):
    b, a, _ = signal.cont2discrete(([w0 * w0], [1.0, 2 * z * w0, w0 * w0]), dt, method="zoh")
    return np.ravel(b), np.ravel(a)


def bending(arm: Arm, commands: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample bending vectors (T, 2 modules, 2) in rad/mm and elongations (T, 2)."""
    pressures = _lagged_pressures(arm, commands, dt).reshape(len(commands), 2, CHAMBERS)
    gains = np.array(arm.bend_rad_per_kpa)[None, :, None]
    drive = gains * np.einsum("tmc,mcx->tmx", pressures, chamber_directions(arm)) / np.array(arm.lengths_mm)[None, :, None]
    radius = arm.play_kpa * gains[0, :, 0] / np.array(arm.lengths_mm)
    held = np.stack([play_from(drive[:, m], radius[m])[0] for m in range(2)], axis=1)
    b, a = _mode_filter(arm.natural_rad_s, arm.damping, dt)
    proximal = signal.lfilter(b, a, held[:, 0], axis=0)
    distal = signal.lfilter(b, a, held[:, 1] - arm.whip * (proximal - held[:, 0]), axis=0)
    elongation = signal.lfilter(b, a, arm.elongation_per_kpa * pressures.mean(axis=2), axis=0)
    return np.stack([proximal, distal], axis=1), elongation


def _module_tip(angle: np.ndarray, direction: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Tip of a constant-curvature module in its base frame (T, 3); the axis is +z."""
    small = angle < 1e-9
    r_sin = np.where(small, length, length * np.sin(angle) / np.where(small, 1.0, angle))
    r_versin = np.where(small, length * angle / 2, length * (1 - np.cos(angle)) / np.where(small, 1.0, angle))
    return np.stack([r_versin * direction[:, 0], r_versin * direction[:, 1], r_sin], axis=1)


def _bend_rotation(angle: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Rotation (T, 3, 3) of a module's end frame: about the axis perpendicular to the bending."""
    axis = np.stack([-direction[:, 1], direction[:, 0], np.zeros(len(angle))], axis=1)
    kx = np.zeros((len(angle), 3, 3))
    kx[:, 0, 2], kx[:, 2, 0] = axis[:, 1], -axis[:, 1]
    kx[:, 1, 2], kx[:, 2, 1] = -axis[:, 0], axis[:, 0]
    s, c = np.sin(angle)[:, None, None], np.cos(angle)[:, None, None]
    return np.eye(3) + s * kx + (1 - c) * kx @ kx


def tips(arm: Arm, commands: np.ndarray, dt: float) -> np.ndarray:
    """Noise-free XY (mm) of the proximal and distal tips, (T, 4), for commands (T, 6) in kPa."""
    bend, elongation = bending(arm, commands, dt)
    t = np.arange(len(commands)) * dt
    creep = 1 - arm.sag * (1 - np.exp(-t / arm.sag_s))
    return pose(arm.lengths_mm, bend, elongation, creep)


def pose(lengths_mm, bend: np.ndarray, elongation: np.ndarray, creep) -> np.ndarray:
    """The chained piecewise-constant-curvature tips XY (T, 4) of bending vectors (T, 2, 2) in
    rad/mm, elongations (T, 2) and a length factor `creep` (scalar or (T,))."""
    creep = np.broadcast_to(np.asarray(creep, float), (len(bend),))
    positions, rotation, base = [], np.eye(3), np.zeros((len(bend), 3))
    for m in range(2):
        length = lengths_mm[m] * (1 + elongation[:, m]) * creep
        angle = np.hypot(bend[:, m, 0], bend[:, m, 1]) * length
        norm = np.maximum(np.hypot(bend[:, m, 0], bend[:, m, 1]), 1e-15)[:, None]
        direction = np.where(norm > 1e-14, bend[:, m] / norm, np.array([1.0, 0.0]))
        local = _module_tip(angle, direction, length)
        base = base + np.einsum("tij,tj->ti", rotation, local) if m else local
        positions.append(base[:, :2])
        rotation = _bend_rotation(angle, direction)
    return np.concatenate(positions, axis=1)


def sense(arm: Arm, truth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """What the motion capture reports: the tips with its noise."""
    return truth + rng.normal(0.0, arm.noise_mm, truth.shape)


def hold(arm, pressures: np.ndarray, seconds: float = 20.0, dt: float = 0.01) -> np.ndarray:
    """Tip XY after holding constant chamber pressures (6,) until the arm settles, from rest;
    another plant (systems/soft_arm/plant.py) answers with its own `hold`."""
    if not isinstance(arm, Arm):
        return arm.hold(pressures, seconds, dt)
    commands = np.tile(np.asarray(pressures, float), (int(seconds / dt), 1))
    return tips(Arm(**{**arm.__dict__, "sag": 0.0}), commands, dt)[-1]
