import io

import numpy as np
import pytest

from gaitctl.core.errors import InterventionRequired, RobotFault
from gaitctl.core.space import ParameterSpace, SpaceSpec
from gaitctl.core.trial import Execution, TrialContext
from gaitctl.rigs.trackers.manual import ManualTracker, ManualTrackerConfig
from gaitctl.rigs.trackers.sim import SimTracker, SimTrackerConfig

SPACE = ParameterSpace.from_spec(SpaceSpec.model_validate({"dimensions": {"B_max": {"value": 10, "unit": "mT"},
                                                                          "f": {"value": 11, "unit": "Hz"}}}))
CONTEXT = TrialContext(trial=3, attempt=1, repeat=0, repeats=2, params={"B_max": 10, "f": 11})


class Terminal(io.StringIO):
    def isatty(self):
        return True


def manual(answers, tty=True):
    stdin = (Terminal if tty else io.StringIO)(answers)
    stdout = io.StringIO()
    return ManualTracker(ManualTrackerConfig(quantity="stride", unit="mm"), space=SPACE, stdin=stdin,
                         stdout=stdout), stdout


def test_manual_tracker_prompts_with_parameters_and_units_and_rereads_bad_answers():
    tracker, out = manual("abc\nnan\n1.75\n")
    tracker.connect()
    measurement = tracker.measure(Execution(), CONTEXT, np.random.default_rng(0))
    assert measurement.score == 1.75
    text = out.getvalue()
    assert "trial 3 repeat 1/2 [B_max=10 mT, f=11 Hz]" in text and "measured stride (mm)" in text
    assert "'abc' is not a number" in text and "'nan' is not a number" in text


def test_manual_tracker_fail_word_fails_the_attempt():
    tracker, _ = manual("fail\n")
    with pytest.raises(RobotFault, match="operator marked"):
        tracker.measure(Execution(), CONTEXT, np.random.default_rng(0))


def test_manual_tracker_without_a_terminal_or_at_end_of_input_needs_intervention():
    tracker, _ = manual("1.0\n", tty=False)
    with pytest.raises(InterventionRequired, match="not a terminal"):
        tracker.connect()
    tracker, _ = manual("")
    with pytest.raises(InterventionRequired, match="end of input"):
        tracker.measure(Execution(), CONTEXT, np.random.default_rng(0))
    tracker, _ = manual("x\n" * 5)
    with pytest.raises(InterventionRequired, match="no readable measurement after 5"):
        tracker.measure(Execution(), CONTEXT, np.random.default_rng(0))


def test_sim_tracker_adds_seeded_noise_to_the_truth():
    tracker = SimTracker(SimTrackerConfig(noise_std=0.1), space=SPACE)
    a = tracker.measure(Execution(truth=2.0), CONTEXT, np.random.default_rng(5))
    b = tracker.measure(Execution(truth=2.0), CONTEXT, np.random.default_rng(5))
    assert a.score == b.score != 2.0 and a.observations["truth"] == 2.0
    scores = [tracker.measure(Execution(truth=2.0), CONTEXT, np.random.default_rng(i)).score for i in range(2000)]
    assert np.mean(scores) == pytest.approx(2.0, abs=0.01) and np.std(scores) == pytest.approx(0.1, rel=0.1)


def test_sim_tracker_needs_a_robot_with_truth(write, monkeypatch):
    from gaitctl.core.errors import InputError
    from gaitctl.core.recipe import load_recipe
    from gaitctl.systems.functions.robot import FunctionRobot

    path = write("""
        name: x
        robot: {kind: function, target: "helpers:bump"}
        space: {dimensions: {x: {low: 0, high: 1}}}
        optimiser: {kind: random}
        budget: {trials: 1}
        """)
    monkeypatch.setattr(FunctionRobot, "has_truth", classmethod(lambda cls, config: False))
    with pytest.raises(InputError, match="reads a simulator's ground truth"):
        load_recipe(path)


def test_a_handshake_closed_earlier_in_a_round_is_not_read_again():
    """Under load one select reports both a new connection and bytes of the oldest handshake;
    when the new one closes the oldest (the pool is full), its bytes must not be read after."""
    import selectors
    import socket

    from gaitctl.rigs.trackers.wire import Admission, Gate

    listener = socket.create_server(("127.0.0.1", 0))
    refused = []
    gate = Gate(listener, Admission(max_handshakes=1, connects_per_s=1000, connect_burst=1000), 100, 5.0,
                hello=lambda line: None, serve=lambda sock, lines: None,
                refuse=lambda sock, reason: refused.append(reason))
    listener.setblocking(False)
    gate.selector.register(listener, selectors.EVENT_READ)
    with socket.create_connection(listener.getsockname()) as oldest:
        while not gate.pending:  # the first connection taken into the handshake pool
            gate.round(gate.selector.select(1.0))
        oldest.sendall(b"half a hello")
        with socket.create_connection(listener.getsockname()):
            events = []
            while len(events) < 2:  # the round that reports both
                events = gate.selector.select(1.0)
            gate.round(events)  # the new connection refuses the oldest; its bytes are then left alone
    assert refused == ["too many connections in handshake"] and len(gate.pending) == 1
    gate.selector.close()
    listener.close()
