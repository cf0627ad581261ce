"""What the biped report computes from runs: per-run learning statistics against the paper's
acceptance (walking within 100 steps, crossing velocity by step 1,000), the walking step that
acceptance counts, and the return-map eigenvalues of the passive walker, the hand-designed
feedback and a learned policy, each from many trials started at random return-map states
(deterministic seeds: a pure function of the log).

Every function that walks takes the walker to use: any object with `.step(state, policy,
terrain, rng, record=False) -> (Step, State)` and `.noise` (the frontal `Walker` or another
model's)."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from .model import FLAT, Body, Terrain
from .returnmap import Trials, bootstrap, fixed_point, slope
from .tiles import Axis, TilePolicy, passive
from .walker import WALKING_LIFT, Noise, State, Walker

PASSIVE_RAMP = 0.027  # rad, the paper's passive-walking measurement
TRIALS, CROSSINGS = 40, 25  # random starts per controller, crossings walked from each
CLEARANCE_BY, VELOCITY_BY = 100, 1000
EVALUATION_SEEDS = (0, 1, 2, 3, 4)  # the eigenvalue fit's evaluation seeds, whose spread the report shows

# A walking step (`walking_step`), chosen from the model before any learned result was seen:
# the swing off the ground for three quarters of the passive gait's swing time, landing a step
# forward, and clearing 2 mm, the lift at which the sagittal swing takes its full 6.5 cm step.
AIRTIME_SHARE = 0.75
WALKING_LIFT_MM = 1000.0 * WALKING_LIFT
PASSIVE_SETTLE, PASSIVE_MEAN = 30, 10  # passive steps walked to the limit cycle, and averaged over there


def quiet(walker):
    """The same walker with no disturbance and exact state estimates."""
    still = copy.copy(walker)
    still.noise = Noise(0.0, 0.0, 0.0)
    return still


def passive_swing_s(walker) -> float:
    """The passive gait's swing time (s): w = 0, noise-free, down the passive ramp, the mean
    airtime of the last `PASSIVE_MEAN` of `PASSIVE_SETTLE` steps from the desired crossing."""
    still, state, rng, airtimes = quiet(walker), State.crossing(1.0), np.random.default_rng(0), []
    for _ in range(PASSIVE_SETTLE):
        step, state = still.step(state, passive(), Terrain(ramp=PASSIVE_RAMP), rng)
        if step.outcome != "crossed":
            raise ValueError(f"the passive walker {step.outcome} down the {PASSIVE_RAMP} rad ramp: no passive gait")
        airtimes.append(step.airtime)
    return float(np.mean(airtimes[-PASSIVE_MEAN:]))


@lru_cache(maxsize=1)
def _frontal_swing_s() -> float:
    return passive_swing_s(Walker(Body()))


def walking_step(observations: dict[str, Any], airtime_share: float = AIRTIME_SHARE,
                 lift_mm: float = WALKING_LIFT_MM, swing_s: float | None = None) -> bool | None:
    """Whether a logged step walked: it crossed, its swings were off the ground for at least
    `airtime_share` of the passive gait's swing time `swing_s` (the frontal model's when
    None), its last swing landed ahead of the stance foot, and its swings cleared `lift_mm`
    (each the lower of the step's last two swings). None for a log written before the airtime
    was measured, which says neither."""
    if observations.get("airtime_s") is None or observations.get("advance_mm") is None:
        return None
    swing = _frontal_swing_s() if swing_s is None else swing_s
    return (observations["outcome"] == "crossed" and observations["airtime_s"] >= airtime_share * swing
            and observations["advance_mm"] > 0.0 and observations["clearance_mm"] >= lift_mm)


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
    steps: tuple[dict[str, Any], ...] = ()  # each step's observations `walking_step` reads
    swing_s: float | None = None  # the passive swing time of the run's model (None: the frontal model's)

    def walks(self, airtime_share: float = AIRTIME_SHARE, lift_mm: float = WALKING_LIFT_MM) -> list[bool | None]:
        return [walking_step(o, airtime_share, lift_mm, self.swing_s) for o in self.steps]

    def walking_share(self, first: int, last: int, airtime_share: float = AIRTIME_SHARE,
                      lift_mm: float = WALKING_LIFT_MM) -> float:
        """Share of steps first+1 .. last that walked (`walking_step`); NaN for none, or for a
        log that does not say (written before the airtime was measured)."""
        part = self.walks(airtime_share, lift_mm)[first:last]
        return float("nan") if not part or None in part else float(np.mean(part))

    def velocity_at(self, step: int, window: int = 100) -> float:
        """Median crossing roll velocity over the `window` steps up to `step`."""
        part = self.velocities[max(0, step - window):step]
        return float(np.median(part)) if len(part) else float("nan")

    def clears_by(self, step: int = CLEARANCE_BY) -> bool | None:
        """Whether 90 % of steps step/2+1 .. step walked; None for a run shorter than `step`,
        which neither meets nor misses it, or whose log does not say."""
        share = self.walking_share(step // 2, step) if len(self.costs) >= step else float("nan")
        return None if math.isnan(share) else share >= 0.9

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


def eigenvalue(name: str, policy: TilePolicy, terrain: Terrain, walker, seed: int, label: str,
               trials: int = TRIALS, crossings: int = CROSSINGS) -> Eigenvalue:
    """The largest (here the only) eigenvalue of the return map, fitted over `trials` random
    starts of `crossings` steps, each trial's equilibrium its mean over its last 10 crossings."""
    trials = Trials.run(walker, policy, terrain, starts(seed, trials), crossings, seed)
    value, low, high = bootstrap(trials.crossings, seed=seed, tail=min(10, crossings // 2))
    whole = int((~np.isnan(trials.crossings).any(axis=1)).sum())
    return Eigenvalue(name, label, value, low, high, whole, trials.crossings)


@dataclass(frozen=True)
class Spread:
    """One controller's least-squares eigenvalue at each evaluation seed (each its own random
    starts, disturbances and estimates), and the noise-free return map's local slope at its
    fixed point beside it. The fit regresses on estimated crossings, so the estimate's noise
    biases it towards 0 (errors in the regressor); the slope has no noise to bias it."""

    controller: str
    terrain: str
    fits: tuple[Eigenvalue, ...]
    fixed_point: float | None  # rad/s, of the noise-free map
    slope: float | None  # d x(n+1) / d x(n) there, by central differences over +-SLOPE_STEPS[0]
    wide_slope: float | None = None  # the same over +-SLOPE_STEPS[1]: where the map is not smooth they differ

    @property
    def values(self) -> np.ndarray:
        return np.array([f.value for f in self.fits])

    @property
    def median(self) -> float:
        values = self.values
        return float("nan") if np.isnan(values).all() else float(np.nanmedian(values))


def eigenvalue_spread(name: str, policy: TilePolicy, terrain: Terrain, walker, label: str,
                      seeds: tuple[int, ...] = EVALUATION_SEEDS, trials: int = TRIALS,
                      crossings: int = CROSSINGS) -> Spread:
    """The eigenvalue fitted at each of `seeds`, and the noise-free local slope."""
    fits = tuple(eigenvalue(name, policy, terrain, walker, seed, label, trials, crossings) for seed in seeds)
    point, local = noise_free_slope(walker, policy, terrain)
    wide = noise_free_slope(walker, policy, terrain, SLOPE_STEPS[1], point)[1] if point is not None else None
    return Spread(name, label, fits, point, local, wide)


SLOPE_STEPS = (0.02, 0.1)  # rad/s, the central differences' half-widths: the local slope and a wider secant


def noise_free_slope(walker, policy: TilePolicy, terrain: Terrain, h: float = SLOPE_STEPS[0],
                     at: float | None = None) -> tuple[float | None, float | None]:
    """The noise-free return map's lowest stable fixed point (or `at`) and its derivative
    there by central differences over +-h, or (None, None) without one."""
    still = quiet(walker)
    point = fixed_point(still, policy, terrain) if at is None else at
    return (point, slope(still, policy, terrain, point, h)) if point is not None else (None, None)


START_SPEEDS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)  # rad/s, crossing velocities a reset can place the robot at


def start_up(policy: TilePolicy, walker, seed: int, speeds: tuple[float, ...] = START_SPEEDS,
             trials: int = 10, within_s: float = 10.0, target: float = 1.0) -> list[float]:
    """For each start speed, the share of `trials` walks (with the walker's noise) that reach a
    crossing within 10 % of `target` within `within_s` of walking: the reset's 10 s, so the
    share of resets to that speed from which the controller walks before the next reset."""
    shares = []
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


STANDING_STEPS = 20  # Fig. 3: steps walked from standing still on both feet


@dataclass(frozen=True)
class Standing:
    """A walk of `STANDING_STEPS` steps (or until it fell) from standing still on both feet,
    with the walker's noise; a halt stands still again and the walk goes on from there."""

    controller: str
    trajectory: list[tuple[float, float]]  # (time, theta_roll)
    walks: list[bool]  # each step's `walking_step`
    fell_at: float | None  # s, when it fell, if it did

    @property
    def first_walking(self) -> int | None:
        """The first step (from 1) that walked, or None."""
        return self.walks.index(True) + 1 if True in self.walks else None


def from_standing(name: str, policy: TilePolicy, walker, steps: int = STANDING_STEPS, seed: int = 0,
                  swing_s: float | None = None) -> Standing:
    """Fig. 3: `steps` steps from `State.standing()` (the trajectory ends where a fall does)."""
    state, rng, trajectory, walks, clock = State.standing(), np.random.default_rng(seed), [], [], 0.0
    for _ in range(steps):
        step, state = walker.step(state, policy, FLAT, rng, record=True)
        trajectory += [(clock + t, roll) for t, roll in step.trajectory]
        clock += step.duration
        walks.append(bool(walking_step({"outcome": step.outcome, "airtime_s": step.airtime,
                                        "advance_mm": 1000.0 * step.advance, "clearance_mm": 1000.0 * step.clearance},
                                       swing_s=swing_s)))
        if step.outcome == "fell":
            return Standing(name, trajectory, walks, clock)
    return Standing(name, trajectory, walks, None)
