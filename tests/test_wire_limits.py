"""Property: whatever an optimiser proposes and whatever a valid profile says, no command
outside the profile's limits reaches the wire. Checked on the bytes the emulators receive:
the AX-12 bus emulator's goal positions, and the SyRen25 packets of the coil firmware in simavr."""

from __future__ import annotations

import time

import numpy as np
import pytest
import yaml
from conftest import ROOT
from coilboard import REPLY_TIMEOUT_S, CoilBoard, build
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from gaitctl.core.errors import RobotFault
from gaitctl.rigs.ax12_emulator import AX12Emulator
from gaitctl.rigs.servo_profile import ServoProfile
from gaitctl.rigs.servo_safety import ServoSafety
from gaitctl.systems.millirobot.robot import Millirobot, MillirobotConfig
from gaitctl.systems.quadratot import motion
from gaitctl.systems.quadratot.robot import Quadratot, QuadratotConfig

ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)
PROPERTY = settings(deadline=None, derandomize=True, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@st.composite
def servo_limits(draw, slowest: float = 50.0):
    servos = []
    for number, name in enumerate(motion.SERVOS, start=1):
        low = draw(st.integers(0, 1000))
        high = draw(st.integers(low + 1, 1023))
        offset = draw(st.integers(-low, 1023 - high))
        servos.append({"name": name, "id": number, "min": low, "max": high, "home": draw(st.integers(low, high)),
                       "offset": offset})
    limits = {"slew_units_per_s": draw(st.floats(slowest, 5000)), "ramp_s": draw(st.floats(0, 0.3)),
              "control_hz": draw(st.sampled_from([25, 50, 100]))}
    return {"rig": "bench", "kind": "servo", "servos": servos, "limits": limits, "body_length_m": 0.3}


def check_servo_commands(profile: ServoProfile, goals: np.ndarray, on_the_wire: bool = False) -> None:
    offset = np.array([s.offset for s in profile.servos]) if on_the_wire else 0
    assert np.all(goals >= np.array([s.min for s in profile.servos]) + offset)
    assert np.all(goals <= np.array([s.max for s in profile.servos]) + offset)
    step = profile.limits.slew_units_per_s / profile.limits.control_hz
    assert np.all(np.abs(np.diff(goals, axis=0)) <= step + 1)  # + 1: rounding to whole units


@given(servo_limits(), st.lists(st.lists(ANY_FLOAT, min_size=9, max_size=9), min_size=1, max_size=40))
@PROPERTY
def test_the_servo_safety_layer_keeps_any_commands_inside_the_limits(limits, commands):
    profile = ServoProfile.model_validate({**limits, "simulated": True})
    safety = ServoSafety(profile)
    duration = len(commands) / profile.limits.control_hz
    first = safety.run(np.array(commands), duration, start=np.full(9, 512.0))
    second = safety.run(np.array(commands[::-1]), duration, start=first[-1])
    check_servo_commands(profile, np.round(np.concatenate([first, second])))


@given(servo_limits(slowest=800.0), st.fixed_dictionaries({name: ANY_FLOAT for name in
                                                          ["amplitude", "wavelength", "scale", "front_back",
                                                           "left_right"]}))
@settings(PROPERTY, max_examples=8)
def test_no_servo_command_outside_the_profile_reaches_the_bus(tmp_path, limits, params):
    with AX12Emulator(list(range(1, 10)), speed=5000) as emulator:
        for servo in limits["servos"]:  # at rest inside its range: one outside it is the operator's (arm)
            emulator._present[servo["id"]] = float(servo["home"] + servo["offset"])
        path = tmp_path / "rig.yaml"
        path.write_text(yaml.safe_dump({**limits, "port": emulator.port, "read_timeout_s": 1.0}))  # a Python thread
        robot = Quadratot(QuadratotConfig(profile=str(path), duration_s=0.2), space=None)
        robot.connect()
        try:
            for seed in (0, 1):
                try:
                    robot.execute(params, np.random.default_rng(seed))
                except RobotFault:
                    pass  # refused before anything was sent
        finally:
            robot.safe_state()
            robot.close()
        goals = np.array([[g[i] for i in range(1, 10)] for _, g in emulator.goals])
    check_servo_commands(robot.profile, goals, on_the_wire=True)


# -- the coil rig -----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def firmware(tmp_path_factory):
    return build(tmp_path_factory.mktemp("coil-firmware"))


@st.composite
def coil_rigs(draw):
    """Coil pairs of any strength the firmware can calibrate (weak ones need more than the current
    limit for the field asked), with some cross-coupling, and field limits below the relaxed
    phase's 4 mT as well as above it."""
    strength = [draw(st.floats(0.3, 3.0)) for _ in range(3)]
    matrix = np.zeros((3, 6))
    for axis in range(3):
        matrix[axis, 2 * axis:2 * axis + 2] = strength[axis] * np.array([draw(st.floats(0.8, 1.2)) for _ in range(2)])
    matrix += np.array([[draw(st.floats(-0.1, 0.1)) for _ in range(6)] for _ in range(3)])
    return {"rig": "bench-coils", "kind": "coil", "calibration": {"coil_names": ["x1", "x2", "y1", "y2", "z1", "z2"],
            "actuation_matrix": matrix.round(4).tolist(), "full_scale_current_a": 12.0},
            "limits": {"coil_current_a": 6.0, "field_mt": draw(st.floats(0.5, 15.0))}}


NOMINAL_RIG = {"rig": "bench-coils", "kind": "coil", "calibration": {
    "coil_names": ["x1", "x2", "y1", "y2", "z1", "z2"], "full_scale_current_a": 12.0,
    "actuation_matrix": [[1.6, 1.6, 0, 0, 0, 0], [0, 0, 1.7, 1.7, 0, 0], [0, 0, 0, 0, 1.5, 1.5]]},
    "limits": {"coil_current_a": 6.0, "field_mt": 8.0}}


# Mostly gaits that drive the coils (what an optimiser proposes), some that cannot be played.
DRIVING = st.fixed_dictionaries({"B_max": st.one_of(st.floats(0.5, 40), ANY_FLOAT), "f": st.floats(4, 60),
                                 "alpha1": st.floats(-170, 170), "alpha2": st.floats(-170, 170)})
WEAK_RIG = {**NOMINAL_RIG, "calibration": {**NOMINAL_RIG["calibration"], "actuation_matrix": [
    [0.4, 0.4, 0, 0, 0, 0], [0, 0, 0.4, 0.4, 0, 0], [0, 0, 0, 0, 0.4, 0.4]]}, "limits": {"coil_current_a": 6.0,
                                                                                        "field_mt": 15.0}}


@given(coil_rigs(), DRIVING)
@example(NOMINAL_RIG, {"B_max": 40.0, "f": 8.0, "alpha1": 30.0, "alpha2": 60.0})  # past the field limit
@example({**NOMINAL_RIG, "limits": {"coil_current_a": 6.0, "field_mt": 1.0}},  # below the relaxed phase's 4 mT
         {"B_max": 10.0, "f": 8.0, "alpha1": 30.0, "alpha2": 60.0})
@example(WEAK_RIG, {"B_max": 15.0, "f": 8.0, "alpha1": 0.0, "alpha2": 90.0})  # past the current limit
@settings(PROPERTY, max_examples=6)
def test_no_coil_drive_outside_the_profile_reaches_the_drivers(board, tmp_path, rig, params):
    start = len(board.outputs)
    path = tmp_path / "coils.yaml"
    path.write_text(yaml.safe_dump({**rig, "port": board.port, "read_timeout_s": REPLY_TIMEOUT_S}))
    robot = Millirobot(MillirobotConfig(profile=str(path), steps=2), space=None)
    robot.connect()  # opening the port resets the board: every example starts from boot
    try:
        robot.execute(params, np.random.default_rng(0))
        played = True
    except RobotFault:
        played = False  # refused, by the host or the firmware: nothing was driven for it
    finally:
        robot.safe_state()
        robot.close()
    gains = np.linalg.pinv(np.array(rig["calibration"]["actuation_matrix"]))[:, 1:]  # A per mT, y and z
    # the largest current any field of the profile's magnitude asks of each coil, as a duty
    allowed = np.minimum(np.floor(6.0 / 12.0 * 127), np.round(rig["limits"]["field_mt"] * np.linalg.norm(gains, axis=1)
                                                              / 12.0 * 127) + 1)
    driven = board.outputs[start:]
    for out in driven:
        assert abs(out.value) <= allowed[out.coil], (out, allowed)
    assert board.all_zero()
    if played and params["B_max"] >= 1:
        assert any(o.value for o in driven)  # the gait did reach the drivers


# -- the firmware on its own: gaits straight to the wire, past every host-side limit ---------------

@pytest.fixture(scope="module")
def board(firmware, tmp_path_factory):
    """One simulated board for all examples (a new harness each would take most of the time)."""
    board = CoilBoard(*firmware, tmp_path_factory.mktemp("board") / "tty")
    yield board
    board.stop()


@pytest.fixture(scope="module")
def wire(board, tmp_path_factory):
    """An open controller for all examples: each calibrates, arms and plays."""
    from gaitctl.core.profiles import load_profile
    from gaitctl.systems.millirobot.coil import CoilController
    from gaitctl.systems.millirobot.profile import CoilProfile

    folder = tmp_path_factory.mktemp("wire")
    path = folder / "coils.yaml"
    path.write_text(yaml.safe_dump({**NOMINAL_RIG, "port": board.port, "read_timeout_s": REPLY_TIMEOUT_S}))
    controller = CoilController(load_profile(path, CoilProfile))
    controller.open()
    yield board, controller
    controller.close()


FIELD_LIMIT_MT, CURRENT_LIMIT_A, FULL_SCALE_A = 15.0, 6.0, 12.0  # config.h


@given(st.lists(st.tuples(st.floats(-0.9, 0.9), st.floats(-0.9, 0.9)), min_size=6, max_size=6),
       st.floats(0.5, 65), st.floats(8, 40), st.floats(-170, 170), st.floats(-150, 150))
@example([(0.3, -0.4)] * 6, 20.0, 8.0, -31.0, -150.0)  # a sweep that would take alpha2 past -180 deg
@example([(0.0, 0.2)] * 6, 40.0, 8.0, 90.0, 90.0)   # the field limit binds before the current limit
@example([(0.0, 0.85)] * 6, 15.0, 8.0, 90.0, 90.0)  # the current limit binds
@settings(PROPERTY, max_examples=8)
def test_the_firmware_clamps_field_and_current_whatever_the_host_sends(wire, gains, b_max, f, alpha1, sweep):
    """Gains in A per mT along y and z for each coil, sent as the calibration; a gait asking up to
    65 mT, sent as raw bytes: the firmware alone must keep every duty inside its limits."""
    from gaitctl.systems.millirobot import coil

    board, controller = wire
    payload = b"".join(int(round(g * 10_000)).to_bytes(2, "big", signed=True) for pair in gains for g in pair)
    controller.request(coil.MSG_CALIBRATE, payload + bytes([11, 184, 1, 44]), coil.MSG_ACK)
    controller.arm()
    start = len(board.outputs)
    gait = coil.Gait(1.0, f, alpha1, float(np.clip(alpha1 + sweep, -180, 180)), periods=1)  # angles it takes
    raw = int(round(b_max * 1000)).to_bytes(2, "big") + gait.payload()[2:]
    controller.armed = True
    flags = controller._driven(coil.MSG_GAIT, raw, 1 / f).flags
    if b_max > FIELD_LIMIT_MT:
        assert flags & coil.FLAG_FIELD_CLAMPED
    limit = np.floor(CURRENT_LIMIT_A / FULL_SCALE_A * 127)
    allowed = np.minimum(limit, np.round(np.linalg.norm(gains, axis=1) * FIELD_LIMIT_MT / FULL_SCALE_A * 127) + 1)
    driven = board.outputs[start:]
    assert all(abs(o.value) <= allowed[o.coil] for o in driven), (allowed, driven[:12])
    assert driven or np.all(allowed <= 1)  # it did drive, unless the gains are too small to
    assert board.wait_for(lambda: not any(board.values_at(time.monotonic())))


@pytest.mark.parametrize("alpha1, alpha2", [(-31.0, -181.0), (181.0, 90.0)])
def test_a_gait_pointing_the_field_past_180_deg_is_refused_before_it_is_sent(alpha1, alpha2):
    from gaitctl.core.errors import RobotFault
    from gaitctl.systems.millirobot import coil

    with pytest.raises(RobotFault, match=r"beyond \+-180 deg, which the coil controller refuses"):
        coil.Gait(10.0, 5.0, alpha1, alpha2, periods=1).payload()


def test_a_servo_command_that_is_infinite_is_held_like_one_that_is_not_a_number():
    profile = ServoProfile.model_validate({**yaml.safe_load((ROOT / "hardware_profiles" / "quadratot_sim.yaml")
                                                            .read_text()), "simulated": True})
    safety = ServoSafety(profile)
    start = np.array([s.home for s in profile.servos], dtype=float)
    wanted = np.tile(start, (5, 1))
    wanted[:, 0], wanted[:, 1], wanted[:, 2] = -np.inf, np.inf, np.nan
    held = safety.limit(wanted, start=start)
    assert np.all(held[:, :3] == start[:3])  # none driven to a limit


def test_a_servo_profile_with_an_id_or_a_name_twice_is_refused():
    data = yaml.safe_load((ROOT / "hardware_profiles" / "quadratot_sim.yaml").read_text())
    twice = {**data, "servos": [*data["servos"][:-1], {**data["servos"][-1], "id": data["servos"][0]["id"]}]}
    with pytest.raises(ValueError, match=f"id {data['servos'][0]['id']} is given twice"):
        ServoProfile.model_validate(twice)
    named = {**data, "servos": [*data["servos"][:-1], {**data["servos"][-1], "name": data["servos"][0]["name"]}]}
    with pytest.raises(ValueError, match="is given twice"):
        ServoProfile.model_validate(named)
