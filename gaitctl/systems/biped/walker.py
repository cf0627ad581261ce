"""One step on the return map: from one crossing of theta_roll = 0 (rolling onto the left
foot) to the next, with the ankle policy evaluated at 100 Hz on a noisy state estimate.

Integration is hand-rolled: classical RK4 on (phi, phi') at the control period, the ankle
servos propagated in closed form within it, and every event (touch-down, crossing, fall)
located by bisection on a re-integrated partial step. scipy's solve_ivp with event functions
does the same job but costs ~0.15 ms per call (three event functions) and a step needs 125 of them (one per control
period, since the command changes); this loop takes ~2 ms for the whole step (benchmarks/README.md),
and `tests/test_biped.py` checks its RK4 step against solve_ivp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .model import G_EARTH, Body, Plant, Terrain
from .servo import Servo
from .tiles import TilePolicy

CONTROL_PERIOD = 0.01  # s, the paper's 100 Hz controller
MAX_STEP_S = 4.0  # a step that does not reach the next crossing in this long has halted
FALL_ROLL = 0.35  # rad, the centre of mass passes the outer edge of the foot
REST_SPEED = 0.03  # rad/s: a touch-down slower than this leaves both feet on the ground
_SEARCHES = 8
_UNARMED_DEPTH = 0.0002
_DOUBLE_GAP = 1e-4  # m: a still walker whose swing foot is this close to its foothold stands on both feet
_CONTACTS_MEET = 1e-4  # m: two feet whose contacts are this close stand on one line
_EVENTS = ("touchdown", "crossing", "fall")


@dataclass(frozen=True)
class Noise:
    """Disturbances D(t) (a roll torque, held for a control period) and state estimation."""

    torque: float = 0.05  # N m, standard deviation
    roll: float = 0.005  # rad, estimate of theta_roll
    roll_velocity: float = 0.05  # rad/s, estimate of its rate (gyro)


@dataclass(frozen=True)
class StepDraws:
    """One step's random draws, in the order both models take them from the run's stream: per
    control tick the roll and rate estimate errors and the disturbance torque, the estimate's
    errors at the step's end, then the four footholds' heights."""

    roll: list[float]
    rate: list[float]
    torques: list[float]
    end: tuple[float, float]
    bumps: np.ndarray  # m

    @classmethod
    def take(cls, noise: Noise, terrain, ticks: int, rng: np.random.Generator) -> StepDraws:
        draws = rng.standard_normal((4, ticks))
        return cls((noise.roll * draws[0]).tolist(), (noise.roll_velocity * draws[1]).tolist(),
                   (noise.torque * draws[2]).tolist(), (noise.roll * draws[3, 0], noise.roll_velocity * draws[3, 1]),
                   rng.standard_normal(4) * terrain.bumps_mm / 1000.0)


def ankle_commands(commands, roll: float, rate: float, tiles: set[int]) -> tuple[float, float]:
    """The left and right ankles' commands of a mirrored policy (`TilePolicy.mirrored`) at the
    estimate (roll, rate), noting the policy tiles it used in `tiles`."""
    u_right, k_right, u_left, k_left = commands(roll, rate)
    if k_right >= 0:
        tiles.add(k_right)
    if k_left >= 0:
        tiles.add(k_left)
    return u_left, u_right


@dataclass
class State:
    """The walker at the start of a step: which foot is down, the stance foot's roll and
    rate, and each ankle's (angle, rate), stance first. Exactly what a resumed run restores."""

    side: int = 1
    phi: float = 0.0
    dphi: float = 0.0
    ankles: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])
    foothold: float = 0.0  # height of the next foothold above the stance ground (m)
    lift: float = 0.0  # the swing foot's highest lift since it left the ground (m)
    ground: float = 0.0  # height of the stance foothold above the level floor (m)
    air: float = 0.0  # s: how long the swing foot has been off the ground since it left it
    # the 3-D model's exact state (walker3d.py: MuJoCo's, then its own); None: placed from the above
    physics: list[float] | None = None

    def as_list(self) -> list[float]:
        return [float(self.side), self.phi, self.dphi, *self.ankles, self.foothold, self.lift, self.ground, self.air,
                *(self.physics or ())]

    @classmethod
    def from_list(cls, values) -> State:
        ground = values[9] if len(values) > 9 else 0.0  # logs written before the floor was tracked
        air = values[10] if len(values) > 10 else 0.0  # logs written before the airtime was tracked
        physics = list(values[11:]) if len(values) > 11 else None
        return cls(int(values[0]), values[1], values[2], list(values[3:7]), values[7], values[8], ground, air, physics)

    @classmethod
    def crossing(cls, roll_velocity: float) -> State:
        """Both feet down at theta_roll = 0, rolling onto the left foot."""
        return cls(1, 0.0, roll_velocity)

    @classmethod
    def standing(cls) -> State:
        """Standing still on both feet: at rest, the ankles at 0, both contact points on the
        ground at theta_roll = 0 (the walker holds it in double support until the ankles
        unload a foot)."""
        return cls(1, 0.0, 0.0)


@dataclass
class Step:
    outcome: str  # "crossed", "halted" or "fell"
    roll: float  # the estimate x^(n+1) at the step's end
    roll_velocity: float
    true_roll_velocity: float
    duration: float
    clearance: float  # m: the lower of the two swing feet's highest lift
    tiles: list[int]
    touchdowns: int
    airtime: float = 0.0  # s: the lower of the last two swings' times off the ground (as clearance)
    advance: float = 0.0  # m: how far ahead of the stance foot the last swing foot landed (sagittal)
    friction_demand: float | None = None  # max |F_t|/N at the stance foot over the step's ticks
    min_normal: float | None = None  # N: the lowest total normal force on the ground over the step
    max_ankle_torque: float | None = None  # N m: the largest ankle torque the servos exerted
    slips: int | None = None  # ticks on which the stance foot slid (tangential speed above a stated 5 mm/s)
    trajectory: list[tuple[float, float]] | None = None


class Walker:
    def __init__(self, body: Body, servo: Servo = Servo(), noise: Noise = Noise()):
        self.body, self.servo, self.noise = body, servo, noise
        self._plants: dict[Terrain, Plant] = {}

    def step(self, state: State, policy: TilePolicy, terrain: Terrain, rng: np.random.Generator,
             record: bool = False) -> tuple[Step, State]:
        """Walk one step from `state`; returns the step and the state it ends in."""
        plant = self._plants.get(terrain) or self._plants.setdefault(terrain, Plant(self.body, terrain))
        ticks = int(MAX_STEP_S / CONTROL_PERIOD)
        draws = StepDraws.take(self.noise, terrain, ticks, rng)
        s = _Integration(plant, self.servo, state, terrain, draws.bumps)
        commands = policy.mirrored(self.servo.limit)
        tiles: set[int] = set()
        trajectory = [] if record else None
        for tick in range(ticks):
            side, ankles = s.side, s.ankles
            roll, rate = side * (s.phi + ankles[0]), side * (s.dphi + ankles[1])
            u_left, u_right = ankle_commands(commands, roll + draws.roll[tick], rate + draws.rate[tick], tiles)
            if trajectory is not None:
                trajectory.append((s.time, roll))
            outcome = s.advance(CONTROL_PERIOD, u_left, u_right, draws.torques[tick])
            if outcome:
                break
        else:
            outcome = "halted"
        if outcome == "halted":
            s.rest()
        # A step that halted ends standing still (both feet down: the ankles move the feet, not
        # the body, so its roll is 0) and one that fell ends on the ground: neither returns to
        # the map with a roll velocity, so it is 0, not the ankle servo's rate at that instant.
        roll = s.roll()[0] if outcome != "halted" else 0.0
        rate = s.roll()[1] if outcome == "crossed" else 0.0
        end = State(s.side, s.phi, s.dphi, list(s.ankles), s.foothold, s.lift, s.ground, s.air)
        estimate = (roll + draws.end[0], rate + draws.end[1])
        return Step(outcome, estimate[0], estimate[1], rate, s.time, s.clearance(outcome), sorted(tiles),
                    s.touchdowns, s.airtime(outcome), s.advanced, trajectory=trajectory), end


class _Integration:
    """The continuous state during one step, advanced a control period at a time. The ankles
    are one tuple (stance angle, rate, swing angle, rate), so a snapshot copies nothing."""

    def __init__(self, plant: Plant, servo: Servo, state: State, terrain: Terrain, bumps: np.ndarray):
        self.plant, self.servo, self.terrain, self.bumps = plant, servo, terrain, bumps
        self.side, self.phi, self.dphi = state.side, state.phi, state.dphi
        self.ankles = tuple(state.ankles)
        self.foothold, self.ground = state.foothold, state.ground
        self.time = 0.0
        self.touchdowns = 0
        self.lifts: list[float] = []
        self.lift = state.lift
        self.airtimes: list[float] = []  # each landed swing's time off the ground, as `lifts`
        self.air = state.air
        self.advanced = 0.0  # m, the sagittal step of the last touch-down
        self.stepper = {1: plant.stepper(1), -1: plant.stepper(-1)}
        # still, with the swing foot on its foothold: both feet carry the body until the ankles
        # unload one (`_hold`); no crossing counts until the first touch-down after that
        self.double = state.dphi == 0.0 and \
            abs(plant.lift(state.phi, state.ankles[0], state.ankles[2]) - state.foothold) < _DOUBLE_GAP
        self.released = False
        self.torque = 0.0  # the disturbance of the control period under way (`advance` sets it)
        w = servo.natural_frequency
        self._stiffness, self._viscosity = -w * w, 2.0 * servo.damping * w
        # the servo's propagators over half and all of a plain control period
        self._plain = servo.propagator(0.5 * CONTROL_PERIOD), servo.propagator(CONTROL_PERIOD)
        self.margins = self._margins()

    def roll(self) -> tuple[float, float]:
        return self.side * (self.phi + self.ankles[0]), self.side * (self.dphi + self.ankles[1])

    def rest(self) -> None:
        """Standing still on both feet, level ground under the swing foot: the next step
        starts in double support (`_hold`)."""
        self.foothold, self.dphi = 0.0, 0.0
        self.phi = self._on_both_feet(-self.ankles[0], self.ankles[0], self.ankles[2])

    def _on_both_feet(self, phi: float, alpha: float, alpha_swing: float) -> float:
        """The stance foot's roll at which the swing foot touches its foothold, by Newton from
        `phi` (the swing foot's height rises ~2 d per rad of phi near upright)."""
        for _ in range(4):
            phi -= (self.plant.lift(phi, alpha, alpha_swing) - self.foothold) / \
                self.plant.lift_rate(phi, 1.0, alpha, 0.0, alpha_swing, 0.0)
        return phi

    def clearance(self, outcome: str) -> float:
        """The lower of the last two swings' highest lifts. A step that crossed after a single
        touch-down (from both feet down, or with the crossing just before the other foot
        landed) counts the swing still in the air as its second; a step that halted or fell
        with fewer than two touch-downs did not walk."""
        return _last_two(self.lifts, self.lift, outcome)

    def airtime(self, outcome: str) -> float:
        """The lower of the last two swings' times off the ground, counted as `clearance`."""
        return _last_two(self.airtimes, self.air, outcome)

    def advance(self, dt: float, u_left: float, u_right: float, torque: float) -> str | None:
        """Integrate one control period with the left and right ankles commanded to `u_left`,
        `u_right` (each servo keeps its own command through a touch-down within the period);
        the name of the step's end if it ended."""
        self.commands, self.torque = (u_left, u_right), torque
        if self.double:
            self._hold(dt)
            return None
        left = dt
        while left > 1e-12:
            start = (self.side, self.phi, self.dphi, self.ankles, self.lift)
            # the swing foot off its foothold at the sub-step's start (its height kept by the last
            # margins, taken here) or end: the airtime's resolution is the sub-step
            up = self._lift_here > self.foothold
            self._rk4(left)
            after = self._margins()
            before, self.margins = self.margins, after
            event, fraction = self._first_event(start, left, before, after) \
                if before[0] < 0.0 <= after[0] or before[1] < 0.0 <= after[1] or before[2] < 0.0 <= after[2] \
                else (None, 1.0)
            if event is None:
                self.time += left
                self.lift = max(self.lift, self._lift_here)
                if up or self._lift_here > self.foothold:
                    self.air += left
                return None
            self._restore(start)
            self._rk4(left * fraction)
            self.time += left * fraction
            if up:
                self.air += left * fraction
            left -= left * fraction
            ended = self._handle(event)
            self.margins = self._margins()
            if ended:
                return ended
            if event == "touchdown" and start[0] * (start[1] + start[3][0]) < 0.0 <= self.roll()[0] \
                    and self.roll()[1] > 0.0:
                return "crossed"
        return None

    # -- events ----------------------------------------------------------------------------
    def _margins(self) -> tuple[float, float, float]:
        """Touch-down, crossing and fall margins: each event happens where its margin turns
        from negative to non-negative during a sub-step. Keeps the swing foot's height here
        in `_lift_here` for the lift bookkeeping that follows."""
        a = self.ankles
        roll = self.side * (self.phi + a[0])
        lift = self._lift_here = self.plant.lift(self.phi, a[0], a[2])
        # Armed once the swing foot has risen above its landing height; a foot pushed into the
        # ground by its ankle before that lands too, 0.2 mm deep at the latest.
        armed = self.lift - max(self.foothold, 0.0) > 1e-9
        touchdown = self.foothold - lift - (0.0 if armed else _UNARMED_DEPTH)
        return touchdown, roll, abs(roll) - FALL_ROLL

    def _first_event(self, start: tuple, dt: float, before: tuple, after: tuple) -> tuple[str | None, float]:
        """The earliest event whose margin crossed zero during the sub-step of `dt` from
        `start` (None if the only crossing was the roll's on the way back)."""
        rate = self.roll()[1]
        happened = [i for i in range(3) if before[i] < 0.0 <= after[i] and (i != 1 or (rate > 0.0 and not self.released))]
        if not happened:
            return None, 1.0
        end = (self.side, self.phi, self.dphi, self.ankles, self.lift)
        found = {i: self._locate(i, start, dt, before[i], after[i]) for i in happened}
        self._restore(end)
        self.margins = None  # the state moves to the event: margins are taken afresh there
        # a touch-down at the crossing comes first: the section is taken just after it
        first = min(found, key=lambda i: found[i] - (1e-3 if i == 0 else 0.0))
        return _EVENTS[first], found[first]

    def _locate(self, index: int, start: tuple, dt: float, low_value: float, high_value: float) -> float:
        """Where margin `index` reaches zero, by Illinois regula falsi on re-integrated partial
        steps; returns a fraction at or just past the event."""
        low, high = 0.0, 1.0
        for _ in range(_SEARCHES):
            mid = (low * high_value - high * low_value) / (high_value - low_value)
            mid = min(max(mid, low + 1e-6), high - 1e-6)
            self._restore(start)
            self._rk4(dt * mid)
            value = self._margins()[index]
            if value >= 0.0:
                high, high_value = mid, value
                low_value *= 0.5
            else:
                low, low_value = mid, value
                high_value *= 0.5
            if high - low < 1e-4:
                break
        return high

    def _handle(self, event: str) -> str | None:
        if event == "fall":
            return "fell"
        if event == "crossing":
            return "crossed"
        self._note_lift()
        self.lifts.append(self.lift)
        self.airtimes.append(self.air)
        self.released = False
        # the sagittal step is as long as the swing foot's clearance lets it be (scuffing below)
        stride = min(1.0, self.lift / WALKING_LIFT)
        self.advanced = stride * self.plant.body.step_length
        phi, dphi = self.plant.impact(self.phi, self.dphi, *self.ankles, self.foothold)
        self.touchdowns += 1
        if self.terrain.ramp > 0 and stride > 0:
            gain = stride * self.plant.body.sagittal_coupling * self.plant.m * G_EARTH * self.plant.body.step_length * \
                math.sin(self.terrain.ramp)
            dphi = math.copysign(math.sqrt(dphi * dphi + 2.0 * gain / self.plant.roll_inertia()), dphi)
        self.side = -self.side
        self.phi, self.dphi = phi, dphi
        a = self.ankles
        self.ankles = (a[2], a[3], a[0], a[1])
        # each foothold's height above the level floor is its own draw: the next one is
        # measured from the new stance foothold (heights relative to the last foothold would
        # random-walk, the two feet's floors drifting apart by centimetres in a few seconds)
        self.ground += self.foothold
        self.foothold = self.bumps[self.touchdowns % len(self.bumps)] - self.ground
        self.lift, self.air = 0.0, 0.0
        # the old stance foot stays down when it does not rise at least as fast as it would at
        # REST_SPEED with the ankles still (2 d REST_SPEED): the foot's own roll rate is not the
        # test, the servos' rates carry through the impact and dominate it at low amplitude
        if self.plant.lift_rate(phi, dphi, *self.ankles) < 2.0 * self.plant.d * REST_SPEED:
            return "halted"
        return None

    def _hold(self, dt: float) -> None:
        """One control period on both feet: the servos move the ankles, the body follows where
        the two feet on the ground put it (phi solved so that the swing foot stays on its
        foothold), until the ground would have to pull on a foot to hold it (`_normal_forces`):
        that foot lifts, and the walker goes on on the other. The double support is kinematic
        because it lasts only while the walker stands still."""
        plant, (a0, r0, b0, q0) = self.plant, self.ankles
        u_st, u_sw = self.commands if self.side > 0 else self.commands[::-1]
        p00, p01, p10, p11 = self.servo.propagator(dt)
        e, f = a0 - u_st, b0 - u_sw
        a1, r1, b1, q1 = u_st + p00 * e + p01 * r0, p10 * e + p11 * r0, u_sw + p00 * f + p01 * q0, p10 * f + p11 * q0
        k, c = self._stiffness, self._viscosity
        accel_st, accel_sw = k * (a1 - u_st) - c * r1, k * (b1 - u_sw) - c * q1
        phi = self._on_both_feet(self.phi, a1, b1)
        slope = plant.lift_rate(phi, 1.0, a1, 0.0, b1, 0.0)
        rate = -plant.lift_rate(phi, 0.0, a1, r1, b1, q1) / slope
        # the swing foot's height stays put to second order too: its curvature along the motion
        # (a central difference of `lift`) and the ankles' accelerations give phi''
        h, lift = 1e-4, plant.lift
        curvature = (lift(phi + h * rate, a1 + h * r1, b1 + h * q1) - 2.0 * lift(phi, a1, b1)
                     + lift(phi - h * rate, a1 - h * r1, b1 - h * q1)) / (h * h)
        held = -(plant.lift_rate(phi, 0.0, a1, accel_st, b1, accel_sw) + curvature) / slope
        self.phi, self.dphi, self.ankles = phi, rate, (a1, r1, b1, q1)
        self.time += dt
        stance, swing, apart = self._normal_forces(phi, rate, held, a1, r1, accel_st, b1)
        # feet rolled inwards until their contacts meet stand on one line: the body tips onto
        # the foot that carries more
        if swing < 0.0 or (not apart and swing <= stance):
            self.double = False
        elif stance < 0.0 or not apart:
            theta, dtheta = phi + a1, rate + r1
            self.double = False
            self.side, self.phi, self.dphi, self.ankles = -self.side, -(theta + b1), -(dtheta + q1), (b1, q1, a1, r1)
            self.ground += self.foothold
            self.foothold = -self.foothold
        if not self.double:
            self.released = True
            self.lift = plant.lift(self.phi, self.ankles[0], self.ankles[2])
            self.margins = self._margins()

    def _normal_forces(self, phi: float, dphi: float, ddphi: float, alpha: float, dalpha: float, ddalpha: float,
                       alpha_swing: float) -> tuple[float, float, bool]:
        """The ground's normal forces on the stance and the swing foot (N) that move the body as
        the two feet hold it (phi'' = `ddphi`): Newton-Euler of the body, both contacts on the
        ground line, so the tangential forces enter only as their sum. The body's sideways
        acceleration is taken as 0: the held motion's (the stance foot rolling, the other
        sliding) is not the body's, which with both feet down is shared by how each foot slips
        (by symmetry, none under one command to both ankles). Whether the contacts are apart:
        where they meet (the feet rolled inwards) the forces only say which foot carries more."""
        pl = self.plant
        theta, dtheta = phi + alpha, dphi + dalpha
        ct, st = math.cos(theta), math.sin(theta)
        qx, qy = pl.d * ct - pl.H * st, pl.d * st + pl.H * ct
        gx, gy = pl.L * math.sin(phi) + qx, pl.R - pl.L * math.cos(phi) + qy
        vx = -gy * dphi - qy * dalpha
        ay = gx * ddphi + (vx + pl.R * dphi) * dphi + qx * ddalpha - qy * dtheta * dalpha
        tangential = -pl.m * self.side * pl.gx_left
        total = pl.m * (ay - pl.gy)
        contact = pl.swing_lift(phi, alpha, alpha_swing)[1]  # the stance contact is the frame's origin
        moment = pl.I * (ddphi + ddalpha) - gy * tangential - (self.torque - pl.c * dphi)
        swing = (moment + gx * total) / contact if contact > _CONTACTS_MEET else 0.5 * total + moment
        return total - swing, swing, contact > _CONTACTS_MEET

    def _note_lift(self) -> None:
        self.lift = max(self.lift, self.plant.lift(self.phi, self.ankles[0], self.ankles[2]))

    # -- integration -----------------------------------------------------------------------
    def _restore(self, snap: tuple) -> None:
        self.side, self.phi, self.dphi, self.ankles, self.lift = snap

    def _rk4(self, h: float) -> None:
        """One RK4 step of the body, the servos in closed form (the stance ankle's angle, rate
        and acceleration at the start, middle and end of the step)."""
        a0, r0, b0, q0 = self.ankles
        u_st, u_sw = self.commands if self.side > 0 else self.commands[::-1]
        if h == CONTROL_PERIOD:
            half, (p00, p01, p10, p11) = self._plain
        else:
            half, (p00, p01, p10, p11) = self.servo.propagator(0.5 * h), self.servo.propagator(h)
        e = a0 - u_st
        am, rm = u_st + half[0] * e + half[1] * r0, half[2] * e + half[3] * r0
        a1, r1 = u_st + p00 * e + p01 * r0, p10 * e + p11 * r0
        k, c = self._stiffness, self._viscosity
        self.phi, self.dphi = self.stepper[self.side](
            self.phi, self.dphi, h, a0, r0, k * (a0 - u_st) - c * r0, am, rm, k * (am - u_st) - c * rm,
            a1, r1, k * (a1 - u_st) - c * r1, self.torque)
        e = b0 - u_sw
        self.ankles = (a1, r1, u_sw + p00 * e + p01 * q0, p10 * e + p11 * q0)


def _last_two(landed: list[float], current: float, outcome: str) -> float:
    """The lower of the last two swings' values: of a step that crossed after a single
    touch-down the swing still in the air counts as the second; a step that halted or fell with
    fewer than two touch-downs has 0."""
    if outcome == "crossed":
        return min(landed[-2:] if len(landed) >= 2 else landed + [current])
    return min(landed) if len(landed) >= 2 else 0.0


WALKING_LIFT = 0.002  # m: the swing foot clears the ground by 2 mm, enough to swing it forward
