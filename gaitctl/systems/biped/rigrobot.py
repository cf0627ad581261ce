"""The biped on its rig: connect, one step a trial through the 100 Hz loop, the safe state.

The physical robot cannot be placed at a return-map state: every reset is the operator's.
A step that fell or halted parks the rig (ankles to zero, then limp) and raises RobotLost, so
the runner asks the operator to stand the robot up; a reset the simulator would make after a
step that crossed (`reset.every_s` of walking, or too slow with `reset.too_slow`) is asked for
before the next step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gaitctl.core.errors import EXIT_BAD_INPUT, GaitctlError, InputError, RobotFault, RobotLost
from gaitctl.core.trial import Execution, Series

from .rigloop import ImuReading, RigStep, walk_step
from .rigprofile import ANKLES, BipedProfile
from .rigsafety import AnkleChokePoint
from .rigservos import AnkleBus
from .tiles import TilePolicy

STAND_UP = "stand the robot up with its feet level and push it off rolling onto its left foot, then retry"


class RigDeviceError(GaitctlError):
    """A device of the rig is missing, or is not what its profile says: fix the rig or the profile."""

    exit_code = EXIT_BAD_INPUT


def open_imu(profile: BipedProfile):
    from gaitctl.rigs.bno055 import BNO055

    imu = BNO055(profile.imu.port, baud=profile.imu.baud, mode=profile.imu.mode, axis=profile.imu.axis,
                 axis_map=profile.imu.axis_map, read_timeout_s=profile.imu.read_timeout_s)
    imu.open()
    return imu


class RigWalk:
    """The rig side of `Biped`: `biped` keeps the step count and the walking time since the
    last reset, which its `replay` restores on resume."""

    def __init__(self, profile: BipedProfile, biped):
        self.profile, self.biped = profile, biped
        self.servos = AnkleBus(profile)
        self.imu = None
        self.choke = AnkleChokePoint(profile)
        self.pending: str | None = None  # a reset the operator must make before the next step
        self.reset_done: str | None = None  # the reason of the reset the operator just made
        self.parked = True

    def connect(self) -> None:
        try:
            self.servos.open()
            self.imu = open_imu(self.profile)
        except InputError:
            raise
        except GaitctlError as exc:
            raise RigDeviceError(f"{exc} (hardware profile {self.profile.rig}: `gaitctl rig check` says more)") from None
        self.pending = self.biped.walking_reset()

    def execute(self, params: dict[str, Any]) -> Execution:
        try:
            policy = TilePolicy.from_params(params["policy"])
        except ValueError as exc:
            raise RobotFault(f"not a runnable ankle policy: {exc}") from None
        if self.pending:
            reason, self.pending = self.pending, None
            self.biped.since_reset, self.reset_done = 0.0, reason
            self.safe_state()
            raise RobotLost(f"reset ({reason}): {STAND_UP}")
        self._reconnect_if_broken()
        if self.parked:
            self._unpark()
        try:
            step = walk_step(ImuReading(self.imu, self.profile), self.servos, self.choke, policy, self.profile)
        except BaseException:
            # parked mid-step, the robot comes to rest on the floor or its feet: whatever retries
            # this step first has the operator stand it up
            self.pending = "stopped mid-step"
            self.safe_state()
            raise
        return self._finish(step)

    def _finish(self, step: RigStep) -> Execution:
        limits = self.profile.limits
        timing = step.lateness_summary(limits.late_tick_ms)
        late = timing["late_ticks"] > limits.late_ticks_allowed
        lateness = (f"the {limits.control_hz:g} Hz loop was late on {timing['late_ticks']} ticks, worst "
                    f"{timing['max_late_ms']:.1f} ms (more than {limits.late_tick_ms:g} ms late on more than "
                    f"{limits.late_ticks_allowed} ticks)")
        # a fall or a halt first: however late the loop was, the robot is down and only the
        # operator can stand it up (a fault would be retried at once, on a robot on the floor)
        if step.outcome in ("fell", "halted"):
            self.safe_state()
            self.biped.since_reset, self.reset_done = 0.0, step.outcome
            what = (f"the robot fell (roll {step.roll:+.2f} rad, beyond {limits.fall_roll_rad:g})"
                    if step.outcome == "fell" else f"the robot halted (no crossing in {limits.max_step_s:g} s)")
            raise RobotLost(f"{what}{'; ' + lateness if late else ''}: {STAND_UP}")
        if late:
            self.pending = "the loop was late"  # parked mid-walk: the retry starts from the operator's reset
            self.safe_state()
            raise RobotFault(f"{lateness}; the ankles are parked")
        target = self.biped.config.target_roll_velocity
        g = self.biped.crossing_cost(step.roll, step.roll_velocity)
        self.biped.walked(step.duration)
        self.pending = self.biped.reset_reason(step.outcome, step.roll_velocity)
        events = []
        if self.reset_done:
            events.append({"event": "reset", "when": "before", "reason": self.reset_done, "by": "operator"})
            self.reset_done = None
        observations = {
            "roll": step.roll, "roll_velocity": step.roll_velocity, "start_roll": step.start_roll,
            "start_roll_velocity": step.start_roll_velocity, "cost": g, "tiles": step.tiles, "outcome": step.outcome,
            "duration_s": step.duration, "ticks": step.ticks, "target_roll_velocity": target,
            "since_reset_s": self.biped.since_reset, **timing}
        return Execution(truth=-g, observations=observations, events=events, raw=self._raw(step))

    @staticmethod
    def _raw(step: RigStep) -> dict[str, Series]:
        readings = np.asarray(step.readings, dtype=float).reshape(-1, 3)
        t0 = readings[0, 0] if len(readings) else 0.0
        imu = np.column_stack([readings[:, 0] - t0, readings[:, 1:]])
        targets = np.asarray(step.targets, dtype=float).reshape(-1, len(ANKLES))
        tick = np.arange(len(targets), dtype=float)[:, None]
        lateness = np.asarray(step.lateness_ms, dtype=float)[:len(targets), None]
        return {"imu": Series(("t_s", "roll_rad", "roll_rate_rad_s"), imu),
                "ankle_targets": Series(("tick", *ANKLES, "late_ms"), np.hstack([tick, targets, lateness]))}

    # -- arming and the safe state ----------------------------------------------------------
    def _reconnect_if_broken(self) -> None:
        for link in (self.servos.bus, self.imu):
            if getattr(link, "broken", False):
                link.reconnect()
                self.parked = True

    def _unpark(self) -> None:
        """Torque on where the ankles are (the operator may have moved them while they were
        limp), then to the walking pose (the pitch lean) at the rate limit."""
        self.servos.arm()
        self.choke.start_at(self.servos.present_rad())
        self.servos.play(self.choke.to_walking_pose())
        self.parked = False

    def safe_state(self) -> None:
        """Every ankle to zero at the rate limit, then limp; each half tried even if the other failed
        (a parked rig is only limped again)."""
        if self.servos.bus is None:
            return
        failure = None
        # parked already: limp, and a target now would drive a limp ankle again
        if not self.parked and not getattr(self.servos.bus, "broken", False):
            try:
                self.servos.play(self.choke.to_zero())
            except GaitctlError as exc:
                failure = exc
        try:
            self.servos.limp()
        finally:
            self.parked = True
        if failure is not None:
            raise failure

    def close(self) -> None:
        try:
            self.servos.close()
        finally:
            if self.imu is not None:
                self.imu.close()
                self.imu = None
