"""`gaitctl rig calibrate` for the biped's rig: each ankle servo's zero and the IMU's bias,
written into the profile in place (its comments kept) and validated again.

Zeros: each ankle in turn is held at its profile zero; the operator jogs it (`+`, `-`, `+25`,
`-5`: device units, clamped to the servo's min-max) until the foot is level, then confirms
with an empty line. Bias: with the robot held still and level, the mean roll and roll rate over
N IMU samples (in the profile's frame, its sign applied) are its bias; samples whose rate
varies more than a still robot's gyro does are refused.

`calibrate` is the kind's `RigProfile.rig_calibrate`: its parts are "servos" and "imu" (both
unless --only names one), its one option --samples.
"""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Callable

import numpy as np

from gaitctl.core.errors import GaitctlError, InputError, Problem
from gaitctl.core.profiles import load_profile
from gaitctl.core.yamlsource import load_yaml
from gaitctl.rigs.calibrate import CalibrateRequest, replace_profile_text

from .rigprofile import ANKLES, BipedProfile
from .rigrobot import open_imu
from .rigsafety import AnkleChokePoint
from .rigservos import AnkleBus

Ask = Callable[[str], str]
JOG_UNITS = 10  # one `+` or `-`: 2.5 us of pulse, about 0.004 rad on a hobby servo
STILL_RATE_STD = 0.05  # rad/s: a BNO055 gyro held still is well inside this
PARTS = ("servos", "imu")  # what --only may name, in the order they are calibrated
SAMPLES = 200  # IMU readings the bias is the mean of: 2 s at 100 Hz
MIN_SAMPLES = 10  # fewer cannot tell a still robot (the rate's spread) from a moving one
_NUMBER = re.compile(r"[-+]?[0-9][0-9_]*(?:\.[0-9]*)?(?:[eE][-+]?[0-9]+)?|[-+]?\.[0-9]+(?:[eE][-+]?[0-9]+)?")


def jog(answer: str) -> int | None:
    """Units to move for an answer: "+" / "-" (one jog each, repeatable), "+25", "-5"; None to
    confirm (an empty answer); ValueError otherwise."""
    answer = answer.strip()
    if not answer:
        return None
    if set(answer) <= {"+"} or set(answer) <= {"-"}:
        return JOG_UNITS * len(answer) * (1 if answer[0] == "+" else -1)
    if re.fullmatch(r"[-+][0-9]+", answer):
        return int(answer)
    raise ValueError(f"answer +, -, +N or -N (units), or Enter when the foot is level, not {answer!r}")


def calibrate(path: str | Path, request: CalibrateRequest) -> None:
    """The biped rig's `gaitctl rig calibrate`: the ankles' zeros, jogged level at the prompts,
    then the IMU's bias with the robot held still and level."""
    request.only_for("biped", "samples", parts=PARTS)
    samples = SAMPLES if request.samples is None else request.samples
    if request.wants("imu") and samples < MIN_SAMPLES:
        raise InputError(Problem("--samples", f"a biped rig's IMU bias needs at least {MIN_SAMPLES} readings to "
                                              f"tell a still robot, but got {samples}"))
    if request.wants("servos"):
        zeros = calibrate_zeros(path, request.ask, request.say)
        request.say("ankle zeros: " + ", ".join(f"{name} {value}" for name, value in zeros.items()))
    if request.wants("imu"):
        request.ask("hold the robot still and level, then press Enter")
        measure_bias(path, samples, request.say)


def calibrate_zeros(path: str | Path, ask: Ask, tell: Callable[[str], None]) -> dict[str, int]:
    profile = load_profile(path, BipedProfile)
    choke = AnkleChokePoint(profile)
    bus = AnkleBus(profile)
    bus.open()
    zeros = {}
    try:
        bus.arm()
        choke.start_at(bus.present_rad())
        bus.play(choke.to_zero())
        for index, name in enumerate(ANKLES):
            servo = profile.servos.ankles[index]
            target = int(round(servo.zero))
            tell(f"ankle {name}: held at {target}; jog it level")
            while True:
                try:
                    move = jog(ask(f"  {name} at {target} (+, -, +N, -N; Enter when level): "))
                except ValueError as exc:
                    tell(f"  {exc}")
                    continue
                if move is None:
                    break
                ticks = choke.jog(index, target + move)
                bus.play(ticks)
                target = ticks[-1][index]
            zeros[name] = target
    finally:
        try:
            bus.limp()
        finally:
            bus.close()
    _write(path, {("servos", name, "zero"): value for name, value in zeros.items()})
    return zeros


def measure_bias(path: str | Path, samples: int, tell: Callable[[str], None]) -> tuple[float, float]:
    profile = load_profile(path, BipedProfile)
    imu = open_imu(profile)
    try:
        readings = []
        period = 1.0 / profile.limits.control_hz
        for _ in range(samples):
            _, roll, rate = imu.read()
            readings.append((profile.imu.sign * roll, profile.imu.sign * rate))
            time.sleep(period)
    finally:
        imu.close()
    values = np.asarray(readings, dtype=float)
    values = values[np.all(np.isfinite(values), axis=1)]
    if len(values) < max(2, samples // 2):
        raise GaitctlError(f"only {len(values)} of {samples} IMU readings were numbers; the profile is unchanged")
    spread = float(values[:, 1].std())
    if spread > STILL_RATE_STD:
        raise GaitctlError(f"the roll rate varied by {spread:.3f} rad/s (std) over {len(values)} samples: the robot "
                           f"was not still (at most {STILL_RATE_STD} rad/s); the profile is unchanged")
    roll, rate = (round(float(v), 5) for v in values.mean(axis=0))
    tell(f"IMU bias over {len(values)} samples: roll {roll:+.5f} rad, roll rate {rate:+.5f} rad/s "
         f"(rate std {spread:.4f} rad/s)")
    _write(path, {("imu", "bias", "roll_rad"): roll, ("imu", "bias", "roll_rate_rad_s"): rate})
    return roll, rate


def _write(path: str | Path, updates: dict[tuple, float]) -> None:
    """Each value replaced where it stands in the file's text (its line and column), so every
    comment and layout stays; the result validated before it replaces the profile."""
    path = Path(path)
    doc = load_yaml(path, "hardware profile (YAML)")
    lines = path.read_text().splitlines(keepends=True)
    missing = [".".join(p) for p in updates if p not in doc.values]
    if missing:
        raise InputError(f"{path}: has no {', '.join(missing)} to write into; add it (as the shipped "
                         "hardware_profiles/biped_rig.yaml has it) and calibrate again")
    for field, value in sorted(updates.items(), key=lambda item: doc.values[item[0]], reverse=True):
        line, column = doc.values[field]
        text = lines[line - 1]
        found = _NUMBER.match(text, column - 1)
        if found is None:
            raise InputError(f"{path}:{line}: {'.'.join(field)} is not a plain number to replace")
        lines[line - 1] = text[:found.start()] + (str(value) if isinstance(value, int) else f"{value:.5f}") + text[found.end():]
    replace_profile_text(path, "".join(lines), BipedProfile)
