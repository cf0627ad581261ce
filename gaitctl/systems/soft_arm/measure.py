"""Measurements of the soft arm's two plants, side by side, as docs/soft_arm.md shows them.

    python -m gaitctl.systems.soft_arm.calibrate --measurements

All from rest, noise-free (the noise and drift rows excepted), at 100 Hz unless a row names
another rate. Travel is the distal tip's distance from where it rested.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from . import cpg
from .arm import Arm, hold, tips
from .plant import Effects, Plant, Session

_DT = 0.01


def quiet(plant: Plant, **changes) -> Plant:
    """The plant without noise and drift (and with `changes` to its effects): what a fit measures."""
    return replace(plant, effects=plant.effects.model_copy(update={"noise": False, "drift": False, **changes}))


def simulate(model: Arm | Plant, u: np.ndarray) -> np.ndarray:
    """Noise-free tips (T, 4) of either plant for commands (T, 6) at 100 Hz, from rest."""
    return tips(model, u, _DT) if isinstance(model, Arm) else Session(quiet(model)).run(u, _DT)


def amplitude(model: Arm | Plant, period_s: float, cycles: int = 12, swing_kpa: float = 20.0) -> float:
    """Peak-to-peak distal-tip travel (mm) in steady state under a rotating sinusoidal gait."""
    t = np.arange(int(cycles * period_s / _DT)) * _DT
    angle = 2 * np.pi * t[:, None] / period_s - 2 * np.pi * np.arange(3) / 3
    u = np.concatenate([45 + swing_kpa * np.cos(angle), 45 + swing_kpa * np.cos(angle)], axis=1)
    y = simulate(model, u)[len(t) // 2:, 2:]
    return float(np.ptp(y[:, 0]) + np.ptp(y[:, 1])) / 2


def _travel(model, pressures) -> float:
    return float(np.linalg.norm(hold(model, pressures)[2:] - hold(model, np.zeros(6))[2:]))


def bending_curve(model, levels=(15, 30, 45, 60, 75, 90)) -> list[float]:
    """Distal travel (mm) with chamber 1 held at each level."""
    return [_travel(model, (p, 0, 0, 0, 0, 0)) for p in levels]


def superposition_error(model, kpa: float = 45.0) -> float:
    """|d(1 and 2) - d(1) - d(2)| / |d(1) + d(2)| of the distal tip's displacements (chambers 1, 2)."""
    rest = hold(model, np.zeros(6))[2:]
    one, two = (hold(model, p)[2:] - rest for p in ((kpa, 0, 0, 0, 0, 0), (0, kpa, 0, 0, 0, 0)))
    both = hold(model, (kpa, kpa, 0, 0, 0, 0))[2:] - rest
    return float(np.linalg.norm(both - one - two) / np.linalg.norm(one + two))


def step_t50(model, kpa: float = 60.0) -> tuple[float, float]:
    """Time (s) from the command step to half the distal travel: filling 0 -> kpa, venting back."""
    n = 500
    u = np.zeros((2 * n, 6))
    u[:n, 0] = kpa
    travel = np.linalg.norm(simulate(model, u)[:, 2:] - hold(model, np.zeros(6))[2:], axis=1)
    full = travel[n - 1]
    return float(np.argmax(travel >= 0.5 * full) * _DT), float(np.argmax(travel[n:] <= 0.5 * full) * _DT)


def mode_peaks(model, periods=np.linspace(0.3, 2.4, 43)) -> list[float]:
    """The periods (s) of the local maxima of distal travel under rotating gaits."""
    gains = np.array([amplitude(model, p, cycles=8) for p in periods])
    inner = (gains[1:-1] > gains[:-2]) & (gains[1:-1] > gains[2:])
    return [float(p) for p in periods[1:-1][inner]]


def amplitude_gain(model, swings=(5.0, 10.0, 20.0, 40.0)) -> list[float]:
    """Distal travel per kPa of swing (mm/kPa) at the 1.40 s gait cycle."""
    return [amplitude(model, cpg.period(), cycles=8, swing_kpa=s) / s for s in swings]


def loop_area(model, period_s: float, cycles: int = 3) -> float:
    """Area (mm kPa) of the last cycle's loop of distal travel against chamber 1's command, a
    0-60 kPa sinusoid of `period_s`."""
    t = np.arange(int(cycles * period_s / _DT)) * _DT
    u = np.zeros((len(t), 6))
    u[:, 0] = 30 - 30 * np.cos(2 * np.pi * t / period_s)
    travel = np.linalg.norm(simulate(model, u)[:, 2:] - hold(model, np.zeros(6))[2:], axis=1)
    last = slice(len(t) - int(period_s / _DT), len(t))
    x, y = u[last, 0], travel[last]
    return float(abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))) / 2)  # shoelace


def play_radius_kpa(model: Arm | Plant, kpa: float = 45.0, step: float = 0.5) -> tuple[float, float]:
    """The play operator's radius in chamber pressure, per module: its radius (rad/mm) over the
    static bend's incremental gain (rad/mm per kPa) in chamber 1 of the module, every chamber at
    `kpa`. A swing of a smaller amplitude leaves the held bend where it is."""
    if isinstance(model, Arm):
        return model.play_kpa, model.play_kpa  # the linear arm's play acts on the linear bend
    session, geo = Session(quiet(model)), model.geometry
    radius = geo.play_kpa * np.array(model.bend_rad_per_kpa) / np.array(geo.lengths_mm)
    found = []
    for m in range(2):
        low, high = np.full(6, kpa), np.full(6, kpa)
        low[3 * m] -= step
        high[3 * m] += step
        bend = session.drive(np.stack([low, high]))[:, m]
        found.append(float(radius[m] / (np.linalg.norm(bend[1] - bend[0]) / (2 * step))))
    return found[0], found[1]


def noise_spread(plant: Plant, rate_hz: float, kpa: float = 30.0, seconds: float = 120.0,
                 seed: int = 0) -> np.ndarray:
    """The tips' standard deviation (mm; proximal x, y, distal x, y) with every chamber held at
    `kpa`, the process noise on and the drift off, at `rate_hz`; the first 5 s (settling) left out."""
    dt = 1.0 / rate_hz
    noisy = replace(plant, effects=plant.effects.model_copy(update={"noise": True, "drift": False}))
    held = Session(noisy).run(np.full((int(seconds / dt), 6), kpa), dt, np.random.default_rng(seed))
    return held[int(5.0 / dt):].std(axis=0)


def valve_rates(plant: Plant, levels=(0.0, 45.0, 90.0)) -> tuple[list[float], list[float]]:
    """dp/dt (kPa/s) of a chamber with its valve fully open: filling at each level, and venting
    at each level (0 kPa replaced by 10: nothing vents at atmosphere)."""
    valves, p = plant.valves, np.array(levels, float)
    fill = valves.full_rate(p, np.ones(len(p), bool))
    vent = valves.full_rate(np.where(p > 0, p, 10.0), np.zeros(len(p), bool))
    return fill.tolist(), vent.tolist()


def session_drift(plant: Plant = Plant(), executions: int = 10, seed: int = 0) -> list[tuple[float, float]]:
    """One session of `executions` full-size recordings of the same babbling (3 + 2 clean and 80
    babbling cycles of a mid-range gait): per execution, the clean cycles' distal centroid's
    distance (mm) from the first execution's, and their tips' mean squared distance (mm^2) from
    the first execution's."""
    rng = np.random.default_rng(seed)
    beta = np.clip(45 + rng.normal(0, 15, (6, cpg.K)), 0, 90)
    gaits = np.clip(np.concatenate([np.repeat(beta[None], 5, axis=0), beta + rng.normal(0, 15, (80, 6, cpg.K))]), 0, 90)
    t = np.arange(int(np.ceil(len(gaits) * cpg.period() / _DT)) + 1) * _DT
    u = cpg.commands(gaits, cpg.phase(t))
    clean = slice(int(3 * cpg.period() / _DT), int(5 * cpg.period() / _DT))
    session, first, rows = Session(plant), None, []
    for _ in range(executions):
        tips = session.run(u, _DT, rng)[clean]
        first = tips if first is None else first
        rows.append((float(np.linalg.norm(tips[:, 2:].mean(0) - first[:, 2:].mean(0))),
                     float(np.mean(np.sum((tips - first) ** 2, axis=1)))))
    return rows


def measurements_table() -> str:
    nonlinear, linear = quiet(Plant()), Arm()
    levels = (15, 30, 45, 60, 75, 90)

    def both(f, fmt):
        return f"{fmt(f(linear))} | {fmt(f(nonlinear))}"

    def numbers(values, digits=1):
        return " ".join(f"{v:.{digits}f}" for v in values)

    visco_off = quiet(Plant(), viscoelastic=False)
    rows = [
        (f"distal travel (mm), chamber 1 at {', '.join(map(str, levels))} kPa",
         both(bending_curve, numbers)),
        ("the same per kPa at 15 and at 90 kPa (mm/kPa)",
         both(lambda m: (lambda c: (c[0] / 15, c[-1] / 90))(bending_curve(m)), lambda v: numbers(v, 2))),
        ("superposition error, chambers 1 and 2 at 45 kPa", both(superposition_error, lambda v: f"{100 * v:.1f} %")),
        ("fill t50 / vent t50 of the distal travel, 0 <-> 60 kPa (s)", both(step_t50, lambda v: numbers(v, 2))),
        ("periods of the distal travel's peaks, rotating gaits 0.3-2.4 s (s)", both(mode_peaks, lambda v: numbers(v, 2))),
        ("travel per kPa of swing at 5, 10, 20, 40 kPa, 1.40 s cycle (mm/kPa)",
         both(amplitude_gain, lambda v: numbers(v, 2))),
        ("hysteresis loop area at 2.8 s / 28 s cycles, chamber 1 0-60 kPa (mm kPa)",
         both(lambda m: (loop_area(m, 2.8), loop_area(m, 28.0)), lambda v: numbers(v, 0))),
        ("the same without the viscoelastic term (mm kPa)",
         f"- | {numbers((loop_area(visco_off, 2.8), loop_area(visco_off, 28.0)), 0)}"),
        ("play radius in chamber pressure, every chamber at 45 kPa: proximal, distal (kPa)",
         both(play_radius_kpa, numbers)),
        ("chamber fill rate, valve fully open, at 0, 45, 90 kPa (kPa/s)",
         f"- (a first-order lag) | {numbers(valve_rates(Plant())[0], 0)}"),
        ("chamber vent rate, valve fully open, at 10, 45, 90 kPa (kPa/s)",
         f"- (a first-order lag) | {numbers(valve_rates(Plant())[1], 0)}"),
        *((f"process noise: tips' std at 30 kPa held, drift off, {rate} Hz: proximal x y, distal x y (mm)",
           f"0 (none) | {numbers(noise_spread(Plant(), rate), 2)}") for rate in (100, 1000)),
    ]
    drift, still = session_drift(), session_drift(Plant(effects=Effects(drift=False)))
    lines = ["| measurement | linear | nonlinear |", "|---|---|---|", *(f"| {r[0]} | {r[1]} |" for r in rows)]
    lines.append("| drift over a 10-execution session: clean cycles' distal centroid from the first (mm), "
                 "executions 2-10 | 0 (every execution from rest) | " + numbers([d[0] for d in drift[1:]]) + " |")
    lines.append("| the same, tips' mean squared distance from the first execution's (mm²) | 0 | "
                 + numbers([d[1] for d in drift[1:]], 0) + " |")
    lines.append("| the same without drift: the process noise alone (mm²) | 0 | "
                 + numbers([d[1] for d in still[1:]], 0) + " |")
    return "\n".join(lines)
