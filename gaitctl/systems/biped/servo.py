"""The ankle-roll position servo: a linear second-order loop (natural frequency w, damping
zeta) tracking a command held for one control period, propagated in closed form so that the
integrator sees the exact ankle trajectory between commands:

    alpha'' = -w^2 (alpha - u) - 2 zeta w alpha'         (the walker's `_rk4` applies it)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache


@dataclass(frozen=True)
class Servo:
    natural_frequency: float = 25.0  # rad/s: a hobby servo settles a 0.1 rad step in ~0.15 s
    damping: float = 0.8
    limit: float = 0.15  # rad, the ankle-roll range the servo is commanded within

    @lru_cache(maxsize=64)
    def propagator(self, dt: float) -> tuple[float, float, float, float]:
        """Phi(dt) of e = (alpha - u, alpha'): e(dt) = Phi e(0), underdamped."""
        w, z = self.natural_frequency, self.damping
        wd = w * math.sqrt(1.0 - z * z)
        decay = math.exp(-z * w * dt)
        c, s = math.cos(wd * dt), math.sin(wd * dt)
        return (decay * (c + z * w / wd * s), decay * s / wd,
                -decay * w * w / wd * s, decay * (c - z * w / wd * s))
