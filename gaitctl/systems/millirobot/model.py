"""A reduced-order model of the magnetic soft millirobot walking on a surface.

Written by hand: no rigid-body engine models a magneto-elastic sheet with stick-slip feet,
and a finite-element model would cost seconds per trial. The body is two feet joined by an
elastic sheet. Per sample of the field waveform (|B| in mT, angle alpha):

  drive       s(B)     = clip((m B - 4 mT) / (B_sat - 4 mT), 0, 1) ** 0.8     (flat below 4 mT;
                         m is the replica's magnetisation relative to nominal)
  arch target k*(t)    = s(B)                                                 (the sheet arches
                         with the field's strength, whatever its angle)
  tilt target p*(t)    = s(B) * tanh((alpha_m - alpha) / w_p)                (forward below the
                         net magnetisation angle alpha_m, backward above it)
  lag         k, p     = k*, p* through H(s) = w0^2 / (s^2 + 2 zeta w0 s + w0^2), the sheet's
                         first bending mode (viscoelastic: a resonance, then a falling gain)
  span        l(t)     = L (1 - a k(t))                                      (arching pulls the feet together)
  loads       n_f      = (1 + p) / 2,  n_b = (1 - p) / 2                     (tilt shifts the weight)
  grip        g_f, g_b = 1 / (1 + (load tilt / p_roll)^6)                  (the foot the tilt loads tips
                         onto its edge: too much tilt loosens the anchor)
  stick-slip  share_f  = (g_b mu_b n_b)^q / ((g_f mu_f n_f)^q + (g_b mu_b n_b)^q)  (the foot with less
                         friction slides; q -> infinity is ideal Coulomb stick-slip; q falls as
                         a strong field lifts the feet: q = q0 / (1 + (m B / B_lift)^4))
  static      d        = 2 share_f - 1 becomes sign(d) max(0, |d| - d0) / (1 - d0): below the
                         friction asymmetry d0 both feet stick and the sheet only flexes
  motion      dx_f = share_f dl,  dx_b = -(1 - share_f) dl,  COM = (x_f + x_b) / 2 = d dl / 2

The response is periodic, so k and p are the steady-state response computed exactly in the
frequency domain (one FFT per period), and the stride per step is the COM advance over one
period. A rough surface traps feet in its cavities: each step is lost with probability
1 - exp(-hazard), hazard = h (f / 2 Hz)^1.5 exp(-lift / lift0), where lift is the mean tilt
reached in the two stances (tilting frees the feet; slow steps give time to climb out).

The three replicas are one design fabricated three times: most parameters are the design's,
shared by all three; each replica has its own bending mode (w0, zeta), magnetisation (m),
magnetisation angle (alpha_m) and foot friction ratio (mu_f / mu_b). They and the sandpaper's parameters are fitted to the paper's
measurements by recipes/millirobot/fit_model.py (see gaitctl/systems/millirobot/calibration.py)
and loaded from calibration.json; the hand-set values below are the fit's starting point.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .waveform import RELAXED_FIELD_MT


@dataclass(frozen=True)
class Body:
    """One fabricated robot; replicas differ in stiffness, magnetisation and feet."""

    name: str
    natural_hz: float
    damping: float
    magnetisation: float
    axis_deg: float
    arch_gain: float
    foot_ratio: float  # mu_front / mu_back
    length_mm: float = 3.7
    saturation_mt: float = 13.0
    tilt_width_deg: float = 13.0
    tilt_hz_ratio: float = 3.0  # the tilt mode is stiffer and better damped than the bending mode
    roll_tilt: float = 0.9
    lift_mt: float = 17.0
    sharpness: float = 3.0
    static_share: float = 0.0  # friction asymmetry below which both feet stick (the sheet only flexes)
    trial_spread: float = 0.0  # relative trial-to-trial spread of the stride (surface dust, posture, set-down)


@dataclass(frozen=True)
class Surface:
    name: str
    sharpness_scale: float = 1.0
    sink: float = 1.0  # fraction of the span change that turns into foot travel
    trap_hazard: float = 0.0
    lift0: float = 0.25
    roughness_um: float = 0.38


#: the three fabricated robots before calibration: the fit's starting point
UNFITTED = {
    1: Body("robot 1", natural_hz=16.0, damping=0.30, magnetisation=1.00, axis_deg=44.0,
            arch_gain=0.80, foot_ratio=1.15, roll_tilt=0.62),
    2: Body("robot 2", natural_hz=14.5, damping=0.30, magnetisation=0.96, axis_deg=48.0,
            arch_gain=0.76, foot_ratio=0.95, roll_tilt=0.70),
    3: Body("robot 3", natural_hz=17.5, damping=0.30, magnetisation=0.92, axis_deg=41.0,
            arch_gain=0.86, foot_ratio=1.25, roll_tilt=0.66),
}
UNFITTED_ROUGH = Surface("60-grit sandpaper", sharpness_scale=0.8, sink=0.68, trap_hazard=0.34, lift0=0.43,
                          roughness_um=85.0)
CALIBRATION = Path(__file__).with_name("calibration.json")


def _calibrated() -> tuple[dict[int, Body], dict[str, Surface]]:
    """The replicas and surfaces with the parameters recipes/millirobot/fit_model.py fitted to the
    paper: the design's shared parameters, then each replica's own."""
    fitted = json.loads(CALIBRATION.read_text()) if CALIBRATION.exists() else {}
    shared = {**fitted.get("shared", {}), "trial_spread": fitted.get("trial_spread", 0.0)}
    replicas = {r: replace(body, **shared, **fitted.get("replicas", {}).get(str(r), {}))
                for r, body in UNFITTED.items()}
    rough = replace(UNFITTED_ROUGH, **fitted.get("surfaces", {}).get("rough", {}))
    return replicas, {"smooth": Surface("smooth plexiglass"), "rough": rough}


REPLICAS, SURFACES = _calibrated()


def perturbed(body: Body, rng: np.random.Generator) -> Body:
    """The same robot on another trial: friction, calibration and posture vary a little."""
    return replace(
        body,
        magnetisation=body.magnetisation * (1 + rng.normal(0, 0.02)),
        natural_hz=body.natural_hz * (1 + rng.normal(0, 0.02)),
        axis_deg=body.axis_deg + rng.normal(0, 1.5),
        foot_ratio=body.foot_ratio * float(np.exp(rng.normal(0, 0.06))),
        arch_gain=body.arch_gain * (1 + rng.normal(0, 0.04)),
    )


def _second_order_steady(target: np.ndarray, f: float, natural_hz: float, damping: float) -> np.ndarray:
    """Periodic steady-state response of a unit-gain second-order system (last axis = one period)."""
    n = target.shape[-1]
    omega = 2 * np.pi * np.fft.rfftfreq(n, d=1.0 / (n * f))
    w0 = 2 * np.pi * natural_hz
    response = w0**2 / (w0**2 - omega**2 + 2j * damping * w0 * omega)
    return np.fft.irfft(np.fft.rfft(target, axis=-1) * response, n=n, axis=-1)


@dataclass(frozen=True)
class Cycle:
    """One steady-state step: COM advance per sample (mm) and the tilt reached in each stance."""

    advance: np.ndarray
    front_tilt: np.ndarray
    back_tilt: np.ndarray

    @property
    def stride(self) -> np.ndarray:
        return self.advance.sum(axis=-1)


def steady_cycle(body: Body, surface: Surface, f: float, magnitude: np.ndarray, angle: np.ndarray) -> Cycle:
    """Steady-state step for waveforms sampled over one period (batches on leading axes)."""
    field = body.magnetisation * magnitude
    drive = np.clip((field - RELAXED_FIELD_MT) / (body.saturation_mt - RELAXED_FIELD_MT), 0.0, 1.0) ** 0.8
    alpha = np.degrees(angle)
    arch_target = drive
    tilt_target = drive * np.tanh((body.axis_deg - alpha) / body.tilt_width_deg)
    arch = _second_order_steady(arch_target, f, body.natural_hz, body.damping)
    tilt = np.clip(_second_order_steady(tilt_target, f, body.natural_hz * body.tilt_hz_ratio, 0.7), -0.999, 0.999)
    span = body.length_mm * (1 - body.arch_gain * arch)
    d_span = np.roll(span, -1, axis=-1) - span
    sharpness = surface.sharpness_scale * body.sharpness / (1 + (field / body.lift_mt) ** 4)
    # the loaded foot tipped onto its edge grips less: only the foot the tilt loads rolls, so
    # too much tilt loosens the anchor the stance needs (the angles' interior optimum)
    front = (body.foot_ratio * _grip(tilt, body.roll_tilt) * (1 + tilt) / 2) ** sharpness
    back = (_grip(-tilt, body.roll_tilt) * (1 - tilt) / 2) ** sharpness
    asymmetry = (back - front) / (front + back)  # 2 share_front - 1
    # static friction: an asymmetry below the threshold slides neither foot; above it the
    # slip grows from zero (a dead zone, so only well-matched gaits walk)
    slip = np.sign(asymmetry) * np.clip(np.abs(asymmetry) - body.static_share, 0.0, None) / (1 - body.static_share)
    advance = surface.sink * slip * d_span / 2
    return Cycle(advance, tilt.max(axis=-1), -tilt.min(axis=-1))


def _grip(load_tilt: np.ndarray, roll_tilt: float) -> np.ndarray:
    return 1 / (1 + (np.clip(load_tilt, 0.0, None) / roll_tilt) ** 6)


def trap_probability(surface: Surface, f: float, cycle: Cycle) -> np.ndarray:
    if surface.trap_hazard == 0:
        return np.zeros_like(cycle.front_tilt)
    lift = (cycle.front_tilt + cycle.back_tilt) / 2
    hazard = surface.trap_hazard * (f / 2.0) ** 1.5 * np.exp(-lift / surface.lift0)
    return 1 - np.exp(-hazard)
