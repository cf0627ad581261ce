"""The one choke point every servo command passes, in simulation and on the bus alike:
clamp to the profile's limits, limit the slew rate (the filter HyperNEAT's gaits needed), and
ramp smoothly from the rest pose into the gait and back at the end of each run."""

from __future__ import annotations

import numpy as np

from .servo_profile import ServoProfile


class ServoSafety:
    def __init__(self, profile: ServoProfile):
        self.low = np.array([s.min for s in profile.servos], dtype=float)
        self.high = np.array([s.max for s in profile.servos], dtype=float)
        self.home = np.array([s.home for s in profile.servos], dtype=float)
        self.max_step = profile.limits.slew_units_per_s / profile.limits.control_hz
        self.ramp = profile.limits.ramp_s
        self.dt = 1.0 / profile.limits.control_hz

    def run(self, commands: np.ndarray, duration: float, start: np.ndarray | None = None) -> np.ndarray:
        """Safe positions for a run of `duration` s: commands (n x servos, one row per control
        tick from t = 0) blended in from and back out to the rest pose, clamped, slew-limited.
        The result holds ramp_s of return to rest after the run. From a `start` other than the
        rest pose (the last run could not get back within its ramp), the way to rest comes first."""
        commands = np.asarray(commands, dtype=float)
        n = len(commands)
        t = np.arange(n) * self.dt
        ramped = self.ramp >= self.dt / 2  # a ramp shorter than a control tick is none
        weight = np.clip(np.minimum(t, duration - t) / self.ramp, 0.0, 1.0) if ramped else np.ones(n)
        weight = 0.5 - 0.5 * np.cos(np.pi * weight)  # smooth start and end
        wanted = self.home + weight[:, None] * (np.clip(commands, self.low, self.high) - self.home)
        back = np.repeat(self.home[None, :], int(round(self.ramp / self.dt)) + 1, axis=0)
        if start is None:
            return self.limit(np.concatenate([wanted, back]))
        to_rest = self.to_rest(start)
        return np.concatenate([to_rest, self.limit(np.concatenate([wanted, back]), start=to_rest[-1])])

    def limit(self, wanted: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
        """Clamp every row, then move at most max_step per tick from the previous row; a
        servo whose command is not a finite number holds its position."""
        raw = np.asarray(wanted, dtype=float)
        wanted = np.clip(np.where(np.isfinite(raw), raw, np.nan), self.low, self.high)  # NaN, and so held, stays NaN
        out = np.empty_like(wanted)
        current = self.home if start is None else np.clip(start, self.low, self.high)
        for i, row in enumerate(wanted):
            step = np.clip(np.where(np.isnan(row), current, row) - current, -self.max_step, self.max_step)
            current = current + step
            out[i] = current
        return out

    def to_rest(self, present) -> np.ndarray:
        """Positions from `present` to the rest pose at the slew limit, one row per tick."""
        present = np.asarray(present, dtype=float)
        ticks = int(np.ceil(np.max(np.abs(present - self.home)) / self.max_step)) + 1
        return self.limit(np.repeat(self.home[None, :], ticks, axis=0), start=present)
