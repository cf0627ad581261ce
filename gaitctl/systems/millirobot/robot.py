"""The magnetic soft millirobot on its simulated six-coil rig, seen by a simulated camera.

Each trial plays the gait waveform for theta = (B_max, f, alpha1, alpha2) through the coil
actuation matrix of the hardware profile (currents clipped to the profile's limit: the field
the robot feels is the field those currents make), runs the reduced-order model of
`gaitctl.systems.millirobot.model` for `steps` steps, and films the centre of mass as a 60 fps
camera with 27 um pixels would. The stride is the mean COM displacement per step over the
steps, as in the paper. `truth` is that camera measurement.

When the profile is a real rig, the coil controller's firmware plays the waveform for
`steps` periods (`gaitctl.systems.millirobot.coil`) and the rig's tracker (a camera) measures.
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.errors import InputError, RobotFault
from gaitctl.core.profiles import load_profile, profile_problems
from gaitctl.core.robot import Robot
from gaitctl.core.trial import Execution, Series

from . import model, waveform
from .profile import CoilProfile

PARAMETERS = {"B_max": "mT", "f": "Hz", "alpha1": "deg", "alpha2": "deg"}
_STEP_SPREAD = 0.10  # relative step-to-step variation of the stride (stick-slip is irregular)
_STEP_JITTER_MM = 0.04
_CENTROID_NOISE_PX = 0.3


class MillirobotConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    replica: Literal[1, 2, 3] = Field(1, description="which fabricated robot")
    surface: Literal["smooth", "rough"] = "smooth"
    profile: str = Field("hardware_profiles/millirobot_sim.yaml", description="coil rig hardware profile")
    steps: int = Field(10, ge=2, le=200, description="steps filmed per trial")
    camera_fps: float = Field(60.0, gt=0)
    pixel_um: float = Field(27.0, gt=0, description="camera resolution at the robot")
    variation: bool = Field(True, description="trial-to-trial variation of friction, field and posture")
    record_trajectory: bool = Field(False, description="store the filmed COM track as an artifact")


class Millirobot(Robot):
    Config = MillirobotConfig
    provides_truth = True
    simulator = tuple(f"systems/millirobot/{name}" for name in ("model.py", "waveform.py", "calibration.json", "robot.py"))

    @classmethod
    def score_unit(cls, config: MillirobotConfig) -> str:
        return "mm per step"

    @classmethod
    def check(cls, config: MillirobotConfig, space) -> list[tuple[tuple, str]]:
        problems = []
        for name, unit in PARAMETERS.items():
            if name not in space.dimensions:
                problems.append(((), f"the millirobot needs a dimension {name!r} ({unit})"))
            elif space.unit(name) not in ("", unit):
                problems.append(((), f"dimension {name!r} must be in {unit}, not {space.unit(name)!r}"))
        try:
            load_profile(config.profile, CoilProfile)
        except InputError as exc:
            problems.extend(profile_problems(exc))
        return problems

    def connect(self) -> None:
        self.profile: CoilProfile = load_profile(self.config.profile, CoilProfile)
        self.body = model.REPLICAS[self.config.replica]
        self.surface = model.SURFACES[self.config.surface]
        self.coils = None
        if not self.profile.simulated:
            from .coil import CoilController

            self.coils = CoilController(self.profile)
            self.coils.open()

    def execute(self, params: dict[str, Any], rng: np.random.Generator) -> Execution:
        values = [float(params[name]) for name in PARAMETERS]
        if not all(np.isfinite(values)) or values[0] < 0 or values[1] <= 0:
            raise RobotFault(f"not a playable gait: {dict(zip(PARAMETERS, values))}")
        # The host's field limit, on the simulator and the rig alike; the firmware clamps again.
        b_max, f = min(values[0], self.profile.limits.field_mt), values[1]
        if self.coils is not None:
            return self._play(b_max, f, float(params["alpha1"]), float(params["alpha2"]))
        currents = self._currents(b_max, f, float(params["alpha1"]), float(params["alpha2"]))
        magnitude, angle, peak_current, limited = self._played_field(currents)
        body = model.perturbed(self.body, rng) if self.config.variation else self.body
        cycle = model.steady_cycle(body, self.surface, f, magnitude, angle)
        steps = self._steps(cycle, f, rng)
        track_t, track_mm = self._film(cycle, steps, f, rng)
        stride = (track_mm[-1] - track_mm[0]) / self.config.steps
        observations = {"steady_stride_mm": float(cycle.stride), "trapped_steps": int(np.sum(steps == 0.0)),
                        "front_tilt": float(cycle.front_tilt), "back_tilt": float(cycle.back_tilt),
                        "peak_current_a": peak_current, "current_limited": limited,
                        "duration_s": self.config.steps / f, "steps": self.config.steps}
        artifacts = {"com_mm": np.stack([track_t, track_mm], axis=1)} if self.config.record_trajectory else {}
        raw = {"coil_duty": self._duties(currents, f), "camera_com": Series(("t_s", "com_mm"),
                                                                           np.column_stack([track_t, track_mm]))}
        return Execution(truth=float(stride), observations=observations, artifacts=artifacts, raw=raw)

    def _play(self, b_max: float, f: float, alpha1: float, alpha2: float) -> Execution:
        from .coil import FLAG_CURRENT_CLAMPED, FLAG_FIELD_CLAMPED, HEARTBEAT_COLUMNS, Gait

        if self.coils.broken:  # the last trial's link fault: reset the board to a known state
            self.coils.reconnect()
        elif not self.coils.armed:  # parked (STOP, which the firmware latches) since the last trial
            self.coils.arm()
        played = self.coils.play(Gait(b_max, f, alpha1, alpha2, periods=self.config.steps))
        telemetry = played.telemetry
        raw = {"coil_duty": self._duties(self._currents(b_max, f, alpha1, alpha2), f),
               "coil_heartbeats": Series(HEARTBEAT_COLUMNS, played.heartbeats)}
        return Execution(observations={
            "peak_current_a": telemetry.peak_ma / 1000, "current_limited": bool(played.flags & FLAG_CURRENT_CLAMPED),
            "field_limited": bool(played.flags & FLAG_FIELD_CLAMPED), "samples": telemetry.samples,
            "duration_s": played.seconds, "steps": self.config.steps}, raw=raw)

    def safe_state(self) -> None:
        if getattr(self, "coils", None) is not None:
            self.coils.safe_state()

    def close(self) -> None:
        if getattr(self, "coils", None) is not None:
            self.coils.close()

    def _currents(self, b_max: float, f: float, alpha1: float, alpha2: float) -> np.ndarray:
        """One period of coil currents (A) at the control rate, as the host computes them."""
        magnitude, angle = waveform.one_period(b_max, f, alpha1, alpha2)
        return waveform.coil_currents(self.profile.actuation, waveform.field_vector(magnitude, angle))

    def _duties(self, currents: np.ndarray, f: float) -> Series:
        """What the coils are commanded at every sample of the trial's periods: each coil's
        current clamped to the limit, as a fraction of full driver duty (the firmware's -127..127
        divided by 127)."""
        limit = self.profile.limits.coil_current_a
        duty = np.clip(currents, -limit, limit) / self.profile.calibration.full_scale_current_a
        duty = np.tile(duty, (self.config.steps, 1))
        t = np.arange(len(duty)) / waveform.CONTROL_RATE_HZ
        names = tuple(f"duty_{name}" for name in self.profile.calibration.coil_names)
        return Series(("t_s", *names), np.column_stack([t, duty]))

    def _played_field(self, currents: np.ndarray):
        limits = self.profile.limits
        peak = float(np.max(np.abs(currents)))
        clipped = np.clip(currents, -limits.coil_current_a, limits.coil_current_a)
        produced = waveform.produced_field(self.profile.actuation, clipped)
        played = np.hypot(produced[:, 1], produced[:, 2])
        return played, np.arctan2(produced[:, 2], produced[:, 1]), peak, bool(peak > limits.coil_current_a)

    def _steps(self, cycle: model.Cycle, f: float, rng: np.random.Generator) -> np.ndarray:
        n = self.config.steps
        trial = float(np.exp(rng.normal(0, self.body.trial_spread))) if self.config.variation else 1.0
        advance = trial * cycle.stride * (1 + rng.normal(0, _STEP_SPREAD, n)) + rng.normal(0, _STEP_JITTER_MM, n)
        trapped = rng.random(n) < model.trap_probability(self.surface, f, cycle)
        return np.where(trapped, 0.0, advance)

    def _film(self, cycle: model.Cycle, steps: np.ndarray, f: float, rng: np.random.Generator):
        """COM position (mm) in each camera frame, quantised to pixels, from t=0 to the last step."""
        profile = np.concatenate([[0.0], np.cumsum(cycle.advance)])
        within = profile / profile[-1] if abs(profile[-1]) > 1e-12 else np.linspace(0, 1, profile.size)
        duration = len(steps) / f
        t = np.arange(int(np.floor(duration * self.config.camera_fps)) + 1) / self.config.camera_fps
        t[-1] = duration  # the last frame is taken when the last step ends
        step = np.minimum((t * f).astype(int), len(steps) - 1)
        phase = t * f - step
        done = np.concatenate([[0.0], np.cumsum(steps)])
        x = done[step] + steps[step] * np.interp(phase, np.linspace(0, 1, profile.size), within)
        pixel = self.config.pixel_um / 1000.0
        seen = np.round(x / pixel + rng.normal(0, _CENTROID_NOISE_PX, x.size)) * pixel
        return t, seen
