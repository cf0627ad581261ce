"""What the biped report computes from runs: per-run learning statistics against the paper's
acceptance (clearance within 100 steps, crossing velocity by step 1,000), and the return-map
eigenvalues of the passive walker, the hand-designed feedback and a learned policy, each from
many trials started at random return-map states (deterministic seeds: a pure function of the
log)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .model import FLAT, Body, Terrain
from .returnmap import Trials, bootstrap
from .tiles import Axis, TilePolicy
from .walker import WALKING_LIFT, Noise, State, Walker

PASSIVE_RAMP = 0.027  # rad, the paper's passive-walking measurement
TRIALS, CROSSINGS = 40, 25  # random starts per controller, crossings walked from each
CLEARANCE_BY, VELOCITY_BY = 100, 1000


@dataclass(frozen=True)
class Learning:
    run: str
    seed: int
    costs: np.ndarray
    velocities: np.ndarray
    clearance_mm: np.ndarray
    outcomes: tuple[str, ...] = ()  # each step's "crossed", "halted" or "fell"
    starts: np.ndarray = field(default_factory=lambda: np.zeros(0))  # each step's starting crossing velocity x(n), estimated
    tiles: tuple[tuple[int, ...], ...] = ()  # the policy tiles each step used

    def walking_share(self, first: int, last: int) -> float:
        """Share of steps first+1 .. last whose swing foot cleared the ground."""
        lifts = self.clearance_mm[first:last]
        return float(np.mean(lifts >= 1000 * WALKING_LIFT)) if len(lifts) else float("nan")

    def velocity_at(self, step: int, window: int = 100) -> float:
        """Median crossing roll velocity over the `window` steps up to `step`."""
        part = self.velocities[max(0, step - window):step]
        return float(np.median(part)) if len(part) else float("nan")

    def clears_by(self, step: int = CLEARANCE_BY) -> bool | None:
        """Whether the swing cleared on 90 % of steps step/2+1 .. step; None for a run shorter
        than `step`, which neither meets nor misses it."""
        return None if len(self.costs) < step else self.walking_share(step // 2, step) >= 0.9

    def on_target_by(self, step: int = VELOCITY_BY, target: float = 1.0) -> bool | None:
        """Whether the median crossing velocity of the 100 steps up to `step` is within 10 % of
        `target`; None for a run shorter than `step`."""
        return None if len(self.velocities) < step else abs(self.velocity_at(step) - target) <= 0.1 * target


@dataclass(frozen=True)
class Eigenvalue:
    controller: str
    terrain: str
    value: float
    low: float
    high: float
    trials: int
    crossings: np.ndarray


def starts(seed: int, n: int = TRIALS) -> np.ndarray:
    return np.random.default_rng([seed, 77]).uniform(0.3, 1.4, n)


def eigenvalue(name: str, policy: TilePolicy, terrain: Terrain, noise: Noise, seed: int, label: str,
               trials: int = TRIALS, crossings: int = CROSSINGS) -> Eigenvalue:
    """The largest (here the only) eigenvalue of the return map, fitted over `trials` random
    starts of `crossings` steps, each trial's equilibrium its mean over its last 10 crossings."""
    trials = Trials.run(Walker(Body(), noise=noise), policy, terrain, starts(seed, trials), crossings, seed)
    value, low, high = bootstrap(trials.crossings, seed=seed, tail=min(10, crossings // 2))
    whole = int((~np.isnan(trials.crossings).any(axis=1)).sum())
    return Eigenvalue(name, label, value, low, high, whole, trials.crossings)


START_SPEEDS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)  # rad/s, crossing velocities a reset can place the robot at


def start_up(policy: TilePolicy, noise: Noise, seed: int, speeds: tuple[float, ...] = START_SPEEDS,
             trials: int = 10, within_s: float = 10.0, target: float = 1.0) -> list[float]:
    """For each start speed, the share of `trials` walks (with the robot's noise) that reach a
    crossing within 10 % of `target` within `within_s` of walking: the reset's 10 s, so the
    share of resets to that speed from which the controller walks before the next reset."""
    walker, shares = Walker(Body(), noise=noise), []
    for k, speed in enumerate(speeds):
        reached = 0
        for i in range(trials):
            rng, state, clock = np.random.default_rng([seed, k, i]), State.crossing(speed), 0.0
            while clock < within_s:
                step, state = walker.step(state, policy, FLAT, rng)
                clock += step.duration
                if step.outcome != "crossed":
                    break
                if abs(step.true_roll_velocity - target) <= 0.1 * target:
                    reached += 1
                    break
        shares.append(reached / trials)
    return shares


def fine_axes() -> tuple[Axis, Axis]:
    return Axis(-0.3, 0.3, 41), Axis(-2.0, 2.0, 41)
