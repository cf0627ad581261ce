"""The IR tracker's server and client over loopback: handshake, limits, hostile input."""

import json
import os
import random
import socket
import threading
import time

import numpy as np
import pytest
from slowloris import SlowLoris, connect_from

from gaitctl.core.errors import GaitctlError, InputError, RobotFault
from gaitctl.core.trial import Execution, TrialContext
from gaitctl.rigs.trackers.wiitrack import HELLO, MAX_LINE, WiiTrackClient, WiiTrackServer, WiiTrackTracker
from gaitctl.rigs.trackers.wire import ConnectRate, LineReader, load_token

TOKEN = "s3cret-token-0123456789"


class Led:
    """A robot LED walking across the camera frame."""

    def __init__(self):
        self.x, self.y, self.visible = 100.0, 200.0, True

    def __call__(self):
        return self.x, self.y, self.visible


@pytest.fixture
def server():
    led = Led()
    # the tests' clients all share 127.0.0.1: its connect rate is not what most of them test
    with WiiTrackServer(led, TOKEN, timeout=1.0, connects_per_s=1000, connect_burst=1000) as running:
        running.led = led
        yield running


def raw(server, data: bytes, read=True) -> bytes:
    with socket.create_connection(server.address, timeout=2) as sock:
        sock.sendall(data)
        if not read:
            return b""
        try:
            sock.shutdown(socket.SHUT_WR)
        except OSError:  # the server has already answered and dropped the connection
            pass
        chunks = []
        while True:
            try:
                chunk = sock.recv(65536)
            except OSError:
                break
            if not chunk:
                break
            chunks.append(chunk)
        return b"".join(chunks)


def test_binds_to_loopback_by_default(server):
    assert server.address[0] == "127.0.0.1"


def test_handshake_and_positions(server):
    client = WiiTrackClient(*server.address, TOKEN)
    assert client.position() == (100.0, 200.0)
    server.led.x = 350.5
    assert client.position() == (350.5, 200.0)
    server.led.visible = False
    with pytest.raises(RobotFault, match="cannot see"):
        client.position()
    client.close()


def test_a_wrong_token_is_refused(server):
    with pytest.raises(GaitctlError, match="refused the connection"):
        WiiTrackClient(*server.address, "not-the-token-at-all")


def serves(server, timeout: float = 10.0) -> bool:
    """Whether an honest client gets a position before `timeout` (the server's threads for the
    clients before it may still be closing on a loaded machine, holding their address's slots)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            return WiiTrackClient(*server.address, TOKEN).position() == (100.0, 200.0)
        except (GaitctlError, RobotFault):
            time.sleep(0.05)
    return False


@pytest.mark.parametrize("payload, answer", [
    (b"garbage\n", "Expecting value"),
    (json.dumps({"hello": HELLO, "token": TOKEN}).encode() + b"\n" + b'{"get": NaN}\n', "NaN is not allowed"),
    (json.dumps({"hello": HELLO, "token": TOKEN}).encode() + b"\n" + b'{"get": "secrets"}\n', "unknown request"),
    (b"x" * (MAX_LINE + 10) + b"\n", "longer than"),
    (b"[1, 2, 3]\n", "expected a JSON object"),
    (b"\xff\xfe\n", "Expecting value"),
    (json.dumps({"hello": HELLO, "token": TOKEN}).encode() + b"\n" + b'{"get": 1e999}\n', "not a finite number"),
])
def test_malformed_input_is_answered_and_dropped(server, payload, answer):
    reply = raw(server, payload)
    assert answer in reply.decode(errors="replace")
    assert WiiTrackClient(*server.address, TOKEN).position() == (100.0, 200.0)  # still serving


def test_fuzzing_never_takes_the_server_down(server):
    chooser = random.Random(11)
    pieces = [b"{", b"}", b'"hello"', b":", HELLO.encode(), TOKEN.encode(), b"\n", b"\x00", b"NaN", b"1e999",
              b'{"get": "position"}', b" " * 100, bytes(range(256))]
    for _ in range(150):
        payload = b"".join(chooser.choice(pieces) for _ in range(chooser.randint(1, 12)))
        raw(server, payload, read=chooser.random() < 0.5)
    assert serves(server)
    assert server.errors > 50


def test_a_silent_client_times_out_and_frees_its_slot():
    with WiiTrackServer(Led(), TOKEN, timeout=0.3, max_clients=1) as server:
        silent = socket.create_connection(server.address)
        silent.settimeout(30)
        told = b"".join(iter(lambda: silent.recv(1024), b""))  # until the server hangs up: its slot is free
        assert b"timed out" in told
        assert WiiTrackClient(*server.address, TOKEN).position() == (100.0, 200.0)
        silent.close()


def test_the_client_rejects_bad_positions_from_a_hostile_server():
    listener = socket.create_server(("127.0.0.1", 0))

    def serve():
        conn, _ = listener.accept()
        conn.recv(4096)
        conn.sendall(b'{"ok": true}\n')
        for reply in (b'{"x": 1e999, "y": 2, "visible": true}\n', b'{"x": 5000, "y": 2, "visible": true}\n',
                      b'{"x": "a", "y": 2, "visible": true}\n'):
            conn.recv(4096)
            conn.sendall(reply)
        conn.close()

    threading.Thread(target=serve, daemon=True).start()
    client = WiiTrackClient(*listener.getsockname()[:2], TOKEN)
    for message in ("1e999 is not a finite number", "outside the 1024x768 frame", "not two finite numbers"):
        with pytest.raises(RobotFault, match=message):
            client.position()
    listener.close()


def test_the_token_file_must_be_private(tmp_path):
    path = tmp_path / "token"
    path.write_text(TOKEN)
    os.chmod(path, 0o644)
    with pytest.raises(InputError, match="readable only by its owner"):
        load_token(path)
    os.chmod(path, 0o600)
    assert load_token(path) == TOKEN
    path.write_text("short")
    with pytest.raises(InputError, match="shorter than 16"):
        load_token(path)


def test_the_tracker_turns_two_positions_into_body_lengths_per_minute(server, tmp_path):
    token = tmp_path / "token"
    token.write_text(TOKEN)
    os.chmod(token, 0o600)
    config = WiiTrackTracker.Config(port=server.address[1], token_file=str(token))
    tracker = WiiTrackTracker(config, space=None)
    tracker.connect()
    context = TrialContext(0, 1, 0, 1, {})
    tracker.begin(context)
    server.led.x = 100.0 + 71.6 * 3  # three body lengths across the frame
    measurement = tracker.measure(Execution(observations={"duration_s": 10.0}), context, np.random.default_rng(0))
    tracker.close()
    assert measurement.score == pytest.approx(3 * 6 * 71.6 / config.pixels_per_body_length, rel=1e-9)
    assert measurement.observations["start_px"] == [100.0, 200.0]
    assert measurement.raw["wiitrack_led"].values[:, 1].tolist() == [100.0, 100.0 + 71.6 * 3]


def test_a_non_ascii_token_or_deep_json_is_refused_cleanly_and_only_that_client_goes(server):
    hello = json.dumps({"hello": HELLO, "token": "\u00e9t\u00e9-" + TOKEN}).encode() + b"\n"
    assert b"hello refused" in raw(server, hello)
    assert b"nested deeper" in raw(server, b"[" * 3000 + b"\n")
    deep_request = json.dumps({"hello": HELLO, "token": TOKEN}).encode() + b"\n" + b"{\"get\": " * 500 + b"\n"
    assert b"nested deeper" in raw(server, deep_request)
    assert serves(server)


def test_a_trickled_hello_is_cut_off_at_its_deadline_and_one_address_cannot_take_every_slot():
    with WiiTrackServer(Led(), TOKEN, timeout=5.0, handshake_s=0.5, per_address=2) as server:
        trickler = socket.create_connection(server.address, timeout=10)
        began = time.monotonic()
        hello = json.dumps({"hello": HELLO, "token": TOKEN}).encode() + b"\n"
        try:
            for byte in hello:  # one byte every 0.1 s: each within the per-read timeout, the whole too slow
                trickler.sendall(bytes([byte]))
                time.sleep(0.1)
        except OSError:
            pass  # hung up on mid-hello
        trickler.settimeout(10)
        reply = b""
        try:
            while chunk := trickler.recv(1024):
                reply += chunk
        except OSError:
            pass
        assert b'"ok"' not in reply and time.monotonic() - began < len(hello) * 0.1 + 1
        trickler.close()
        held = [socket.create_connection(server.address) for _ in range(2)]  # two slots from one address
        third = socket.create_connection(server.address, timeout=10)
        assert third.recv(16) == b""  # closed at once: the address has its share
        for sock in held + [third]:
            sock.close()
        assert serves(server)


# -- who may hold a connection ------------------------------------------------------------------------------

POSITION = {"x": 100.0, "y": 200.0, "visible": True}


def genuine(server, source: str) -> dict | str:
    """A client with the token, from `source`: its hello and one request, and the position the
    server answers with, else what it said or 'closed' when it hung up without a word."""
    with connect_from(source, server.address) as sock:
        lines = LineReader(sock, MAX_LINE)
        try:
            for request in ({"hello": HELLO, "token": TOKEN}, {"get": "position"}):
                sock.sendall(json.dumps(request).encode() + b"\n")
                line = lines.read()
                if line is None:
                    return "closed"
                reply = json.loads(line)
                if "error" in reply:
                    return reply["error"]
        except ConnectionResetError:
            return "closed"
    return {key: reply[key] for key in POSITION}


def test_a_reconnecting_two_address_slow_loris_cannot_keep_a_genuine_client_out():
    with WiiTrackServer(Led(), TOKEN) as server, SlowLoris(server.address) as loris:
        for attempt in range(20):
            # each from an address of its own: the genuine client's connect rate is not at stake
            assert genuine(server, f"127.0.1.{attempt + 1}") == POSITION, f"attempt {attempt}"
            assert loris.wait_opened(8 + attempt + 1)  # the server has dropped a silent one, which came back
    assert server.errors >= 20  # a silent connection is told its handshake timed out


def test_the_allow_list_closes_connections_from_elsewhere_at_accept():
    with WiiTrackServer(Led(), TOKEN, allow=["127.0.0.2", "127.0.2.0/24"]) as server:
        assert genuine(server, "127.0.0.3") == "closed"
        assert genuine(server, "127.0.3.1") == "closed"
        assert genuine(server, "127.0.0.2") == POSITION
        assert genuine(server, "127.0.2.200") == POSITION
        assert server.errors == 0  # those from elsewhere were never read


def test_connects_beyond_an_address_rate_are_closed_unread():
    with WiiTrackServer(Led(), TOKEN, connects_per_s=0.001, connect_burst=3) as server:
        assert [genuine(server, "127.0.0.5") for _ in range(4)] == [POSITION] * 3 + ["closed"]
        assert genuine(server, "127.0.0.6") == POSITION  # another address has connects of its own
        assert server.errors == 0


def test_the_connect_rate_refills_at_its_rate_up_to_its_burst():
    now = [0.0]
    rate = ConnectRate(per_s=2.0, burst=3, clock=lambda: now[0])
    assert [rate.take("a") for _ in range(4)] == [True, True, True, False]
    assert rate.take("b")
    now[0] = 0.5  # one connect's worth
    assert [rate.take("a") for _ in range(2)] == [True, False]
    now[0] = 100.0
    assert [rate.take("a") for _ in range(4)] == [True, True, True, False]  # no more than the burst


def test_a_full_handshake_pool_closes_its_oldest_connection_for_a_new_one():
    with WiiTrackServer(Led(), TOKEN, max_handshakes=2) as server:
        oldest, newer = (connect_from("127.0.0.7", server.address) for _ in range(2))
        assert genuine(server, "127.0.0.8") == POSITION
        assert b"too many connections in handshake" in b"".join(iter(lambda: oldest.recv(1024), b""))
        newer.sendall(json.dumps({"hello": HELLO, "token": TOKEN}).encode() + b"\n")
        assert LineReader(newer, MAX_LINE).read() == b'{"ok": true}'  # still in its handshake, and let in
        oldest.close()
        newer.close()
