"""One return-map step of the 3-D model (body3d.py) in MuJoCo: from one crossing of
theta_roll = 0 rolling onto the left foot to the next, the ankle policy at 100 Hz on a noisy
estimate of the body's roll and rate, as `walker.Walker.step` does for the frontal plane.

The body's roll is that of the hip axis (shared by both legs whatever their pitch), leaning
left positive: theta_roll = asin(-a_z) for the axis a. Contacts are read once a control period
(after its physics steps): which soles are down, their forces and the stance sole's slip. The
crossing is located to one physics step by re-running the period it fell in from its start.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from .body3d import SOLES, TIMESTEP, Body3D, calibrated, compiled
from .model import Terrain
from .servo import Servo
from .tiles import TilePolicy
from .walker import CONTROL_PERIOD, MAX_STEP_S, REST_SPEED, Noise, State, Step, StepDraws, ankle_commands

SLIP_SPEED = 0.005  # m/s: a stance sole whose contact point moves faster than this is sliding
_DOWN = 1e-3  # N: a sole carrying less than this is off the ground
_SUPPORT = 0.05  # share of the weight a sole must carry for its friction demand to count
_REST_TICKS = 10  # control periods with both feet down and the roll slower than REST_SPEED: at rest
BOUNCE_S = 0.05  # a foot that leaves the ground this soon after landing bounced: its swing goes on


class Walker3D:
    def __init__(self, body: Body3D | None = None, servo: Servo = Servo(), noise: Noise = Noise(),
                 timestep: float = TIMESTEP):
        self.body = body or calibrated()
        self.servo, self.noise, self.timestep = servo, noise, timestep
        self._sims: dict[Terrain, _Sim] = {}

    def sim(self, terrain: Terrain) -> _Sim:
        sim = self._sims.get(terrain)
        if sim is None:
            sim = self._sims[terrain] = _Sim(self.body, terrain, self.timestep)
        return sim

    def forces(self, sim: _Sim, side: int, torque: float) -> None:
        """Set the period's applied forces: the disturbance D(t) on the body's roll (positive
        leans it onto the stance foot, as in the frontal model) and the floor's rolling
        resistance on each sole that is down."""
        xfrc = sim.data.xfrc_applied
        xfrc[sim.root, 3] = -side * torque
        for i, foot in enumerate(sim.feet):
            xfrc[foot, 3] = -sim.damping * sim.data.cvel[foot, 0] if sim.down[i] else 0.0

    def step(self, state: State, policy: TilePolicy, terrain: Terrain, rng: np.random.Generator,
             record: bool = False) -> tuple[Step, State]:
        """Walk one step from `state`; returns the step and the state it ends in."""
        import mujoco

        sim = self.sim(terrain)
        ticks = int(MAX_STEP_S / CONTROL_PERIOD)
        draws = StepDraws.take(self.noise, terrain, ticks, rng)
        bumps = draws.bumps.tolist()
        sim.start(state)
        m, d = sim.model, sim.data
        commands = policy.mirrored(self.servo.limit)
        speed, substeps = self.body.servo_speed, sim.substeps
        tiles: set[int] = set()
        trajectory = [] if record else None
        w = _Watch(sim, bumps)
        roll, rate = sim.roll()
        outcome = "halted"
        saved = np.empty(sim.state_size)
        for tick in range(ticks):
            side = 1 if roll >= 0.0 else -1
            u_left, u_right = ankle_commands(commands, roll + draws.roll[tick], rate + draws.rate[tick], tiles)
            if trajectory is not None:
                trajectory.append((w.time, roll))
            act = d.act
            d.ctrl[0] = min(max((u_left - act[0]) / CONTROL_PERIOD, -speed), speed)
            d.ctrl[1] = min(max((u_right - act[1]) / CONTROL_PERIOD, -speed), speed)
            self.forces(sim, side, draws.torques[tick])
            mujoco.mj_getState(m, d, saved, sim.spec)
            mujoco.mj_step(m, d, substeps)
            before = roll
            roll, rate = sim.roll()
            if before < 0.0 <= roll and rate > 0.0:
                # the crossing fell in this period: re-run it a physics step at a time to find it
                mujoco.mj_setState(m, d, saved, sim.spec)
                for sub in range(substeps):
                    mujoco.mj_step(m, d)
                    roll, rate = sim.roll()
                    if roll >= 0.0:
                        break
                w.watch(CONTROL_PERIOD * (sub + 1) / substeps)
                outcome = "crossed" if not w.fell else "fell"
                break
            w.watch(CONTROL_PERIOD)
            if w.fell or abs(roll) > math.pi / 2:
                outcome = "fell"
                break
            if w.resting(rate):
                break
        # a step that did not cross returns to the map with no roll velocity (as the frontal model)
        true_rate = rate if outcome == "crossed" else 0.0
        end = sim.state(w)
        estimate = (roll + draws.end[0], true_rate + draws.end[1])
        return Step(outcome, estimate[0], estimate[1], true_rate, w.time, w.lowest(w.lifts, sim.lift, outcome),
                    sorted(tiles), w.touchdowns, airtime=w.lowest(w.airtimes, sim.air, outcome), advance=w.advance,
                    friction_demand=w.friction_demand, min_normal=w.min_normal, max_ankle_torque=w.max_torque,
                    slips=w.slips, trajectory=trajectory), end


class _Sim:
    """One model and its data on one terrain, with the indices the walker reads every period."""

    def __init__(self, body: Body3D, terrain: Terrain, timestep: float):
        import mujoco

        self.body, self.terrain = body, terrain
        lanes = terrain.bumps_mm > 0
        model = compiled(body, terrain, lanes, timestep)
        self.model = copy.copy(model) if lanes else model  # the lanes move: this walker's own copy
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.spec = mujoco.mjtState.mjSTATE_FULLPHYSICS | mujoco.mjtState.mjSTATE_WARMSTART
        self.state_size = mujoco.mj_stateSize(m, self.spec)
        self.substeps = max(1, round(CONTROL_PERIOD / m.opt.timestep))
        self.root = m.body("leg_left").id
        self.feet = [m.body("foot_left").id, m.body("foot_right").id]
        self.soles = [m.geom(s).id for s in SOLES]
        self.lanes = [m.geom("lane_left").id, m.geom("lane_right").id] if lanes else None
        self.floor = set(self.lanes) if lanes else {m.geom("floor").id}
        self.ankles = [m.jnt_qposadr[m.joint("ankle_left").id], m.jnt_qposadr[m.joint("ankle_right").id]]
        self.ankle_rates = [m.jnt_dofadr[m.joint("ankle_left").id], m.jnt_dofadr[m.joint("ankle_right").id]]
        # the sole's bottom: the lower half of the vertices, as body3d lists them
        self.vertices = []
        for g in self.soles:
            start, count = m.mesh_vertadr[m.geom_dataid[g]], m.mesh_vertnum[m.geom_dataid[g]]
            vertices = m.mesh_vert[start:start + count]
            self.vertices.append(vertices[vertices[:, 2] <= np.median(vertices[:, 2])].T.copy())
        self.damping = body.rolling_damping + terrain.rolling_damping
        self.edge = body.edge_roll
        self.down = [True, True]
        self.lane_heights = [0.0, 0.0]
        self.boundary = 0.0  # y of the line between the two lanes
        self._force = np.zeros(6)

    # -- reading the body -------------------------------------------------------------------
    def roll(self) -> tuple[float, float]:
        """The hip axis's roll (leaning left positive) and its rate."""
        d = self.data
        r = d.xmat[self.root]
        ax, ay, az = r[1], r[4], r[7]  # the body's y axis, the hip's, in the world
        w = d.cvel[self.root]  # (angular, linear) in the world frame
        dz = w[0] * ay - w[1] * ax  # (omega x a)_z
        return math.asin(max(-1.0, min(1.0, -az))), -dz / max(1e-9, math.sqrt(ax * ax + ay * ay))

    def foot_roll(self, i: int) -> float:
        """Foot i's roll outward (toward its own side) in the world."""
        r = self.data.xmat[self.feet[i]]
        return (1 if i == 0 else -1) * math.asin(max(-1.0, min(1.0, -r[7])))

    def beyond(self, i: int, point) -> bool:
        """Whether the robot's centre of mass has passed outward of sole i's contact `point`
        (on its outer edge: the robot tips over it)."""
        if point is None:
            return False
        r = self.data.xmat[self.root]
        ax, ay = r[1], r[4]  # the hip axis, pointing left
        norm = math.hypot(ax, ay)
        com = self.data.subtree_com[self.root]
        outward = (1 if i == 0 else -1) * ((com[0] - point[0]) * ax + (com[1] - point[1]) * ay) / norm
        return outward > 0.0

    def lowest(self, i: int) -> tuple[float, float, float]:
        """Sole i's lowest point (x, y, z) in the world."""
        d, g = self.data, self.soles[i]
        r = d.geom_xmat[g].reshape(3, 3)
        v = self.vertices[i]
        k = int(np.argmin(r[2] @ v))
        x, y, z = d.geom_xpos[g] + r @ v[:, k]
        return float(x), float(y), float(z)

    def contacts(self) -> tuple[list[float], list[float], list[np.ndarray], bool]:
        """Each sole's normal and tangential force on the floor, a contact point of each,
        and whether any other part touches the floor."""
        import mujoco

        m, d = self.model, self.data
        normal, tx, ty, point, other = [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [None, None], False
        force, floor, soles = self._force, self.floor, self.soles
        contact = d.contact
        geoms, frames = contact.geom, contact.frame
        for i in range(d.ncon):
            g1, g2 = geoms[i]
            if g1 in floor or g2 in floor:
                g = g2 if g1 in floor else g1
                if g not in soles:
                    other = True
                    continue
                k = 0 if g == soles[0] else 1
                mujoco.mj_contactForce(m, d, i, force)
                if force[0] <= 0.0:
                    continue
                normal[k] += force[0]
                # the contact frame's tangent axes in the world, to add forces of several contacts
                f = frames[i]
                tx[k] += force[1] * f[3] + force[2] * f[6]
                ty[k] += force[1] * f[4] + force[2] * f[7]
                point[k] = contact.pos[i]
        return normal, [math.hypot(tx[0], ty[0]), math.hypot(tx[1], ty[1])], point, other

    def point_speed(self, i: int, point: np.ndarray) -> float:
        """The horizontal speed of sole i's material point at `point` (by hand: np.cross costs
        more than the rest of a control period's bookkeeping)."""
        d = self.data
        body = self.feet[i]
        wx, wy, wz, vx, vy, _ = d.cvel[body]
        # cvel is about the centre of mass of the body's whole tree (mjData.subtree_com)
        cx, cy, cz = d.subtree_com[self.root]
        rx, ry, rz = point[0] - cx, point[1] - cy, point[2] - cz
        return math.hypot(vx + wy * rz - wz * ry, vy + wz * rx - wx * rz)

    # -- the state ----------------------------------------------------------------------------
    def start(self, state: State) -> None:
        import mujoco

        m, d = self.model, self.data
        if state.physics is not None:
            physics = np.asarray(state.physics, dtype=float)
            mujoco.mj_setState(m, d, physics[:self.state_size], self.spec)
            # the walker's own, left and right: the last swing's airborne time and lift, the lane's
            # height, the last contact's x, down (1) or not, time since landing; the lanes' boundary
            extra = [float(x) for x in physics[self.state_size:]]
            self.air, self.lift, self.lane_heights, self.last_x = extra[0:2], extra[2:4], extra[4:6], extra[6:8]
            self.down, self.grounded, self.boundary = [x == 1.0 for x in extra[8:10]], extra[10:12], extra[12]
            self._set_lanes()
            mujoco.mj_forward(m, d)
            return
        self._place(state)

    def _place(self, state: State) -> None:
        """From the frontal-plane values: the body rolled by theta_roll = side (phi + alpha),
        both legs vertical, the ankles at their angles, resting on the lower sole, the whole
        robot turning at the roll rate about that sole's lowest point."""
        import mujoco

        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self.lane_heights, self.boundary = [0.0, 0.0], 0.0
        self._set_lanes()
        side = state.side
        stance, swing = (0, 1) if side > 0 else (1, 0)
        a = state.ankles
        theta = side * (state.phi + a[0])
        rate = side * (state.dphi + a[1])
        d.qpos[3:7] = [math.cos(0.5 * theta), -math.sin(0.5 * theta), 0.0, 0.0]  # lean left: about -x
        d.qpos[self.ankles[stance]], d.qpos[self.ankles[swing]] = a[0], a[2]
        d.act[stance], d.act[swing] = a[0], a[2]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        points = [self.lowest(0), self.lowest(1)]
        d.qpos[2] -= min(points[0][2], points[1][2])  # both feet down at theta = 0: the soles are level there
        contact = np.array([points[stance][0], points[stance][1], 0.0])
        omega = np.array([-rate, 0.0, 0.0])
        origin = d.qpos[:3].copy()
        d.qvel[:3] = np.cross(omega, origin - contact)
        d.qvel[3:6] = _to_body(d.qpos[3:7], omega)  # a free joint's angular velocity is in its body's frame
        d.qvel[self.ankle_rates[stance]], d.qvel[self.ankle_rates[swing]] = a[1], a[3]
        mujoco.mj_forward(m, d)
        self.air = [0.0, 0.0]
        self.lift = [0.0, 0.0]
        self.last_x = [points[0][0], points[1][0]]
        self.down = [True, True]
        self.grounded = [math.inf, math.inf]

    def _set_lanes(self) -> None:
        if self.lanes is not None:
            for lane, height, side in zip(self.lanes, self.lane_heights, (1, -1)):
                self.model.geom_pos[lane, 1] = self.boundary + side * self.model.geom_size[lane, 1]
                self.model.geom_pos[lane, 2] = height - self.model.geom_size[lane, 2]

    def state(self, watch: _Watch) -> State:
        """The frontal-plane values of the end (the stance foot by the roll's sign) with the
        exact physics state."""
        import mujoco

        m, d = self.model, self.data
        physics = np.empty(self.state_size)
        mujoco.mj_getState(m, d, physics, self.spec)
        roll, rate = self.roll()
        side = 1 if roll >= 0.0 else -1
        stance, swing = (0, 1) if side > 0 else (1, 0)
        q, v = d.qpos, d.qvel
        ankles = [float(q[self.ankles[stance]]), float(v[self.ankle_rates[stance]]),
                  float(q[self.ankles[swing]]), float(v[self.ankle_rates[swing]])]
        phi, dphi = side * roll - ankles[0], side * rate - ankles[1]
        grounded = [min(g, 1e3) for g in self.grounded]  # finite: a log is JSON
        extra = [*self.air, *self.lift, *self.lane_heights, *self.last_x, *(float(x) for x in self.down), *grounded,
                 self.boundary]
        return State(side, phi, dphi, ankles, 0.0, max(self.lift), 0.0,
                     physics=[float(x) for x in physics] + [float(x) for x in extra])


def _to_body(quat, omega: np.ndarray) -> np.ndarray:
    """A world-frame angular velocity in the frame of a body with orientation `quat`."""
    import mujoco

    r = np.empty(9)
    mujoco.mju_quat2Mat(r, np.asarray(quat, dtype=float))
    return r.reshape(3, 3).T @ omega


class _Watch:
    """What a step records, period by period: touch-downs, swings, contact forces, falls."""

    def __init__(self, sim: _Sim, bumps: list[float]):
        self.sim, self.bumps = sim, bumps
        self.time = 0.0
        self.touchdowns = 0
        self.lifts: list[float | None] = [None, None]  # each foot's last swing in this step
        self.airtimes: list[float | None] = [None, None]
        self.advance = 0.0
        self.friction_demand = 0.0
        self.min_normal = math.inf
        self.max_torque = 0.0
        self.slips = 0
        self.fell = False
        self._still = 0
        self._pending = [None, None]  # a lane height waiting for its foot to rise above it
        self._bounced = [False, False]
        self._footholds = 0

    def watch(self, dt: float) -> None:
        sim = self.sim
        self.time += dt
        normal, tangent, point, other = sim.contacts()
        weight = _SUPPORT * sim.body.mass * 9.81
        self.min_normal = min(self.min_normal, normal[0] + normal[1])
        self.max_torque = max(self.max_torque, float(np.max(np.abs(sim.data.actuator_force))))
        if other:
            self.fell = True
        stance = 0 if normal[0] >= normal[1] else 1
        for i in (0, 1):
            down = normal[i] > _DOWN
            if down and normal[i] > weight:
                self.friction_demand = max(self.friction_demand, tangent[i] / normal[i])
            if down and sim.foot_roll(i) > sim.edge and sim.beyond(i, point[i]):
                self.fell = True
            if sim.down[i] and not down:
                if sim.grounded[i] < BOUNCE_S:
                    self._bounced[i] = True
                else:
                    sim.air[i], sim.lift[i] = 0.0, 0.0
                    self._next_lane(i)
            if not down:
                sim.air[i] += dt
                height = sim.lowest(i)[2]
                sim.lift[i] = max(sim.lift[i], height - sim.lane_heights[i])
                self._raise_lane(i, height)
            elif not sim.down[i]:
                if not self._bounced[i]:
                    self.touchdowns += 1
                    x = point[i][0] if point[i] is not None else sim.lowest(i)[0]
                    self.advance = x - sim.last_x[1 - i]
                self._bounced[i] = False
                self.airtimes[i], self.lifts[i] = sim.air[i], sim.lift[i]
                sim.grounded[i] = 0.0
            else:
                sim.grounded[i] += dt
            if down:
                sim.last_x[i] = point[i][0] if point[i] is not None else sim.last_x[i]
            sim.down[i] = down
        if normal[stance] > weight and point[stance] is not None and \
                sim.point_speed(stance, point[stance]) > SLIP_SPEED:
            self.slips += 1

    def _next_lane(self, i: int) -> None:
        """Each foothold's height above the level floor is its own draw, as in the frontal model;
        the line between the lanes follows the robot, midway between its soles, so each sole
        stays on its own lane as the robot drifts sideways."""
        sim = self.sim
        if sim.lanes is not None:
            self._pending[i] = self.bumps[self._footholds % len(self.bumps)]
            self._footholds += 1
            xpos = sim.data.geom_xpos
            sim.boundary = 0.5 * float(xpos[sim.soles[0], 1] + xpos[sim.soles[1], 1])
            sim._set_lanes()

    def _raise_lane(self, i: int, height: float) -> None:
        """Move the lane under airborne foot i to its next height once the foot is above it."""
        target = self._pending[i]
        if target is not None and height > target + 0.0005:
            self.sim.lane_heights[i] = target
            self.sim._set_lanes()
            self._pending[i] = None

    def resting(self, rate: float) -> bool:
        sim = self.sim
        self._still = self._still + 1 if all(sim.down) and abs(rate) < REST_SPEED else 0
        return self._still >= _REST_TICKS

    def lowest(self, last: list[float | None], current: list[float], outcome: str) -> float:
        """The lower of the two feet's last swings (clearance, airtime), counted as the frontal
        model counts its clearance: in a step that crossed, a foot still in the air counts the
        swing under way; a foot that did not swing in the step did not walk (0)."""
        if outcome == "crossed":
            return min(v if v is not None else 0.0 if self.sim.down[i] else current[i] for i, v in enumerate(last))
        return min(v if v is not None else 0.0 for v in last)
