"""The soft arm on its pressure rig: the CPG's commands played in real time.

Each sample of the commands the robot plans (robot.SoftArm.plan, shared with the simulator)
passes `PressureSafety` (the host's one choke point: [0, max_kpa], the slew limit) and goes to
the driver at `limits.rate_hz`; the measured pressures are read back in the same tick. Logged
per sample: the wall-clock send time (the mocap samples' clock, so the tracker's `tips` and
the commands align), the CPG phase, the six setpoints as sent, the round trip of command and
read (`commands`: t, phase, u1..u6, delay_s), and the measured pressures less the sensors'
offsets (`pressures`: t, p1..p6), both in chamber order. A command sent more than `late_ms`
after its time is late; more than `max_late` in one execution is a RobotFault, the chambers
vented first.

Between trials the arm runs on: the setpoints go to 0 kPa and stay armed, and a keep-alive
measures the pressures (a request of its own) three times within the device's
communication-loss timeout (the regulators' watchdog_ms, the valve board's host deadline), so
it vents only when the host is gone. The safe state is the driver's vent (confirmed); a broken
link is opened again, which vents, or it is an error naming the device.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from gaitctl.core.background import Background
from gaitctl.core.errors import GaitctlError, RobotFault
from gaitctl.core.trial import Execution
from gaitctl.rigs.pressure import PressureSafety

from . import cpg
from .rigprofile import SoftArmProfile

_KEEPALIVE_S = 0.05  # a device without a communication-loss timeout is polled this often between trials


def driver_needs(profile: SoftArmProfile) -> tuple:
    if profile.driver == "modbus":
        from gaitctl.rigs.modbus_regulators import PYMODBUS

        return (PYMODBUS,)
    return ()


class KeepAlive(Background):
    """Measures the pressures between trials so the devices hear the host; paused while a trial plays."""

    def __init__(self, driver, period_s: float):
        super().__init__()
        self.driver, self.period_s = driver, period_s
        self.paused = threading.Event()

    def work(self) -> None:
        while not self.stopping.wait(self.period_s):
            if self.paused.is_set() or self.driver.broken:
                continue
            try:
                self.driver.measure()
            except GaitctlError:
                pass  # the driver is `broken` now: the next trial opens it again


class ArmRig:
    def __init__(self, profile: SoftArmProfile):
        self.profile = profile
        limits = profile.limits
        self.driver = profile.driver_instance()
        self.safety = PressureSafety(limits.max_kpa, limits.slew_kpa_per_s, limits.rate_hz)
        self.order = np.array(profile.channels) - 1  # driver channel i carries chamber order[i]
        self.offsets = np.array(profile.calibration.offsets_kpa)
        self.keepalive = KeepAlive(self.driver, _KEEPALIVE_S)

    def open(self) -> None:
        self.driver.open()
        self.safety.vented()
        silence_s = self.driver.silence_s  # known once open (the valve board's, from its banner)
        self.keepalive.period_s = silence_s / 3 if silence_s else _KEEPALIVE_S
        self.keepalive.__enter__()
        self._alive = True

    def chambers(self, measured: np.ndarray) -> np.ndarray:
        """Measured pressures (driver channel order, offsets removed) in chamber order."""
        out = np.empty(len(self.order))
        out[self.order] = np.asarray(measured) - self.offsets
        return out

    def execute(self, gaits, psi, u, target, settle_cycles: int, measure_cycles: int) -> Execution:
        limits = self.profile.limits
        self.keepalive.paused.set()
        try:
            if self.driver.broken:  # the last trial's link fault: open again (which vents)
                self.driver.reconnect()
                self.safety.vented()
            if not self.driver.armed:
                self.driver.arm()
            sent, send_t, delay, measured, late = self._play(u, limits)
            self.driver.command(self.safety.limit(np.zeros(len(self.order))))  # vented, still armed
            self.safety.vented()
            self._check_status()
        except BaseException:
            self.vent_quietly()
            raise
        finally:
            self.keepalive.paused.clear()
        clean = settle_cycles + measure_cycles
        times = cpg.crossing_times(send_t, psi, clean * cpg.K)[settle_cycles * cpg.K:]
        observations = {
            "target": target.tolist(), "cycles": len(gaits), "duration_s": float(send_t[-1] - send_t[0]),
            "targets": {"t": times.tolist(), "xy": np.tile(target, (measure_cycles, 1)).tolist()},
            "peak_kpa": float(sent.max()), "peak_measured_kpa": float(measured.max()), "late_commands": late,
            "delay_ms_median": float(np.median(delay) * 1000), "delay_ms_max": float(delay.max() * 1000),
            "driver": self.driver.describe()}
        artifacts = {"gaits": gaits, "commands": np.column_stack([send_t, psi, sent, delay]),
                     "pressures": np.column_stack([send_t, measured])}
        return Execution(observations=observations, artifacts=artifacts)

    def _play(self, u: np.ndarray, limits):
        n, dt = len(u), 1.0 / limits.rate_hz
        sent, measured = np.zeros((n, 6)), np.zeros((n, 6))
        send_t, delay = np.zeros(n), np.zeros(n)
        late = 0
        start, wall = time.monotonic(), time.time()
        for i in range(n):
            due = start + i * dt
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            now = time.monotonic()
            if (now - due) * 1000 > limits.late_ms:
                late += 1
                if late > limits.max_late:
                    raise RobotFault(f"{late} commands more than {limits.late_ms:g} ms late (at most "
                                     f"{limits.max_late}): the host cannot keep {limits.rate_hz:g} Hz; vented")
            safe = self.safety.limit(u[i])
            self.driver.command(safe[self.order])
            measured[i] = self.chambers(self.driver.read())
            delay[i] = time.monotonic() - now
            sent[i], send_t[i] = safe, wall + (now - start)
        return sent, send_t, delay, measured, late

    def _check_status(self) -> None:
        """A device whose watchdog vented during the execution did not play what was sent."""
        from gaitctl.rigs.modbus_regulators import STATUS_WATCHDOG

        status = getattr(self.driver, "status", None)
        if status is not None and any(bits & STATUS_WATCHDOG for bits in status()):
            raise RobotFault(f"the {self.driver.device} at {self.driver.where} vented on their communication-loss "
                             "watchdog during the execution: the host went silent for longer than its timeout")

    def vent_quietly(self) -> None:
        try:
            self.vent()
        except GaitctlError:
            pass  # the safe state's own error is raised by the runner's safe_state call

    def vent(self) -> None:
        """Every chamber to atmosphere, confirmed; a broken link is opened again, which vents."""
        self.safety.vented()
        if self.driver.broken:
            self.driver.reconnect()
            return
        self.driver.vent()

    def close(self) -> None:
        if getattr(self, "_alive", False):
            self.keepalive.__exit__(None, None, None)
            self._alive = False
        self.driver.close()
