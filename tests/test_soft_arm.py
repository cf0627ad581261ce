"""The soft arm simulator, its CPG gait commands, the forward model, the swarm and the mocap
recording that serves the arm on a rig."""

import os
import socket
import threading
import time

import numpy as np
import pytest
from sklearn.neural_network import MLPRegressor

from gaitctl.core.errors import RobotLost
from gaitctl.core.trial import Execution, TrialContext
from gaitctl.rigs.trackers.mocap import MocapSender, MocapTracker
from gaitctl.systems.soft_arm import arm, calibrate, cpg, forward_model, pso, tasks

ARM = arm.Arm()  # the linear plant (`plant: linear`); the nonlinear one: tests/test_soft_arm_plant.py
DT = 0.01


def distal_travel(xy):
    return np.linalg.norm(xy[:, 2:] - xy[0, 2:], axis=1)


# -- the simulator --------------------------------------------------------------------------------
def test_static_reach_settles_far_out_between_the_two_pressurised_proximal_chambers():
    point = tasks.static_reach(ARM)
    held = arm.tips(arm.Arm(**{**ARM.__dict__, "sag": 0.0}), np.tile(tasks.STATIC_REACH_PRESSURES, (2000, 1)), DT)
    assert np.allclose(held[-1, 2:], point, atol=0.5) and np.ptp(held[-100:], axis=0).max() < 0.05  # settled
    assert np.linalg.norm(point) > 150  # the distal tip of a 340 mm arm swings well out
    between = np.radians(ARM.chamber_offsets_deg[0] + 60)  # proximal chambers 1 and 2 at 90 kPa
    proximal = arm.hold(ARM, tasks.STATIC_REACH_PRESSURES)[:2]
    assert np.degrees(abs(np.angle(complex(*proximal) / np.exp(1j * between)))) < 1.0
    turned = arm.hold(ARM, (0, 90, 90, 0, 0, 0))[:2]  # chambers 2 and 3: the same bend, 120 deg on
    assert np.allclose(turned, np.array([[np.cos(2.094), -np.sin(2.094)], [np.sin(2.094), np.cos(2.094)]]) @ proximal,
                       atol=0.5)


def test_a_pressure_step_reaches_the_tip_after_the_paper_s_delay():
    commands = np.zeros((400, 6))
    commands[50:, 0] = 60.0  # step at t = 0.5 s
    travel = distal_travel(arm.tips(ARM, commands, DT))
    assert travel[:50 + int(ARM.transport_delay_s / DT)].max() < 1e-9  # nothing moves before the lines deliver
    half = (np.argmax(travel > 0.5 * travel[-1]) - 50) * DT
    assert 0.2 <= half <= 0.5, half  # about 0.35 s from command to tip
    assert travel.max() > 1.1 * travel[-1]  # underdamped: it overshoots


def test_the_calibrated_response_delay_and_resonance_meet_the_paper():
    assert calibrate.response_delay(ARM) == pytest.approx(calibrate.DELAY_S, abs=0.03)
    assert calibrate.resonant_period(ARM) == pytest.approx(calibrate.RESONANT_PERIOD_S, abs=0.1)
    quasi_static, fast = calibrate.amplitude(ARM, 4.0), calibrate.amplitude(ARM, 0.7)
    assert calibrate.amplitude(ARM, 1.4) > 1.3 * max(quasi_static, fast)


def test_hysteresis_the_loop_is_not_retraced_and_closes_without_play():
    levels = [0, 20, 40, 60, 80, 60, 40, 20, 0]  # a staircase held 8 s per step: every level settles
    commands = np.zeros((800 * len(levels), 6))
    commands[:, 0] = np.repeat(levels, 800)
    for play, differs in ((ARM.play_kpa, True), (0.0, False)):
        xy = arm.tips(arm.Arm(**{**ARM.__dict__, "play_kpa": play, "sag": 0.0}), commands, DT)
        travel = distal_travel(xy)
        up, down = travel[3 * 800 - 1], travel[7 * 800 - 1]  # 40 kPa on the way up and on the way down
        assert (abs(up - down) > 2.0) if differs else (abs(up - down) < 0.05), (play, up, down)


def test_sag_and_sensor_noise():
    commands = np.tile([60.0, 0, 0, 0, 0, 0], (30000, 1))
    still = arm.tips(ARM, commands, DT)
    assert np.linalg.norm(still[-1]) < np.linalg.norm(still[5000])  # the arm creeps back over minutes
    seen = arm.sense(ARM, still, np.random.default_rng(0))
    assert np.std(seen - still) == pytest.approx(ARM.noise_mm, rel=0.05)


# -- CPG phase and commands -------------------------------------------------------------------------
def test_phase_period_and_the_softmax_commands():
    assert cpg.period() == pytest.approx(1.396, abs=1e-3)
    assert np.allclose(cpg.phase(np.linspace(0, 3, 301), p=np.zeros(301)), cpg.phase(np.linspace(0, 3, 301)))
    flat = cpg.commands(np.full((2, 6, 8), 33.0), np.linspace(0, 4 * np.pi, 200))
    assert np.allclose(flat, 33.0)
    gait = np.zeros((1, 6, 8))
    gait[0, 0, 2] = 80.0  # chamber 1 at phase 3 only
    psi = np.linspace(0, 2 * np.pi, 801)
    u = cpg.commands(gait, psi)[:, 0]
    assert psi[np.argmax(u)] == pytest.approx(3 * 2 * np.pi / 8, abs=0.01)  # peaks at Phi_3, smoothed


def record(gaits):
    """Play consecutive gaits (cycles, 6, 8) from rest: the command log (t, psi, u) and the tips (t, xy)."""
    t = np.arange(int(np.ceil(len(gaits) * cpg.period() / DT)) + 1) * DT
    psi = cpg.phase(t)
    u = cpg.commands(gaits, psi)
    return np.column_stack([t, psi, u]), np.column_stack([t, arm.tips(ARM, u, DT)])


def test_the_model_inputs_are_the_commands_sent_at_the_sampling_times():
    # eq. 4: mu(t) = (u(sampling time of Phi_k))_k, the smoothed commands of eq. 7-8 read at the
    # crossings, not the embedding values they are made from
    gaits = np.random.default_rng(0).uniform(0, 90, (6, 6, 8))
    commands, tips = record(gaits)
    data = forward_model.dataset(gaits, commands, tips)
    times = cpg.crossing_times(commands[:, 0], commands[:, 1], 6 * 8)
    sent = np.stack([np.interp(times, commands[:, 0], commands[:, 2 + m]) for m in range(6)], axis=1)
    assert np.allclose(data.windows[0].reshape(24, 6), sent[:24])
    assert np.allclose(data.windows[-1].reshape(24, 6)[-1], sent[-1])
    assert np.abs(sent - cpg.crossing_values(gaits)).max() > 20  # the smoothing moves them far from mu[k]
    cut = forward_model.dataset(gaits, commands[:-44], tips)  # a log that stops 2.5 crossings short
    assert len(cut.phases) == len(data.phases) - 3 and np.allclose(cut.windows, data.windows[:-3])


def test_the_window_of_a_repeated_gait_is_what_a_recording_of_it_gives():
    gait = np.random.default_rng(0).uniform(0, 90, (6, 8))
    gaits = np.repeat(gait[None], 5, axis=0)
    data = forward_model.dataset(gaits, *record(gaits))
    repeated = cpg.repeated_windows(gait[None])[0]
    assert len(data.phases) == 5 * 8 - 24 + 1
    for p, w in zip(data.phases, data.windows):
        assert np.allclose(w, repeated[p], atol=0.05)  # the log's 100 Hz samples, interpolated
    newest = cpg.crossing_commands(gait[None])[7]  # phase 8's own command, as eq. 7-8 send it
    assert np.allclose(repeated[7][-6:], newest) and not np.allclose(newest, gait[:, 7], atol=5)


# -- forward model --------------------------------------------------------------------------------
def test_numpy_prediction_equals_scikit_learn_and_round_trips():
    rng = np.random.default_rng(1)
    data = forward_model.Dataset(rng.uniform(0, 90, (160, 144)), rng.normal(0, 20, (160, 4)), np.arange(160) % 8)
    model, _ = forward_model.train(data, hidden=16, epochs=30, seed=3)
    x, y = data.of_phase(5)
    net = MLPRegressor(hidden_layer_sizes=(16,), activation="tanh", alpha=1.0, max_iter=30, n_iter_no_change=31, tol=0.0,
                       random_state=3 + 5).fit(forward_model.scaled(x), (y - y.mean(0)) / y.std(0))
    windows = np.zeros((len(x), 8, 144))
    windows[:, 5] = x
    ours = forward_model.PhaseModels.from_arrays(model.to_arrays()).predict(windows)[:, 5]
    assert np.allclose(ours, net.predict(forward_model.scaled(x)) * y.std(0) + y.mean(0))


def test_a_model_trained_on_babbling_predicts_the_arm_better_than_the_mean():
    rng = np.random.default_rng(2)
    gaits = np.clip(45 + rng.normal(0, 15, (60, 6, 8)), 0, 90)
    data = forward_model.dataset(gaits, *record(gaits))
    train = forward_model.Dataset(data.windows[:300], data.tips[:300], data.phases[:300])
    test = forward_model.Dataset(data.windows[300:], data.tips[300:], data.phases[300:])
    model, _ = forward_model.train(train, hidden=32, epochs=300, seed=0)
    spread = np.mean(np.sum((test.tips - train.tips.mean(0)) ** 2, axis=1))
    # held-out cycles: 0.59 of the spread from the commands sent, 0.86 from the embedding values
    assert forward_model.estimation_error(model, test) < 0.7 * spread


# -- particle swarm -------------------------------------------------------------------------------
def test_the_swarm_finds_reference_optima():
    shift = np.linspace(5, 85, 48)
    found = pso.minimise(lambda x: ((x - shift) ** 2).sum(1), np.zeros(48), np.full(48, 90.0), particles=50,
                         iterations=500, rng=np.random.default_rng(0))
    assert np.abs(found.best - shift).max() < 2.0 and found.cost < 20 and np.all(np.diff(found.history) <= 0)
    rosen = pso.minimise(lambda x: (1 - x[:, 0]) ** 2 + 100 * (x[:, 1] - x[:, 0] ** 2) ** 2, [-2, -2], [2, 2],
                         particles=30, iterations=300, rng=np.random.default_rng(1))
    assert np.allclose(rosen.best, [1, 1], atol=1e-3)
    edge = pso.minimise(lambda x: -x.sum(1), np.zeros(3), np.ones(3), particles=10, iterations=50,
                        rng=np.random.default_rng(2))
    assert np.allclose(edge.best, 1.0)  # an optimum on the box's corner
    again = pso.minimise(lambda x: ((x - shift) ** 2).sum(1), np.zeros(48), np.full(48, 90.0), particles=50,
                         iterations=500, rng=np.random.default_rng(0))
    assert np.array_equal(again.best, found.best)


# -- motion capture serving the arm on a rig --------------------------------------------------------------
def _token(tmp_path):
    token = tmp_path / "token"
    token.write_text("mocap-token-0123456789abcdef")
    os.chmod(token, 0o600)
    return token


def _free_port():
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    return port


def _stream(port, stop, silent_distal_after=None):
    """Both tips at 200 Hz, moving linearly in time: x = 10 t, y = -5 t (distal twice that)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sender = MocapSender("mocap-token-0123456789abcdef")
    start = time.time()
    while not stop.is_set():
        now = time.time()
        sender.send(sock, ("127.0.0.1", port), "proximal", [10 * now, -5 * now, 0], now)
        if silent_distal_after is None or now - start < silent_distal_after:
            sender.send(sock, ("127.0.0.1", port), "distal", [20 * now, -10 * now, 0], now)
        stop.wait(0.005)
    sock.close()


def _recording_tracker(tmp_path):
    port = _free_port()
    config = MocapTracker.Config(marker="distal", port=port, token_file=str(_token(tmp_path)),
                                 record=["proximal", "distal"], max_age_s=1.0)
    return MocapTracker(config, space=None), port


def _wait_samples(receiver, marker, n, timeout=20.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if receiver.recording is not None and len(receiver.recording.get(marker, [])) >= n:
            return
        time.sleep(0.01)
    raise AssertionError(f"fewer than {n} samples of {marker}")


def test_mocap_records_both_tips_at_100_hz_and_scores_them_against_the_targets(tmp_path):
    tracker, port = _recording_tracker(tmp_path)
    stop = threading.Event()
    sender = threading.Thread(target=_stream, args=(port, stop), daemon=True)
    tracker.connect()
    try:
        sender.start()
        deadline = time.monotonic() + 20
        while "distal" not in tracker.receiver.latest and time.monotonic() < deadline:
            time.sleep(0.01)
        context = TrialContext(0, 1, 0, 1, {})
        tracker.begin(context)
        _wait_samples(tracker.receiver, "distal", 60)
        _wait_samples(tracker.receiver, "proximal", 60)
        seen = tracker.receiver.recording["distal"]
        times = np.array([seen[5][0], seen[30][0], seen[50][0]])
        targets = [[10 * t, -5 * t, 20 * t + 3, None if i == 1 else -10 * t + 4] for i, t in enumerate(times)]
        measurement = tracker.measure(Execution(observations={"targets": {"t": times.tolist(), "xy": targets}}),
                                      context, np.random.default_rng(0))
    finally:
        stop.set()
        tracker.close()
    tips = measurement.artifacts["tips"]
    assert tips.shape[1] == 5 and np.allclose(np.diff(tips[:, 0]), 0.01)  # t, x1, y1, x2, y2 at 100 Hz
    assert np.allclose(tips[:, 3], 20 * tips[:, 0], atol=0.05) and np.allclose(tips[:, 2], -5 * tips[:, 0], atol=0.05)
    assert measurement.score == pytest.approx(-(25 + 9 + 25) / 3, abs=0.2)  # the free y of row 2 is not counted


def test_mocap_recording_a_lost_tip_is_a_lost_robot(tmp_path):
    tracker, port = _recording_tracker(tmp_path)
    stop = threading.Event()
    tracker.connect()
    try:
        tracker.receiver.latest["distal"] = (time.time(), np.zeros(3))
        tracker.begin(TrialContext(0, 1, 0, 1, {}))
        threading.Thread(target=_stream, args=(port, stop, 0.2), daemon=True).start()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # until the distal marker has been silent for 1.5 s
            recording = tracker.receiver.recording
            if recording["distal"] and recording["proximal"] and recording["proximal"][-1][0] - recording["distal"][-1][0] > 1.5:
                break
            time.sleep(0.01)
        with pytest.raises(RobotLost, match="'distal' was lost"):
            tracker.measure(Execution(observations={"targets": {"t": [], "xy": []}}), TrialContext(0, 1, 0, 1, {}),
                            np.random.default_rng(0))
    finally:
        stop.set()
        tracker.close()
