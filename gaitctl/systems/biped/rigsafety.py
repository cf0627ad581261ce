"""The one choke point every ankle command on the biped's rig passes: clamp to the profile's
range, limit the rate per control tick, map to device units (zero, sign, units per radian),
clamp to the servo's min-max. A command that is not a number holds the ankle where it is. A ramp
that starts where the servos were found outside the range (`start_at`) moves inward from there."""

from __future__ import annotations

import math

from .rigprofile import ANKLES, BipedProfile


class AnkleChokePoint:
    def __init__(self, profile: BipedProfile):
        limits = profile.limits
        self.servos = profile.servos.ankles
        self.span = [limits.roll_rad if name.endswith("roll") else limits.pitch_rad for name in ANKLES]
        self.step = limits.rate_rad_s / limits.control_hz  # rad per tick
        self.lean = limits.pitch_lean_rad
        self.current = [0.0, 0.0, 0.0, 0.0]  # rad: where each ankle was last sent
        self.sent: list[int] | None = None  # the device targets of the last tick

    def start_at(self, rad: list[float]) -> None:
        """Where the ankles are now (read back from the servos), so the first tick moves from
        there: an ankle outside the profile's range (turned by hand while limp) is ramped into
        it from where it is, not sent to its edge in one tick. Inside the servo's min-max."""
        current = []
        for r, servo in zip(rad, self.servos):
            low, high = sorted((servo.rad(servo.min), servo.rad(servo.max)))
            current.append(min(max(r, low), high) if math.isfinite(r) else 0.0)
        self.current = current

    def walking(self, left_roll: float, right_roll: float) -> list[int]:
        """A tick of the walk: the roll commands, the pitch servos at the profile's lean."""
        return self.targets([left_roll, self.lean, right_roll, self.lean])

    def targets(self, rad: list[float]) -> list[int]:
        """Device targets, in ANKLES order, for commands in rad: the only way to a target."""
        out = []
        for i, (wanted, servo, span) in enumerate(zip(rad, self.servos, self.span)):
            try:
                wanted = float(wanted)
            except (TypeError, ValueError):
                wanted = math.nan
            if not math.isfinite(wanted):
                wanted = self.current[i]
            wanted = min(max(wanted, -span), span)
            moved = self.current[i] + min(max(wanted - self.current[i], -self.step), self.step)
            self.current[i] = moved
            out.append(int(round(min(max(servo.units(moved), servo.min), servo.max))))
        self.sent = out
        return out

    def jog(self, index: int, units: float) -> list[list[int]]:
        """The ticks of a calibration jog: ankle `index` from its last target to `units` (device
        units: the zero is what the jog finds; inside min-max) at the rate limit, the others held.
        Call after a ramp (`to_zero`) has set every target."""
        if self.sent is None:
            raise RuntimeError("jog before any target was sent: ramp the ankles to zero first")
        servo, held = self.servos[index], list(self.sent)
        goal = int(round(min(max(units, servo.min), servo.max)))
        per_tick = max(1.0, self.step * servo.units_per_rad)
        ticks = max(1, math.ceil(abs(goal - held[index]) / per_tick))
        out = []
        for k in range(1, ticks + 1):
            row = list(held)
            row[index] = int(round(held[index] + (goal - held[index]) * k / ticks))
            out.append(row)
        self.sent = out[-1]
        return out

    def to_pose(self, rad: list[float]) -> list[list[int]]:
        """The ticks that bring the ankles to `rad` at the rate limit, at least one."""
        goal = [min(max(r, -s), s) for r, s in zip(rad, self.span)]
        ticks = [self.targets(goal)]
        while any(abs(c - g) > 1e-12 for c, g in zip(self.current, goal)):
            ticks.append(self.targets(goal))
        return ticks

    def to_zero(self) -> list[list[int]]:
        """Every ankle to zero at the rate limit: the safe state's first half."""
        return self.to_pose([0.0, 0.0, 0.0, 0.0])

    def to_walking_pose(self) -> list[list[int]]:
        """Roll at zero, pitch at the profile's lean: where a step starts from."""
        return self.to_pose([0.0, self.lean, 0.0, self.lean])
