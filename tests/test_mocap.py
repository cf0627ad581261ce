"""Motion capture over UDP and TCP: authenticated samples, hostile senders, stale markers."""

import json
import os
import random
import select
import socket
import time

import numpy as np
import pytest
from slowloris import SlowLoris, connect_from
from typer.testing import CliRunner

from gaitctl.apps.cli import app
from gaitctl.core.errors import RobotFault
from gaitctl.core.trial import Execution, TrialContext
from gaitctl.rigs.trackers.mocap import MAX_SAMPLE, MocapReceiver, MocapSender, MocapTracker

TOKEN = "mocap-token-0123456789abcdef"
BRIDGES: dict[str, MocapSender] = {}


def send_sample(sock, address, token, marker, xyz, t=None):
    """As the lab's bridge sends: one numbered sender per token."""
    BRIDGES.setdefault(token, MocapSender(token)).send(sock, address, marker, xyz, t)


@pytest.fixture
def receiver():
    with MocapReceiver(TOKEN) as running:
        yield running


@pytest.fixture
def sender():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield sock
    sock.close()


def settle(receiver, marker, expected=None, timeout=2.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        sample = receiver.latest.get(marker)
        if sample is not None and (expected is None or np.allclose(sample[1], expected)):
            return
        time.sleep(0.01)
    raise AssertionError(f"marker {marker} never arrived as {expected}")


def test_authenticated_samples_update_the_marker(receiver, sender):
    assert receiver.address[0] == "127.0.0.1"
    send_sample(sender, receiver.address, TOKEN, "tip", [1.0, 2.0, 3.0])
    settle(receiver, "tip", [1, 2, 3])
    assert np.allclose(receiver.position("tip", 1.0), [1, 2, 3])


def test_forged_oversized_and_non_finite_datagrams_are_dropped(receiver, sender):
    send_sample(sender, receiver.address, "the-wrong-token-entirely", "tip", [9, 9, 9])
    body = {"marker": "tip", "t": time.time(), "xyz": [1, 2, 3]}
    sender.sendto(json.dumps({"body": body, "mac": "00" * 32}).encode(), receiver.address)
    sender.sendto(b'{"body": {"marker": "tip", "t": NaN, "xyz": [1, 2, 3]}, "mac": "x"}', receiver.address)
    sender.sendto(b"x" * (MAX_SAMPLE + 50), receiver.address)
    chooser = random.Random(3)
    for _ in range(200):
        sender.sendto(bytes(chooser.randrange(256) for _ in range(chooser.randint(1, 300))), receiver.address)
    send_sample(sender, receiver.address, TOKEN, "tip", [4.0, 5.0, 6.0])
    settle(receiver, "tip", [4, 5, 6])
    assert receiver.rejected >= 203 and "tip" in receiver.latest


def test_a_stale_or_unseen_marker_is_a_fault(sender):
    with MocapReceiver(TOKEN, window_s=10.0) as receiver:
        with pytest.raises(RobotFault, match="has not seen marker 'base'"):
            receiver.position("base", 1.0)
        send_sample(sender, receiver.address, TOKEN, "base", [0, 0, 0], t=time.time() - 5)
        settle(receiver, "base")
        with pytest.raises(RobotFault, match="last seen 5"):
            receiver.position("base", 0.5)


def test_the_tracker_scores_the_marker_displacement(tmp_path, sender):
    token = tmp_path / "token"
    token.write_text(TOKEN)
    os.chmod(token, 0o600)
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    tracker = MocapTracker(MocapTracker.Config(marker="tip", port=port, token_file=str(token)), space=None)
    tracker.connect()
    try:
        address = ("127.0.0.1", port)
        send_sample(sender, address, TOKEN, "tip", [0.0, 0.0, 0.0])
        settle(tracker.receiver, "tip", [0, 0, 0])
        context = TrialContext(0, 1, 0, 1, {})
        tracker.begin(context)
        send_sample(sender, address, TOKEN, "tip", [30.0, 40.0, 0.0])
        settle(tracker.receiver, "tip", [30, 40, 0])
        measurement = tracker.measure(Execution(), context, np.random.default_rng(0))
    finally:
        tracker.close()
    assert measurement.score == pytest.approx(50.0)
    assert measurement.observations["end_xyz"] == [30.0, 40.0, 0.0]
    samples = measurement.raw["mocap_tip"].values  # the marker's samples during the execution
    assert samples[-1, 1:].tolist() == [30.0, 40.0, 0.0] and samples[0, 0] >= 0.0


# -- over TCP ---------------------------------------------------------------------------------------------

@pytest.fixture
def tcp_receiver():
    # the tests' clients all share 127.0.0.1: its limits are not what most of them test
    with MocapReceiver(TOKEN, transport="tcp", per_address=25, connects_per_s=1000, connect_burst=1000) as running:
        yield running


def test_samples_stream_as_lines_over_tcp(tcp_receiver):
    with socket.create_connection(tcp_receiver.address, timeout=2) as sock:
        for x in range(5):
            send_sample(sock, tcp_receiver.address, TOKEN, "tip", [float(x), 0.0, 1.0])
        settle(tcp_receiver, "tip", [4, 0, 1])
        sock.sendall(b'{"body": {"marker": "tip", "t": Infinity, "xyz": [1, 2, 3]}, "mac": "x"}\n')
        send_sample(sock, tcp_receiver.address, "the-wrong-token-entirely", "tip", [9, 9, 9])
        send_sample(sock, tcp_receiver.address, TOKEN, "tip", [7.0, 7.0, 7.0])
        settle(tcp_receiver, "tip", [7, 7, 7])
    assert tcp_receiver.rejected == 2


def test_a_tcp_sender_overrunning_the_line_cap_is_hung_up_on_and_others_go_on(tcp_receiver):
    with socket.create_connection(tcp_receiver.address, timeout=2) as hostile:
        hostile.sendall(b"x" * (4 * MAX_SAMPLE))
        try:
            assert hostile.recv(16) == b""  # the receiver closed it...
        except ConnectionResetError:
            pass  # ...or reset it, with the unread bytes still queued
    chooser = random.Random(5)
    for _ in range(20):
        with socket.create_connection(tcp_receiver.address, timeout=2) as noisy:
            noisy.sendall(bytes(chooser.randrange(256) for _ in range(chooser.randint(1, 200))) + b"\n")
    with socket.create_connection(tcp_receiver.address, timeout=2) as honest:
        send_sample(honest, tcp_receiver.address, TOKEN, "tip", [1.0, 2.0, 3.0])
        settle(tcp_receiver, "tip", [1, 2, 3])
    assert tcp_receiver.rejected >= 21


def test_deep_json_does_not_stop_the_receiver(receiver, sender):
    sender.sendto(b"[" * 1000, receiver.address)  # one unauthenticated kilobyte of brackets
    sender.sendto(b'{"body": ' * 120 + b"1" + b"}" * 120, receiver.address)
    send_sample(sender, receiver.address, TOKEN, "tip", [1.0, 1.0, 1.0])
    settle(receiver, "tip", [1, 1, 1])
    assert receiver.rejected == 2


def test_replays_and_samples_outside_the_time_window_are_refused(receiver, sender):
    bridge = MocapSender(TOKEN)
    old = bridge.message("tip", [1.0, 0.0, 0.0])
    bridge.send(sender, receiver.address, "tip", [2.0, 0.0, 0.0])
    settle(receiver, "tip", [2, 0, 0])
    sender.sendto(old, receiver.address)  # an attacker replays a captured, older sample
    bridge.send(sender, receiver.address, "tip", [3.0, 0.0, 0.0], t=time.time() + 5)  # from the future
    bridge.send(sender, receiver.address, "tip", [4.0, 0.0, 0.0], t=time.time() - 5)  # long past
    fresh = bridge.message("tip", [5.0, 0.0, 0.0])
    sender.sendto(fresh, receiver.address)
    settle(receiver, "tip", [5, 0, 0])
    sender.sendto(fresh, receiver.address)  # the fresh one replayed at once
    other = MocapSender(TOKEN)  # a second camera bridge numbers its own samples
    other.send(sender, receiver.address, "base", [0.0, 0.0, 0.0])
    settle(receiver, "base", [0, 0, 0])
    assert receiver.rejected == 4 and np.allclose(receiver.latest["tip"][1], [5, 0, 0])


def test_a_trickling_tcp_sender_is_hung_up_on_and_one_address_cannot_take_every_slot():
    with MocapReceiver(TOKEN, transport="tcp", per_address=2, max_clients=4, line_s=0.5) as receiver:
        tricklers = [socket.create_connection(receiver.address, timeout=10) for _ in range(2)]
        third = socket.create_connection(receiver.address, timeout=10)
        assert third.recv(16) == b""  # closed at once: this address has its share
        began = time.monotonic()
        for trickler in tricklers:
            trickler.sendall(b"{")  # a byte, then silence: less than a line within line_s
        for trickler in tricklers:
            try:
                assert trickler.recv(16) == b""
            except ConnectionResetError:
                pass
        assert time.monotonic() - began < 5
        deadline = time.monotonic() + 10
        while "tip" not in receiver.latest and time.monotonic() < deadline:  # the slots are free again
            try:
                with socket.create_connection(receiver.address, timeout=2) as honest:
                    send_sample(honest, receiver.address, TOKEN, "tip", [1.0, 2.0, 3.0])
                    settle(receiver, "tip", [1, 2, 3], timeout=1.0)
            except (OSError, AssertionError):
                time.sleep(0.05)
        assert np.allclose(receiver.latest["tip"][1], [1, 2, 3])
        for sock in tricklers + [third]:
            sock.close()


# -- who may hold a TCP connection --------------------------------------------------------------------------

GENUINE = MocapSender(TOKEN)


def delivered(receiver, source: str, x: float) -> bool:
    """Whether a sample sent from `source` is taken: waits for it in the receiver's latest
    positions, or for the receiver to hang up on it (30 s only guard against a hang)."""
    guard = time.monotonic() + 30
    with connect_from(source, receiver.address) as sock:
        try:
            GENUINE.send(sock, receiver.address, "tip", [x, 0.0, 0.0])
            while not select.select([sock], [], [], 0.01)[0]:  # nothing to read while the connection holds
                sample = receiver.latest.get("tip")
                if sample is not None and sample[1][0] == x:
                    return True
                assert time.monotonic() < guard, "neither taken nor hung up on"
            assert not sock.recv(16), "the receiver never writes"
            return False
        except ConnectionResetError:
            return False


def test_a_reconnecting_two_address_slow_loris_cannot_keep_a_genuine_tcp_sender_out():
    with MocapReceiver(TOKEN, transport="tcp") as receiver, SlowLoris(receiver.address) as loris:
        for attempt in range(20):
            # each from an address of its own: the genuine sender's connect rate is not at stake
            assert delivered(receiver, f"127.0.1.{attempt + 1}", float(attempt)), f"attempt {attempt}"
            assert loris.wait_opened(8 + attempt + 1)  # the receiver has dropped a silent one, which came back


def test_the_allow_list_closes_tcp_connections_and_drops_datagrams_from_elsewhere(sender):
    with MocapReceiver(TOKEN, transport="tcp", allow=["127.0.0.2/32", "127.0.2.0/24"]) as receiver:
        assert not delivered(receiver, "127.0.0.3", 1.0)
        assert delivered(receiver, "127.0.0.2", 2.0) and delivered(receiver, "127.0.2.9", 3.0)
        assert receiver.rejected == 0  # the refused one was never read
    with MocapReceiver(TOKEN, allow=["127.0.0.2"]) as receiver:
        sender.bind(("127.0.0.3", 0))
        send_sample(sender, receiver.address, TOKEN, "tip", [4.0, 0.0, 0.0])
        allowed = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        allowed.bind(("127.0.0.2", 0))
        send_sample(allowed, receiver.address, TOKEN, "tip", [5.0, 0.0, 0.0])
        settle(receiver, "tip", [5, 0, 0])
        allowed.close()
        assert receiver.rejected == 1


def test_bad_admission_options_are_refused_at_their_field(write):
    recipe = write("""
        name: mocap
        robot: {kind: function, target: "helpers:bump"}
        tracker:
          kind: mocap
          marker: tip
          transport: tcp
          port: 5000
          token_file: token
          allow: [10.0.0.0/8, 10.0.0.1/8]
          connects_per_s: 0
          max_handshakes: 0
        space: {dimensions: {x: {low: 0, high: 1}}}
        optimiser: {kind: random}
        budget: {trials: 1}
        """)
    result = CliRunner().invoke(app, ["validate", str(recipe)])
    assert result.exit_code == 2
    for line, fragment in ((9, "tracker.allow[1]: not an address or CIDR network (10.0.0.1/8 has host bits set)"),
                           (10, "tracker.connects_per_s"), (11, "tracker.max_handshakes")):
        assert f"{recipe}:{line}:" in result.stderr and fragment in result.stderr, result.stderr
    profile = write("""
        rig: sim
        kind: sim
        simulated: true
        tracker: {kind: mocap, marker: tip, transport: tcp, port: 5000, token_file: token, per_address: -1}
        """, "profile.yaml")
    result = CliRunner().invoke(app, ["rig", "check", str(profile)])
    assert result.exit_code == 2 and f"{profile}:4:" in result.stderr
    assert "tracker.per_address: Input should be greater than or equal to 1" in result.stderr, result.stderr


def test_admission_options_other_than_allow_on_udp_are_a_warning(write):
    recipe = write("""
        name: mocap
        robot: {kind: function, target: "helpers:bump"}
        tracker: {kind: mocap, marker: tip, port: 5000, token_file: token, allow: [10.0.0.0/8], handshake_s: 1}
        space: {dimensions: {x: {low: 0, high: 1}}}
        optimiser: {kind: random}
        budget: {trials: 1}
        """)
    result = CliRunner().invoke(app, ["validate", str(recipe)])
    assert result.exit_code == 0
    assert result.stderr.count("warning:") == 1
    assert f"{recipe}:3:" in result.stderr and "tracker.handshake_s: handshake_s applies to transport tcp only" \
        in result.stderr


def test_the_tracker_hands_its_admission_options_to_its_tcp_receiver(tmp_path):
    token = tmp_path / "token"
    token.write_text(TOKEN)
    os.chmod(token, 0o600)
    with socket.create_server(("127.0.0.1", 0)) as probe:
        port = probe.getsockname()[1]
    config = MocapTracker.Config(marker="tip", transport="tcp", port=port, token_file=str(token),
                                 allow=["127.0.0.2"], connect_burst=1, connects_per_s=0.001)
    tracker = MocapTracker(config, space=None)
    tracker.connect()
    try:
        assert not delivered(tracker.receiver, "127.0.0.3", 1.0)
        assert [delivered(tracker.receiver, "127.0.0.2", x) for x in (2.0, 3.0)] == [True, False]
    finally:
        tracker.close()
