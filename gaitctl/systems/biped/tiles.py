"""Non-overlapping tile coding: the ankle policy over (roll, roll velocity) and the value
estimate over roll velocity. A state outside a tiling's range activates no tile."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence


@dataclass(frozen=True)
class Axis:
    low: float
    high: float
    tiles: int

    def index(self, x: float) -> int:
        """The tile holding x, or -1 outside [low, high]."""
        if not self.low <= x <= self.high:
            return -1
        return min(int((x - self.low) / (self.high - self.low) * self.tiles), self.tiles - 1)

    def centres(self) -> list[float]:
        width = (self.high - self.low) / self.tiles
        return [self.low + (i + 0.5) * width for i in range(self.tiles)]

    def as_dict(self) -> dict[str, Any]:
        return {"low": self.low, "high": self.high, "tiles": self.tiles}


@dataclass(frozen=True)
class TilePolicy:
    """u = sum_i w_i phi_i(roll, roll velocity): tile (i, j) is roll tile i, velocity tile j,
    weight index i * velocity.tiles + j."""

    roll: Axis
    velocity: Axis
    weights: Sequence[float]

    @property
    def size(self) -> int:
        return self.roll.tiles * self.velocity.tiles

    def tile(self, roll: float, velocity: float) -> int:
        i, j = self.roll.index(roll), self.velocity.index(velocity)
        return -1 if i < 0 or j < 0 else i * self.velocity.tiles + j

    def command(self, roll: float, velocity: float) -> tuple[float, int]:
        k = self.tile(roll, velocity)
        return (self.weights[k], k) if k >= 0 else (0.0, -1)

    def mirrored(self, limit: float):
        """The walker's per-tick query as one closure with the tilings' numbers bound (it runs
        at every control tick): for a state (roll, rate) the right ankle's command at (roll,
        rate) and the left's at its mirror image (-roll, -rate), each clipped to +-limit, and
        the tile each used (-1 for none)."""
        r_low, r_high, r_tiles = self.roll.low, self.roll.high, self.roll.tiles
        v_low, v_high, v_tiles = self.velocity.low, self.velocity.high, self.velocity.tiles
        r_span, v_span = r_high - r_low, v_high - v_low
        weights = self._clipped(limit)

        def commands(roll: float, rate: float) -> tuple[float, int, float, int]:
            if r_low <= roll <= r_high and v_low <= rate <= v_high:
                right = min(int((roll - r_low) / r_span * r_tiles), r_tiles - 1) * v_tiles + \
                    min(int((rate - v_low) / v_span * v_tiles), v_tiles - 1)
                u_right = weights[right]
            else:
                right, u_right = -1, 0.0
            roll, rate = -roll, -rate
            if r_low <= roll <= r_high and v_low <= rate <= v_high:
                left = min(int((roll - r_low) / r_span * r_tiles), r_tiles - 1) * v_tiles + \
                    min(int((rate - v_low) / v_span * v_tiles), v_tiles - 1)
                return u_right, right, weights[left], left
            return u_right, right, 0.0, -1

        return commands

    def _clipped(self, limit: float) -> list[float]:
        """The weights clipped to +-limit, kept on the policy: analyses walk one policy for
        thousands of steps, and a 161 x 161 law has 25,921 weights to clip."""
        kept = self.__dict__.get("_clipped_weights")
        if kept is None or kept[0] != limit:
            kept = (limit, [min(max(float(w), -limit), limit) for w in self.weights])
            object.__setattr__(self, "_clipped_weights", kept)  # a cache, not state: frozen stays true
        return kept[1]

    def as_params(self) -> dict[str, Any]:
        return {"roll": self.roll.as_dict(), "roll_velocity": self.velocity.as_dict(), "weights": list(self.weights)}

    @classmethod
    def from_params(cls, value: Any) -> TilePolicy:
        """The policy a trial's `policy` parameter describes; ValueError when it is malformed."""
        try:
            roll, velocity = Axis(**value["roll"]), Axis(**value["roll_velocity"])
            weights = [float(w) for w in value["weights"]]
        except (KeyError, TypeError) as exc:
            raise ValueError(f"a policy needs roll, roll_velocity and weights: {exc}") from None
        if len(weights) != roll.tiles * velocity.tiles:
            raise ValueError(f"{len(weights)} weights for {roll.tiles} x {velocity.tiles} tiles")
        return cls(roll, velocity, weights)

    @classmethod
    def of(cls, law, roll: Axis, velocity: Axis) -> TilePolicy:
        """A law u(roll, velocity) sampled at the tile centres."""
        return cls(roll, velocity, [law(r, v) for r in roll.centres() for v in velocity.centres()])


ZERO_ROLL = Axis(-0.3, 0.3, 5)
ZERO_VELOCITY = Axis(-2.0, 2.0, 7)


def passive() -> TilePolicy:
    """w = 0: the ankles hold their zero position and the robot is the passive walker."""
    return TilePolicy(ZERO_ROLL, ZERO_VELOCITY, [0.0] * (ZERO_ROLL.tiles * ZERO_VELOCITY.tiles))
