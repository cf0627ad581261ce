"""One step of the biped on its rig: the 100 Hz loop from the IMU to the ankle servos.

Each tick reads the IMU (roll and roll rate less the profile's bias), evaluates the trial's
tile policy as the walker does (`TilePolicy.mirrored`), sends the targets through the choke
point and sleeps to the next deadline (time.monotonic, each deadline a whole number of periods
from the step's start, so the loop does not drift); a tick's lateness is how long after its
deadline its targets went out. The step ends at the roll's upward zero
crossing (rolling onto the left foot, as the simulator's step), after `max_step_s` (halted) or
when the roll passes `fall_roll_rad` (fell).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from gaitctl.core.errors import RobotFault

from .rigprofile import BipedProfile
from .rigsafety import AnkleChokePoint
from .tiles import TilePolicy

# The end's crossing counts only once the roll has been this far below zero in the step: a step
# begins at a crossing, and the noise of the reading around it is not the next one.
ARMING_ROLL = 0.01  # rad
# A reading that is not a number holds the last good one for at most this long: at the gait's
# 1 rad/s the roll moves 0.05 rad meanwhile, a third of the ankles' range, with the fall check
# blind. Longer, the IMU is failing, and the step is a fault (the ankles parked).
MAX_BLIND_S = 0.05


@dataclass
class RigStep:
    outcome: str  # "crossed", "halted" or "fell"
    start_roll: float
    start_roll_velocity: float
    roll: float  # at the step's last tick
    roll_velocity: float
    duration: float
    tiles: list[int]
    ticks: int
    lateness_ms: list[float] = field(default_factory=list)
    targets: list[list[int]] = field(default_factory=list)  # every tick's targets, in ANKLES order
    readings: list[tuple[float, float, float]] = field(default_factory=list)  # (t, roll, rate)

    def late(self, late_tick_ms: float) -> list[float]:
        return [x for x in self.lateness_ms if x > late_tick_ms]

    def lateness_summary(self, late_tick_ms: float) -> dict:
        late = self.late(late_tick_ms)
        values = np.asarray(self.lateness_ms or [0.0])
        return {"late_ticks": len(late), "max_late_ms": float(values.max()),
                "tick_lateness_ms": {f"p{q}": float(np.percentile(values, q)) for q in (50, 90, 99)}}


class ImuReading:
    """The IMU's roll and rate in the profile's frame: its sign applied, its bias taken off."""

    def __init__(self, imu, profile: BipedProfile):
        self.imu, self.sign, self.bias = imu, profile.imu.sign, profile.imu.bias

    def read(self) -> tuple[float, float, float]:
        t, roll, rate = self.imu.read()
        return t, self.sign * roll - self.bias.roll_rad, self.sign * rate - self.bias.roll_rate_rad_s


def walk_step(imu: ImuReading, servos, choke: AnkleChokePoint, policy: TilePolicy, profile: BipedProfile,
              stopping=lambda: False) -> RigStep:
    """Run `policy` for one step; `stopping()` true ends it early as halted (an e-stop)."""
    limits = profile.limits
    period = 1.0 / limits.control_hz
    commands = policy.mirrored(limits.roll_rad)
    tiles: set[int] = set()
    start = time.monotonic()
    _, roll, rate = imu.read()
    step = RigStep("halted", roll, rate, roll, rate, 0.0, [], 0)
    previous, good = (roll if math.isfinite(roll) else 0.0), start  # blind from the start at worst
    armed = roll < -ARMING_ROLL
    tick = 0
    while True:
        due = start + tick * period
        t, roll, rate = imu.read()
        step.readings.append((t, roll, rate))
        step.roll, step.roll_velocity, step.ticks = roll, rate, tick + 1
        if math.isfinite(roll) and math.isfinite(rate):
            good = time.monotonic()
        elif time.monotonic() - good > MAX_BLIND_S:
            raise RobotFault(f"the IMU gave no roll that is a number for {MAX_BLIND_S * 1000:g} ms (its last "
                             f"reading: roll {roll}, rate {rate}); the ankles are parked")
        else:
            roll, rate = previous, 0.0  # a reading that is not a number holds the last one
        if abs(roll) > limits.fall_roll_rad:
            step.outcome = "fell"
            break
        armed = armed or roll < -ARMING_ROLL
        if armed and previous < 0.0 <= roll and rate > 0.0:
            step.outcome = "crossed"
            break
        if time.monotonic() - start >= limits.max_step_s or stopping():
            break
        u_right, k_right, u_left, k_left = commands(roll, rate)
        tiles.update(k for k in (k_right, k_left) if k >= 0)
        targets = choke.walking(u_left, u_right)
        servos.write(targets)
        # a tick's lateness: its targets went out this long after its deadline
        step.lateness_ms.append(max(0.0, (time.monotonic() - due) * 1000.0))
        step.targets.append(targets)
        previous = roll
        tick += 1
        next_due = start + tick * period
        now = time.monotonic()
        if now < next_due:
            time.sleep(next_due - now)
        elif now - next_due > period:  # a whole period lost: count it late, do not race to catch up
            skipped = int((now - next_due) / period)
            tick += skipped
    step.duration = time.monotonic() - start
    step.tiles = sorted(tiles)
    return step
