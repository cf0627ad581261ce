"""Fit the nonlinear plant's timing to the paper's two dynamic numbers, and measure the plant.

    python -m gaitctl.systems.soft_arm.calibrate                 # fit; print the fitted values
    python -m gaitctl.systems.soft_arm.calibrate --markdown      # the calibration table (docs)
    python -m gaitctl.systems.soft_arm.calibrate --measurements  # the plant's measurements (docs)

The paper reports two dynamic quantities of the I-Support:

  response delay   0.35 s: the lag at which the correlation of |u(t) - mean u| and
                   |y(t) - mean y| peaks during motor babbling (Section V-D, Fig. 6)
  resonance        "resonant behavior" at the gait cycle T = 2 pi / 4.5 rad/s = 1.40 s (Section
                   V-B): the period at which a rotating sinusoidal gait moves the distal tip most

A bending mode driven near its resonance lags its drive by about a quarter period, 0.35 s at
T = 1.40 s: the paper's delay is mostly the resonance's phase, not a transport or pneumatic
delay. So the two are split here. The modal lag is the Fig. 6 measure on the tips of the plant
with ideal pneumatics and no dead time; the pneumatic delay is the same measure on the chamber
pressures (which only the lines and valves decide), and its target is the paper's 0.35 s less
the modal lag. The valves' conductance C is fitted to the first, the first mode's frequency w1
to the resonance. The modal lag depends on the first mode's damping, which neither number
decides (assumed, docs/soft_arm.md): it sets how the 0.35 s splits. The Fig. 6 measure on the
tips of the full plant is reported as a check, not fitted.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
from scipy.optimize import brentq

from . import cpg
from .arm import Arm
from .measure import _DT, amplitude, measurements_table, quiet, simulate
from .plant import Plant, Session

DELAY_S = 0.35
RESONANT_PERIOD_S = 2 * np.pi / cpg.OMEGA


def babbling(cycles: int = 60, seed: int = 0) -> np.ndarray:
    """Commands (T, 6): babbling (15 kPa) around a mid-pressure gait, as in Fig. 6."""
    rng = np.random.default_rng(seed)
    gaits = np.clip(45.0 + rng.normal(0, 15.0, (cycles, 6, cpg.K)), 0, 90)
    t = np.arange(int(cycles * cpg.period() / _DT)) * _DT
    return cpg.commands(gaits, cpg.phase(t))


def response_delay(model: Arm | Plant, cycles: int = 60, seed: int = 0) -> float:
    """The Fig. 6 measure on the tips: lag (s) of the peak correlation of the command and tip
    deviation norms while babbling."""
    u = babbling(cycles, seed)
    y = simulate(model, u)
    lags, corr = lagged_correlation(u[len(u) // 10:], y[len(u) // 10:], _DT)
    return float(_peak(lags, corr))


def modal_delay(plant: Plant, cycles: int = 60) -> float:
    """The Fig. 6 measure on the tips with ideal pneumatics and no dead time: the modes' share."""
    ideal = replace(quiet(plant, pneumatics=False), geometry=replace(plant.geometry, transport_delay_s=0.0))
    return response_delay(ideal, cycles)


def pneumatic_delay(plant: Plant, cycles: int = 20) -> float:
    """The Fig. 6 measure on the chamber pressures: what the lines and valves alone decide."""
    u = babbling(cycles)
    session = Session(quiet(plant))
    session.run(u, _DT)
    start = len(u) // 10
    lags, corr = lagged_correlation(u[start:], session.chamber_kpa[start:], _DT, longest_s=0.5)
    return float(_peak(lags, corr))


def lagged_correlation(u: np.ndarray, y: np.ndarray, dt: float, longest_s: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Correlation of |u(t) - mean u| with |y(t + lag) - mean y| for lags 0..longest_s (s)."""
    a = np.linalg.norm(u - u.mean(axis=0), axis=1)
    b = np.linalg.norm(y - y.mean(axis=0), axis=1)
    lags = np.arange(0, int(longest_s / dt))
    return lags * dt, np.array([np.corrcoef(a[:len(a) - lag], b[lag:])[0, 1] for lag in lags])


def resonant_period(model: Arm | Plant, periods: np.ndarray = np.linspace(0.9, 2.1, 25)) -> float:
    gains = np.array([amplitude(model, p, cycles=8) for p in periods])
    return float(_peak(periods, gains))


def _peak(x: np.ndarray, y: np.ndarray) -> float:
    """The maximum of y, refined by a parabola through its neighbours."""
    i = int(np.clip(np.argmax(y), 1, len(y) - 2))
    a, b, c = y[i - 1], y[i], y[i + 1]
    shift = 0.5 * (a - c) / (a - 2 * b + c) if (a - 2 * b + c) != 0 else 0.0
    return float(x[i] + shift * (x[1] - x[0]))


def residuals(model: Arm | Plant) -> np.ndarray:
    """Linear arm: delay and resonant period less the paper's. Plant: the pneumatic delay less its
    target (0.35 s less the modal lag) and the resonant period less the paper's."""
    if isinstance(model, Arm):
        return np.array([response_delay(model) - DELAY_S, resonant_period(model) - RESONANT_PERIOD_S])
    return np.array([pneumatic_delay(model) - (DELAY_S - modal_delay(model)),
                     resonant_period(model) - RESONANT_PERIOD_S])


def _with(plant: Plant, conductance: float | None = None, w1: float | None = None) -> Plant:
    if conductance is not None:
        plant = replace(plant, valves=replace(plant.valves, conductance_l_s_bar=conductance))
    return plant if w1 is None else replace(plant, natural_rad_s=w1)


def fit(start: Plant = Plant(), rounds: int = 2) -> tuple[Plant, np.ndarray]:
    """w1 to the resonance, then C to the pneumatic delay's target, twice over (each barely moves
    the other's measure); one-dimensional root finds, as the two are separate constraints."""
    plant = start
    for _ in range(rounds):
        w1 = brentq(lambda w: resonant_period(_with(plant, w1=w)) - RESONANT_PERIOD_S, 3.0, 8.0, xtol=1e-3)
        plant = _with(plant, w1=w1)
        target = DELAY_S - modal_delay(plant)
        c = brentq(lambda c: pneumatic_delay(_with(plant, conductance=c)) - target, 0.005, 1.0, xtol=1e-4)
        plant = _with(plant, conductance=c)
    return plant, residuals(plant)


def calibration_table(plant: Plant = Plant(), other_share: float = 0.25) -> str:
    """The fit's targets and residuals, and how the delay's split moves with the second mode's
    share (`other_share` in place of the plant's)."""
    modal, pneumatic = modal_delay(plant), pneumatic_delay(plant)
    period, total = resonant_period(plant), response_delay(plant)
    shifted = modal_delay(replace(plant, second_share=other_share))
    rows = [
        ("resonant period (distal travel peak, rotating gait)", f"{RESONANT_PERIOD_S:.3f} s", f"{period:.3f} s",
         f"{period - RESONANT_PERIOD_S:+.3f} s", f"w1 = {plant.natural_rad_s:.3f} rad/s"),
        ("modal lag (Fig. 6 on the tips, ideal pneumatics)", "-", f"{modal:.3f} s", "-",
         "assumed: the modes' damping and shares, the viscous relaxation"),
        ("pneumatic delay (Fig. 6 on the chamber pressures)", f"{DELAY_S - modal:.3f} s (0.35 s - modal lag)",
         f"{pneumatic:.3f} s", f"{pneumatic - (DELAY_S - modal):+.3f} s",
         f"C = {plant.valves.conductance_l_s_bar:.4f} l/(s bar)"),
        ("response delay (Fig. 6 on the tips, the paper's measure)", f"{DELAY_S:.3f} s", f"{total:.3f} s",
         f"{total - DELAY_S:+.3f} s", "not fitted: a check"),
        (f"modal lag with the second mode's share at {other_share:g} (not {plant.second_share:g})", "-",
         f"{shifted:.3f} s", "-", f"the pneumatic delay's target would be {DELAY_S - shifted:.3f} s, the dead time "
                                  f"alone {plant.geometry.transport_delay_s:.3f} s"),
    ]
    lines = ["| quantity | target | plant | residual | decided by |", "|---|---|---|---|---|"]
    return "\n".join([*lines, *(f"| {' | '.join(r)} |" for r in rows)])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m gaitctl.systems.soft_arm.calibrate", description=__doc__.split("\n")[0])
    parser.add_argument("--markdown", action="store_true", help="print the calibration table of the committed plant")
    parser.add_argument("--measurements", action="store_true", help="print the committed plants' measurements")
    args = parser.parse_args(argv)
    if args.markdown:
        print(calibration_table())
        return
    if args.measurements:
        print(measurements_table())
        return
    fitted, after = fit()
    print(f"fitted:    natural_rad_s = {fitted.natural_rad_s:.4f}, "
          f"valves.conductance_l_s_bar = {fitted.valves.conductance_l_s_bar:.5f}")
    print(f"residuals: pneumatic delay {after[0]:+.4f} s, resonant period {after[1]:+.4f} s "
          f"(target {RESONANT_PERIOD_S:.3f} s)")


if __name__ == "__main__":
    main()
