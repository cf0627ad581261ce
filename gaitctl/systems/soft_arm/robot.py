"""The pneumatic soft arm (two modules, six chambers) playing one bootstrapping iteration.

One execution plays the base gait beta (the trial's 48 parameters, kPa) for `settle_cycles`
cycles, then `measure_cycles` more on which the performance error is measured, then
`babbling_cycles` of motor babbling (beta plus Gaussian noise per cycle, chamber and phase).
The CPG phase runs open loop (omega = 4.5 rad/s) and the commands follow eq. 7-8; every
command is clipped to the chambers' 0-90 kPa in `plan`, which makes the commands the simulator
and the rig both play (the rig's `PressureSafety` then holds them to its profile's limits).

Artifacts (the recording R of Section IV-B): `gaits` (cycles, 6, K) the embeddings played,
`commands` (t, phase, u1..u6) and `tips` (t, x1, y1, x2, y2) at `rate_hz`, the tips as the
tracker saw them. Observations carry the sensory target and, for a tracker that scores
recorded positions (`mocap` with `record`), the target positions at the measured crossings.
`truth` is minus the performance error of the tips before the tracker's noise (mm^2).

The simulator (`plant`) is the nonlinear plant by default (systems/soft_arm/plant.py): one
session per connection, so each execution starts where the last one left the arm. Each
execution's observations carry the session's state after it (`plant_state`), which `replay`
restores, so a resumed run continues the session as if it had never stopped. `plant: linear`
is the linear arm (arm.py), from rest in every execution.

With a `profile` naming a real rig (`kind: soft_arm`, systems/soft_arm/rigprofile.py) the same
commands are played in real time through the rig's pressure safety layer to its driver
(systems/soft_arm/rigplay.py), and its mocap tracker records the tips.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.errors import InputError, RobotFault
from gaitctl.core.profiles import load_profile, profile_problems
from gaitctl.core.registry import Inapplicable
from gaitctl.core.robot import Robot
from gaitctl.core.trial import Execution, FinishedTrial, TrialStatus

from . import arm, cpg, tasks
from .plant import Effects, Plant, Session
from .rigprofile import SoftArmProfile


class SoftArmConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    task: Literal["double_loop", "reach", "off_centre_loop", "figure_eight"] = Field(
        "double_loop", description="the sensory target (systems/soft_arm/tasks.py)")
    reach_point: int = Field(1, ge=1, le=tasks.REACH_POINTS,
                             description="reach: which static reach point (1-3, turned by 120 deg each) the target lies beyond")
    reach_point_mm: tuple[float, float] | None = Field(
        None, description="reach: the distal tip's target XY; default static reach point reach_point moved beyond_mm outward")
    beyond_mm: float = Field(25.0, ge=0, description="reach: how far beyond the static reach point the default target lies")
    reach_phase: int = Field(2, ge=1, le=cpg.K, description="reach: the sampling phase at which the point is to be reached")
    settle_cycles: int = Field(cpg.J, ge=1, le=50, description="cycles of the base gait before measuring")
    measure_cycles: int = Field(2, ge=1, le=50, description="cycles of the base gait on which the error is measured")
    babbling_cycles: int = Field(80, ge=0, le=2000, description="cycles of motor babbling recorded for training")
    babbling_kpa: float = Field(15.0, ge=0, le=90, description="standard deviation of the babbling noise")
    rate_hz: float = Field(100.0, ge=100, le=1000, description="command and tracking rate")
    omega: float = Field(cpg.OMEGA, gt=0, description="CPG angular velocity (rad/s)")
    profile: str | None = Field(None, description="a soft_arm rig's hardware profile; none: the simulator")
    plant: Literal["nonlinear", "linear"] = Field(
        "nonlinear", description="the simulator: the nonlinear session plant (plant.py) or the linear arm (arm.py)")
    plant_effects: Effects = Field(default_factory=Effects,
                                         description="the nonlinear plant's effects, each on or off")


def _given(config: SoftArmConfig, name: str) -> Any:
    value = getattr(config, name)
    return value.model_dump(exclude_unset=True) if isinstance(value, BaseModel) else value


class SoftArm(Robot):
    Config = SoftArmConfig
    provides_truth = True
    simulator = (*(f"systems/soft_arm/{name}" for name in ("arm.py", "pneumatics.py", "plant.py", "cpg.py", "tasks.py",
                                                          "robot.py")),
                 "rigs/trackers/targets.py")  # the last scores its truth

    @classmethod
    def inapplicable(cls, config: SoftArmConfig) -> list[Inapplicable]:
        """An option given where it has no effect: refused at the option (exit 2), not ignored."""
        given, idle = config.model_fields_set, []
        if config.task != "reach":
            idle += [(name, f"task: {config.task}", f"{name} is the reach task's; task {config.task} has none")
                     for name in ("reach_point", "reach_point_mm", "beyond_mm", "reach_phase") if name in given]
        elif config.reach_point_mm is not None:
            idle += [(name, "reach_point_mm: [{:g}, {:g}]".format(*config.reach_point_mm),
                      f"reach_point_mm gives the target itself; {name} places the default target beyond a static "
                      "reach point: set one of them") for name in ("reach_point", "beyond_mm") if name in given]
        if config.profile is not None:
            idle += [(name, f"profile: {config.profile}", f"{what} the simulator's; with a profile the real rig "
                      "plays the commands") for name, what in (("plant", "plant is"), ("plant_effects", "plant_effects are"))
                     if name in given]
        elif config.plant == "linear" and "plant_effects" in given:
            idle.append(("plant_effects", "plant: linear", "plant_effects are the nonlinear plant's; the linear plant "
                                                           "has none"))
        # "found" as a refused value says it (core.validation), so the messages read as they did
        return [Inapplicable(name, setting, f"{message}; found {_given(config, name)!r}")
                for name, setting, message in idle]

    @classmethod
    def check(cls, config: SoftArmConfig, space) -> list[tuple[tuple, str]]:
        wanted = tasks.dimension_names()
        if sorted(space.names) != sorted(wanted):
            return [((), f"the soft arm needs exactly the {len(wanted)} dimensions u1_1 .. u6_{cpg.K} "
                          f"(chamber, phase; kPa, 0-{arm.P_MAX_KPA:g})")]
        problems = [((), f"dimension {n!r} must be in kPa, not {space.unit(n)!r}") for n in wanted
                    if space.unit(n) not in ("", "kPa")]
        if config.profile is not None:
            try:
                profile = load_profile(config.profile, SoftArmProfile)
                if profile.limits.rate_hz != config.rate_hz:
                    problems.append((("rate_hz",), f"{config.rate_hz:g} Hz differs from the profile's limits.rate_hz "
                                                   f"{profile.limits.rate_hz:g} Hz ({config.profile})"))
            except InputError as exc:
                problems.extend(profile_problems(exc))
        return problems

    @classmethod
    def needs(cls, config: SoftArmConfig) -> tuple:
        if config.profile is None:
            return ()
        from .rigplay import driver_needs

        try:
            return driver_needs(load_profile(config.profile, SoftArmProfile))
        except InputError:
            return ()  # reported by check

    def replay(self, trial: FinishedTrial) -> None:
        """Keep the plant's state at the end of the last logged execution (its `plant_state`);
        `connect` restores it, so a resumed run continues the session exactly. A trial abandoned
        on a fault left the arm vented (the safe state), and so does the restored session. A
        logged trial without a plant state (a run logged before the plant logged its state)
        leaves the resumed session at rest, and its first execution reports a `from_rest` event."""
        state = trial.observations.get("plant_state")
        if state is not None or trial.status is TrialStatus.COMPLETED:
            self.replayed = {"state": state, "trial": trial.index, "vented": False}
        if trial.status is TrialStatus.ABANDONED and getattr(self, "replayed", None) is not None:
            self.replayed["vented"] = True

    def connect(self) -> None:
        # one session per connection, running on from one execution to the next; on resume it
        # continues from the state `replay` kept
        linear = self.config.plant == "linear"
        self.arm = arm.Arm() if linear else Plant(effects=self.config.plant_effects)
        self.session = None if linear else Session(self.arm)
        replayed, self.from_rest = getattr(self, "replayed", None), None
        if self.session is not None and replayed is not None and self.config.profile is None:
            if replayed["state"] is None:
                self.from_rest = replayed["trial"]
            else:
                self.session.restore(replayed["state"])
                if replayed["vented"]:
                    self.session.vent()
        self.target = self._target()
        self.rig = None
        if self.config.profile is not None:
            from .rigplay import ArmRig

            self.rig = ArmRig(load_profile(self.config.profile, SoftArmProfile))
            self.rig.open()

    def _target(self) -> np.ndarray:
        c = self.config
        if c.task == "double_loop":
            return tasks.double_loop()
        if c.task == "off_centre_loop":
            return tasks.off_centre_loop(self.arm)
        if c.task == "figure_eight":
            return tasks.figure_eight(self.arm)
        point = (c.reach_point_mm if c.reach_point_mm is not None
                 else tasks.beyond_static(self.arm, c.beyond_mm, c.reach_point))
        return tasks.reach(point, c.reach_phase)

    def plan(self, params: dict[str, Any], rng: np.random.Generator):
        """The execution's gaits (cycles, 6, K) and, at `rate_hz`, its times, CPG phases and
        commands (T, 6): what the simulator and the rig both play."""
        c = self.config
        beta = tasks.gait_from_params(params)
        if not np.all(np.isfinite(beta)):
            raise RobotFault("the gait holds a non-number")
        beta = np.clip(beta, 0.0, arm.P_MAX_KPA)
        clean = c.settle_cycles + c.measure_cycles
        noise = rng.normal(0.0, c.babbling_kpa, (c.babbling_cycles, *beta.shape))
        gaits = np.clip(np.concatenate([np.repeat(beta[None], clean, axis=0), beta + noise]), 0.0, arm.P_MAX_KPA)
        dt = 1.0 / c.rate_hz
        t = np.arange(int(np.ceil(len(gaits) * cpg.period(c.omega) / dt)) + 1) * dt
        psi = cpg.phase(t, c.omega)
        u = np.clip(cpg.commands(gaits, psi), 0.0, arm.P_MAX_KPA)
        return gaits, t, psi, u

    def execute(self, params: dict[str, Any], rng: np.random.Generator) -> Execution:
        c = self.config
        gaits, t, psi, u = self.plan(params, rng)
        clean = c.settle_cycles + c.measure_cycles
        if self.rig is not None:
            return self.rig.execute(gaits, psi, u, self.target, c.settle_cycles, c.measure_cycles)
        dt = 1.0 / c.rate_hz
        truth = arm.tips(self.arm, u, dt) if self.session is None else self.session.run(u, dt, rng)
        events = []
        if self.from_rest is not None:
            events.append({"event": "from_rest", "when": "before",
                           "reason": f"the log holds no plant state after trial {self.from_rest}: "
                                     "the resumed session starts from rest"})
            self.from_rest = None
        seen = arm.sense(self.arm, truth, rng)
        times = cpg.crossing_times(t, psi, clean * cpg.K)[c.settle_cycles * cpg.K:]
        at = np.stack([np.interp(times, t, truth[:, n]) for n in range(tasks.N)], axis=1)
        errors = tasks.performance_error(at.reshape(c.measure_cycles, cpg.K, tasks.N), self.target)
        observations = {
            "target": self.target.tolist(), "measured_error_per_cycle": errors.tolist(),
            "targets": {"t": times.tolist(), "xy": np.tile(self.target, (c.measure_cycles, 1)).tolist()},
            "cycles": len(gaits), "duration_s": float(t[-1]), "peak_kpa": float(u.max())}
        if self.session is not None:
            observations["plant_state"] = self.session.snapshot()  # what a resumed run's replay restores
        artifacts = {"gaits": gaits, "commands": np.column_stack([t, psi, u]), "tips": np.column_stack([t, seen])}
        return Execution(truth=-float(errors.mean()), observations=observations, artifacts=artifacts, events=events)

    def safe_state(self) -> None:
        if getattr(self, "rig", None) is not None:
            self.rig.vent()
        elif getattr(self, "session", None) is not None:
            self.session.vent()

    def close(self) -> None:
        if getattr(self, "rig", None) is not None:
            self.rig.close()
