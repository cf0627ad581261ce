"""The soft arm's nonlinear plant: a session that runs on from where its last execution left it.

Per module i (chambers j at angles theta_ij, unit vectors d_ij), sampled at dt; all effects
but the kinematics can be switched off one by one (`Effects`):

  lines        s(t)   = clip(u(t - tau_d) + o, 0, 90)        (dead time; o: the regulators' drift)
  pneumatics   p(t)   = valves and tubing (pneumatics.py): filling at the valve's rated flow,
                        venting through the orifice to atmosphere    [off: p = s]
  coupling     q_ij   = p_ij / (1 + c sum_{j' != j} p_ij' / 90)  (the neighbours' pressure weakens
                        each chamber's own push)                     [off: q = p]
  drive        m_i    = g_i f sum_j q_ij d_ij                    (rad; f >= 1 the fatigue softening)
  stiffness    k_i    = 1 + kappa mean_j p_ij;  a_i = a_max tanh(|m_i| / (k_i a_max)) m_i / |m_i|
                                                                 [off: k = 1, a = m]
  gravity      a_i   -= (w / k_i) sinv(a_1 + .. + a_i + t_g)     (the hanging arm's weight pulls each
                        module towards the plumb line, t_g the mount's tilt; sinv(v) = sin|v| v/|v|;
                        one fixed-point step from the ungravitated bend)           [off: none]
  play         h_i    = play(a_i / L_i, r_i)                     (rate-independent hysteresis)
  viscoelastic h_i    = (1 - alpha) h_i + alpha h_i through 1 / (tau_v s + 1)   [off: alpha = 0]
  forcing      h_i   += N(0, sigma^2 0.01 / dt) / L_i per sample (process noise; the variance scales
                        with the rate, so the tips' motion does not)  [off: none]
  modes        b_i    = (1 - beta) H(w1, z1) h_i + beta H(w2, z2) h_i, H(w, z) = w^2 / (s^2 + 2 z w s + w^2);
                        the distal drive also gets -c_w (b_1 - h_1) (whip)   [off: beta = 0]
  elongation   e_i    = g_e mean_j p_ij through H(w1, z1)
  drift        L_i(t) = L_i (1 + e_i) (1 - s (1 - exp(-t / tau_s))), t the session's time;
                        f = 1 + f_max W / (W + W_0), W the pressure-time the chambers have held
                        (f_max the limit, half of it at W = W_0); o walks at random
                                                                 [off: none of the three]
  kinematics   arm.pose: piecewise constant curvature, chained (arm.py)

A `Session` holds the state across executions: the line buffers, the chamber pressures, the
play operator's centre, every filter's state, the session time, the fatigue and the drift. A new
session starts from rest: vented, every mode settled under gravity alone. `snapshot` gives the
whole state as plain JSON numbers and `restore` takes it back, so a resumed run continues the
session exactly (robot.py logs it with each execution). The process noise and the drift draw
from the generator `run` is given; without one, either raises.
Parameters and their sources: `Plant`'s field comments and docs/soft_arm.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy import signal

from . import arm as linear
from .arm import CHAMBERS, P_MAX_KPA, chamber_directions
from .pneumatics import Valves


class Effects(BaseModel):
    """Which of the plant's effects act; each on by default."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    pneumatics: bool = Field(True, description="valves and tubing: flow-limited fill, orifice venting (off: ideal)")
    coupling: bool = Field(True, description="each chamber's push weakens with its neighbours' pressure")
    stiffness: bool = Field(True, description="bending stiffens with pressure and saturates")
    gravity: bool = Field(True, description="the weight pulls each module towards the plumb line")
    viscoelastic: bool = Field(True, description="rate-dependent hysteresis beside the play operator")
    second_mode: bool = Field(True, description="a second, faster bending mode")
    noise: bool = Field(True, description="process noise forcing the modes")
    drift: bool = Field(True, description="creep, fatigue and regulator drift over the session")


@dataclass(frozen=True)
class Plant:
    """The nonlinear arm's parameters. Geometry, whip, play and tracker noise are the linear
    arm's (`geometry`); lengths in mm, times in s, pressures in kPa."""

    geometry: linear.Arm = linear.Arm()
    valves: Valves = Valves()
    effects: Effects = field(default_factory=Effects)
    bend_rad_per_kpa: tuple[float, float] = (0.013, 0.014)  # assumed: about the linear arm's bend at 20-40 kPa
    coupling: float = 0.3  # assumed: a neighbour at 90 kPa takes 23 % off a chamber's push
    stiffening_per_kpa: float = 0.01  # assumed: k = 1.3 with one chamber at 90 kPa
    saturation_rad: float = 0.9  # assumed: no module bends past about 52 deg (fabric reinforcement)
    gravity: float = 0.15  # assumed: weight moment / bending stiffness at k = 1, per radian
    tilt_deg: tuple[float, float] = (4.0, 0.0)  # assumed: the mount 4 deg off plumb, towards +x
    viscous_share: float = 0.35  # assumed
    relax_s: float = 0.3  # assumed: silicone relaxation of tenths of a second
    natural_rad_s: float = 5.466  # fitted (calibrate.py): resonance at the 1.40 s gait cycle
    damping: float = 0.3  # assumed; it decides how the paper's 0.35 s splits (docs/soft_arm.md)
    second_rad_s: float = 14.0  # assumed: about 3x the first, as a cantilever's second mode is 6x
    second_damping: float = 0.1  # assumed
    second_share: float = 0.35  # assumed
    forcing_rad: float = 0.02  # assumed: white forcing of the bend per 10 ms sample (the tips' std: docs/soft_arm.md)
    sag: float = 0.03  # assumed: the paper's session-long drop
    sag_s: float = 600.0  # assumed: over tens of minutes
    fatigue: float = 0.1  # assumed: at most 10 % softer; half of it (5 %) after...
    fatigue_kpa_s: float = 45.0 * 1800  # ...half an hour at 45 kPa in every chamber
    drift_kpa_per_sqrt_min: float = 0.3  # assumed: a regulator's zero walks a few tenths of a kPa

    @property
    def noise_mm(self) -> float:
        return self.geometry.noise_mm

    def hold(self, pressures, seconds: float = 20.0, dt: float = 0.01) -> np.ndarray:
        """Tip XY after holding constant pressures (6,) from rest, without noise or drift."""
        quiet = replace(self, effects=self.effects.model_copy(update={"noise": False, "drift": False}))
        return Session(quiet).run(np.tile(np.asarray(pressures, float), (int(seconds / dt), 1)), dt)[-1]


def _sinv(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.sin(norm) * v / np.maximum(norm, 1e-12)


class Session:
    """One arm switched on: `run` plays commands on from the state the last one left."""

    def __init__(self, plant: Plant):
        self.plant = plant
        self.time_s = 0.0
        self.held_kpa_s = 0.0  # pressure-time held, mean over chambers: the fatigue's measure
        self.offsets = np.zeros(2 * CHAMBERS)
        self.pressures = np.zeros(2 * CHAMBERS)
        self.dt = None

    def _start(self, dt: float) -> None:
        """Rest: vented, the lines empty, every filter settled on the vented arm's bend."""
        p = self.plant
        self.dt = dt
        self.lines = np.zeros((int(round(p.geometry.transport_delay_s / dt)), 2 * CHAMBERS))
        w = (p.natural_rad_s, p.damping), (p.second_rad_s, p.second_damping)
        self.filters = [linear._mode_filter(wn, z, dt) for wn, z in w]
        a = np.exp(-dt / p.relax_s)
        self.filters.append((np.array([1 - a, 0.0]), np.array([1.0, -a])))
        rest = self.drive(np.zeros((1, 2 * CHAMBERS)))[0]  # (2 modules, 2)
        self.play = rest.copy()
        settled = {"relax": (self.filters[2], rest), "mode1": (self.filters[0], rest),
                   "mode2": (self.filters[1], rest), "elong": (self.filters[0], np.zeros(2))}
        self.states = {name: np.multiply.outer(signal.lfilter_zi(*ba), x0) for name, (ba, x0) in settled.items()}

    def drive(self, pressures: np.ndarray) -> np.ndarray:
        """The static bend (T, 2, 2) in rad/mm of chamber pressures (T, 6)."""
        p, fx = self.plant, self.plant.effects
        pressures = pressures.reshape(len(pressures), 2, CHAMBERS)
        pushed = pressures
        if fx.coupling:
            others = pressures.sum(axis=2, keepdims=True) - pressures
            pushed = pressures / (1 + p.coupling * others / P_MAX_KPA)
        softer = 1 + (p.fatigue * self.held_kpa_s / (self.held_kpa_s + p.fatigue_kpa_s) if fx.drift else 0.0)
        gains = np.array(p.bend_rad_per_kpa)[None, :, None] * softer
        m = gains * np.einsum("tmc,mcx->tmx", pushed, chamber_directions(p.geometry))
        k = 1 + p.stiffening_per_kpa * pressures.mean(axis=2, keepdims=True) if fx.stiffness else 1.0
        angle = m / k
        if fx.stiffness:
            size = np.maximum(np.linalg.norm(angle, axis=-1, keepdims=True), 1e-12)
            angle = p.saturation_rad * np.tanh(size / p.saturation_rad) * angle / size
        if fx.gravity:
            tilt = np.radians(np.array(p.tilt_deg))
            absolute = np.cumsum(angle, axis=1) + tilt
            angle = angle - p.gravity / k * _sinv(absolute)
        return angle / np.array(p.geometry.lengths_mm)[None, :, None]

    def snapshot(self) -> dict:
        """The whole state as plain JSON numbers (floats survive JSON exactly: it writes their
        repr); the filters' coefficients are the plant's and the rate's, rebuilt by `restore`."""
        state = {"dt": self.dt, "time_s": self.time_s, "held_kpa_s": self.held_kpa_s,
                 "offsets": self.offsets.tolist(), "pressures": self.pressures.tolist()}
        if self.dt is not None:
            state |= {"lines": self.lines.tolist(), "play": self.play.tolist(),
                      "filters": {name: zi.tolist() for name, zi in self.states.items()}}
        return state

    def restore(self, state: dict) -> None:
        """Continue from a `snapshot` of a session of the same plant."""
        self.dt = None
        if state["dt"] is not None:
            self._start(float(state["dt"]))
            self.lines = np.array(state["lines"], float).reshape(self.lines.shape)
            self.play = np.array(state["play"], float)
            self.states = {name: np.array(zi, float).reshape(self.states[name].shape)
                           for name, zi in state["filters"].items()}
        self.time_s, self.held_kpa_s = float(state["time_s"]), float(state["held_kpa_s"])
        self.offsets, self.pressures = np.array(state["offsets"], float), np.array(state["pressures"], float)

    def vent(self) -> None:
        """The safe state: the chambers and lines at 0 kPa; the arm swings on from there."""
        self.pressures = np.zeros(2 * CHAMBERS)
        if self.dt is not None:
            self.lines = np.zeros_like(self.lines)

    def run(self, commands: np.ndarray, dt: float, rng: np.random.Generator | None = None) -> np.ndarray:
        """The tips' XY (T, 4) in mm, before the tracker's noise, for commands (T, 6) in kPa; the
        process noise and the drift (if on) draw from `rng`."""
        p, fx, geo = self.plant, self.plant.effects, self.plant.geometry
        if rng is None and (fx.noise or fx.drift):
            raise ValueError("the process noise and the drift draw from a generator: pass rng, or switch "
                             "plant_effects noise and drift off")
        if self.dt is None:
            self._start(dt)
        elif abs(dt - self.dt) > 1e-12:
            raise ValueError(f"a session runs at one rate ({1 / self.dt:g} Hz), not {1 / dt:g} Hz")
        n = len(commands)
        queued = np.concatenate([self.lines, np.asarray(commands, float)])
        self.lines = queued[len(queued) - len(self.lines):] if len(self.lines) else self.lines
        setpoints = np.clip(queued[:n] + (self.offsets if fx.drift else 0.0), 0.0, P_MAX_KPA)
        if fx.pneumatics:
            pressures = np.empty_like(setpoints)
            now = self.pressures
            for i, target in enumerate(setpoints):  # sequential: each sample's flow depends on the last
                now = p.valves.step(now, target, dt)
                pressures[i] = now
        else:
            pressures = setpoints
        self.pressures = pressures[-1].copy()
        self.chamber_kpa = pressures  # the last run's chamber pressures (T, 6), for calibration
        bend = self.drive(pressures)
        radius = geo.play_kpa * np.array(p.bend_rad_per_kpa) / np.array(geo.lengths_mm)
        held = np.empty_like(bend)
        for m in range(2):
            held[:, m], self.play[m] = linear.play_from(bend[:, m], radius[m], self.play[m])
        if fx.viscoelastic:
            b, a = self.filters[2]
            slow, self.states["relax"] = signal.lfilter(b, a, held, axis=0, zi=self.states["relax"])
            held = (1 - p.viscous_share) * held + p.viscous_share * slow
        if fx.noise:
            sigma = p.forcing_rad * np.sqrt(0.01 / dt)  # white forcing: the variance per sample goes as 1 / rate
            held = held + rng.normal(0.0, sigma, held.shape) / np.array(geo.lengths_mm)[None, :, None]
        share = p.second_share if fx.second_mode else 0.0
        out = np.empty_like(held)
        for m in range(2):
            drive = held[:, m] if m == 0 else held[:, 1] - geo.whip * (out[:, 0] - held[:, 0])
            (b1, a1), (b2, a2) = self.filters[0], self.filters[1]
            first, self.states["mode1"][:, m] = signal.lfilter(b1, a1, drive, axis=0, zi=self.states["mode1"][:, m])
            second, self.states["mode2"][:, m] = signal.lfilter(b2, a2, drive, axis=0, zi=self.states["mode2"][:, m])
            out[:, m] = (1 - share) * first + share * second
        b1, a1 = self.filters[0]
        elongation, self.states["elong"] = signal.lfilter(
            b1, a1, geo.elongation_per_kpa * pressures.reshape(n, 2, CHAMBERS).mean(axis=2), axis=0,
            zi=self.states["elong"])
        t = self.time_s + np.arange(n) * dt
        creep = 1 - p.sag * (1 - np.exp(-t / p.sag_s)) if fx.drift else 1.0
        self.time_s += n * dt
        if fx.drift:
            self.held_kpa_s += float(pressures.mean() * n * dt)
            self.offsets = self.offsets + rng.normal(0.0, p.drift_kpa_per_sqrt_min * np.sqrt(n * dt / 60), 6)
        return linear.pose(geo.lengths_mm, out, elongation, creep)
