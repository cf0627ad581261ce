"""Motion-capture positions streamed over UDP (one datagram per sample) or TCP (one line per
sample): {"body": {"marker": name, "t": seconds, "xyz": [x, y, z], "sender": id, "seq": n},
"mac": hex}, where mac is the HMAC-SHA256 of the body's compact JSON under the shared token.
A bridge from the lab's mocap system sends them with a `MocapSender`.

Hardening, as the IR tracker's: the receiver binds to loopback unless told otherwise; the
token comes from an owner-only file; samples over MAX_SAMPLE bytes, nested deeper than
MAX_DEPTH, with a wrong MAC, with non-finite numbers or of the wrong shape are counted and
dropped. Replays are refused: each sender numbers its samples, and a sample whose number is
not above the last one seen from that sender is dropped; so is one whose time `t` lies more
than `window_s` from the receiver's clock, in the past or the future. That needs the two
clocks in step (chrony or PTP on both machines, within a few ms; docs/rigs.md). A TCP sender
must send a complete line within `line_s` (a trickle of bytes does not hold the connection),
and one that overruns the line cap is hung up on; TCP connections pass `wire.Gate` (only
from `allow`, at most `connects_per_s` per address, and a sender slot only once the first
line, within `handshake_s`, is an accepted sample), and datagrams from outside `allow` are
dropped. A sample older than `max_age_s` is a lost marker, not a silent stale reading.
Nothing a sender does stops the receiver or another sender.

With `record`, the tracker keeps every sample of those markers from `begin` to `measure` and
hands them on as the `tips` artifact (t, x, y per marker), resampled to `record_hz`: the soft
arm's forward models train on it. Its score is then minus the tracking error against the
positions the robot was to reach, `execution.observations["targets"]` ({"t": times, "xy":
rows of x, y per marker, null where free}); the clocks of robot and mocap are taken to agree.
"""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import itertools
import json
import math
import os
import socket
import threading
import time
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.background import Background
from gaitctl.core.errors import RobotLost
from gaitctl.core.registry import Inapplicable
from gaitctl.core.tracker import Tracker
from gaitctl.core.trial import Execution, Measurement, Series, TrialContext

from .marker_tracking import displacement, recorded_tips
from .wire import Admission, Gate, LineReader, allowed, decode_strict, load_token

MAX_SAMPLE = 1024
_LINE_S = 5.0


def _mac(token: str, body: dict[str, Any]) -> str:
    payload = json.dumps(body, separators=(",", ":"), sort_keys=True, allow_nan=False).encode()
    return hmac.new(token.encode(), payload, hashlib.sha256).hexdigest()


class MocapSender:
    """Signs and numbers one sender's samples (a sender id is unique per bridge process)."""

    def __init__(self, token: str, sender: str | None = None):
        self.token = token
        self.sender = sender or f"{socket.gethostname()}:{os.getpid()}:{id(self):x}"
        self._seq = itertools.count(1)

    def message(self, marker: str, xyz: list[float], t: float | None = None) -> bytes:
        body = {"marker": marker, "t": time.time() if t is None else t, "xyz": [float(v) for v in xyz],
                "sender": self.sender, "seq": next(self._seq)}
        return json.dumps({"body": body, "mac": _mac(self.token, body)}).encode()

    def send(self, sock: socket.socket, address: tuple[str, int], marker: str, xyz: list[float],
             t: float | None = None) -> None:
        """One sample: a datagram on a UDP socket, a line on a connected TCP one."""
        message = self.message(marker, xyz, t)
        if sock.type == socket.SOCK_DGRAM:
            sock.sendto(message, address)
        else:
            sock.sendall(message + b"\n")


class MocapReceiver(Background):
    """Takes the samples of `MocapSender`s. Over TCP, a connection is one sender's: it holds a
    sender slot once its first line is an accepted sample (the handshake, `wire.Gate`), and
    `admission` holds the options of `wire.Admission`; `allow` also filters UDP datagrams."""

    def __init__(self, token: str, host: str = "127.0.0.1", port: int = 0, transport: str = "udp",
                 window_s: float = 1.0, line_s: float = _LINE_S, **admission: Any):
        super().__init__()
        self.token = token
        self.transport = transport
        self.window_s, self.line_s = window_s, line_s
        self.admission = Admission(**admission)
        self._networks = self.admission.networks()
        self.last_seq: dict[str, int] = {}
        self._take_lock = threading.Lock()
        if transport == "udp":
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.bind((host, port))
            self.sock.settimeout(0.1)
        else:
            self.sock = socket.create_server((host, port))
            self._gate = Gate(self.sock, self.admission, MAX_SAMPLE, min(self.admission.handshake_s, line_s),
                              self._keep, self._serve, self._refuse)
        self.address = self.sock.getsockname()[:2]
        self.latest: dict[str, tuple[float, np.ndarray]] = {}
        self.recording: dict[str, list[tuple[float, np.ndarray]]] | None = None  # marker -> samples
        self.rejected = 0

    def release(self) -> None:
        self.sock.close()

    def work(self) -> None:
        if self.transport == "tcp":
            self._gate.run(self.stopping)
            return
        while not self.stopping.is_set():
            try:
                sample, (address, *_) = self.sock.recvfrom(MAX_SAMPLE + 1)
            except TimeoutError:
                continue
            except OSError:
                return
            if allowed(self._networks, address):
                self._take(sample)
            else:
                self.rejected += 1

    def _refuse(self, conn: socket.socket, reason: str) -> None:
        self.rejected += 1

    def _serve(self, conn: socket.socket, lines: LineReader) -> None:
        try:
            while not self.stopping.is_set():
                line = lines.read(within=self.line_s)
                if line is None:
                    return
                self._take(line)
        except (ValueError, OSError):
            self.rejected += 1

    def _take(self, sample: bytes) -> None:
        try:
            self._keep(sample)
        except ValueError:
            self.rejected += 1

    def _keep(self, sample: bytes) -> None:
        """Keep `sample`, or raise ValueError saying why not."""
        try:
            marker, t, xyz, sender, seq = self._parse(sample)
        except (TypeError, KeyError, OverflowError) as exc:  # a wrong shape, an integer beyond float
            raise ValueError(f"bad sample: {exc!r}") from None
        with self._take_lock:  # TCP senders are served in threads of their own
            if seq <= self.last_seq.get(sender, 0) or abs(time.time() - t) > self.window_s:
                raise ValueError("a replay, or a time outside the window")
            self.last_seq[sender] = seq
            self.latest[marker] = (t, xyz)
            recording = self.recording
            if recording is not None and marker in recording:
                recording[marker].append((t, xyz))

    def record(self, markers: list[str]) -> None:
        """Keep every sample of `markers` from now on (until `recorded`)."""
        self.recording = {m: [] for m in markers}

    def recorded(self) -> dict[str, list[tuple[float, np.ndarray]]]:
        """The samples kept since `record`, and stop keeping them."""
        recording, self.recording = self.recording or {}, None
        return recording

    def _parse(self, sample: bytes) -> tuple[str, float, np.ndarray, str, int]:
        if len(sample) > MAX_SAMPLE:
            raise ValueError("sample too large")
        message = decode_strict(sample)
        body, mac = message["body"], message["mac"]
        if not isinstance(body, dict) or not isinstance(mac, str) or not hmac.compare_digest(
                _mac(self.token, body).encode(), mac.encode("utf-8", "replace")):
            raise ValueError("bad MAC")
        marker, t, xyz, sender, seq = body["marker"], body["t"], body["xyz"], body["sender"], body["seq"]
        if not isinstance(marker, str) or not isinstance(xyz, list) or len(xyz) != 3 or not isinstance(sender, str) \
                or not isinstance(seq, int) or isinstance(seq, bool):
            raise ValueError("bad shape")
        values = [float(v) for v in [t, *xyz] if not isinstance(v, bool)]
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise ValueError("not finite")
        return marker, values[0], np.array(values[1:]), sender, seq

    def position(self, marker: str, max_age_s: float) -> np.ndarray:
        sample = self.latest.get(marker)
        if sample is None:
            raise RobotLost(f"motion capture has not seen marker {marker!r}")
        age = time.time() - sample[0]
        if age > max_age_s:
            raise RobotLost(f"marker {marker!r} was last seen {age:.2f} s ago")
        return sample[1]


class _MocapOptions(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    marker: str = Field(description="the marker whose displacement is the score")
    transport: Literal["udp", "tcp"] = Field("udp", description="datagrams, or lines on TCP connections")
    host: str = "127.0.0.1"
    port: int = Field(ge=1, le=65535)
    token_file: str = Field(description="file holding the shared token, readable only by its owner")
    max_age_s: float = Field(0.5, gt=0, description="older samples count as a lost marker")
    window_s: float = Field(1.0, gt=0, description="samples stamped further from this clock are refused "
                                                   "(the sender's clock must be in step: chrony or PTP)")
    record: list[str] = Field(default_factory=list,
                              description="markers whose XY is recorded through each execution (the `tips` artifact)")
    record_hz: float = Field(100.0, ge=100, le=2000, description="rate the recording is resampled to")


class MocapConfig(Admission, _MocapOptions):  # its own options first, then its TCP server's admission
    model_config = ConfigDict(extra="forbid", frozen=True)


class MocapTracker(Tracker):
    """Score: how far (mm) the marker moved between the start and the end of the execution;
    with `record`, minus the tracking error (mm^2) of the recorded markers."""

    Config = MocapConfig

    @classmethod
    def score_unit(cls, config: MocapConfig) -> str:
        return "mm"

    @classmethod
    def inapplicable(cls, config: MocapConfig) -> list[Inapplicable]:
        """The TCP server's admission options over udp: warned, not refused, since a test or a
        probe may mean them."""
        if config.transport == "tcp":
            return []
        return [Inapplicable(name, "transport: udp", f"{name} applies to transport tcp only; over udp only allow "
                             "filters", refused=False)
                for name in sorted(config.model_fields_set & set(Admission.model_fields) - {"allow"})]

    def connect(self) -> None:
        c = self.config
        self.receiver = MocapReceiver(load_token(c.token_file), c.host, c.port, c.transport, window_s=c.window_s,
                                      **c.model_dump(include=set(Admission.model_fields))).__enter__()

    def begin(self, context: TrialContext) -> None:
        self._start = self._first_position().copy()
        self._began = time.time()
        self.receiver.record(list(dict.fromkeys([self.config.marker, *self.config.record])))  # raw samples too

    def _first_position(self) -> np.ndarray:
        """The marker's position; just after `connect` the receiver may not have heard the stream
        yet, and a streaming system's next sample is due within max_age_s, so that long is waited."""
        deadline = time.monotonic() + self.config.max_age_s
        while self.config.marker not in self.receiver.latest and time.monotonic() < deadline:
            time.sleep(0.005)
        return self.receiver.position(self.config.marker, self.config.max_age_s)

    def measure(self, execution: Execution, context: TrialContext, rng: np.random.Generator) -> Measurement:
        samples = self.receiver.recorded()
        raw = {f"mocap_{marker}": Series(("t_s", "x_mm", "y_mm", "z_mm"),
                                         np.array([(t - self._began, *xyz) for t, xyz in kept]).reshape(-1, 4))
               for marker, kept in samples.items()}
        if self.config.record:
            measured = recorded_tips(execution, samples, self._began, time.time(), self.config.record,
                                     self.config.record_hz, self.config.max_age_s)
        else:
            measured = displacement(execution, self._start,
                                    self.receiver.position(self.config.marker, self.config.max_age_s))
        return dataclasses.replace(measured, raw=raw)

    def close(self) -> None:
        receiver = getattr(self, "receiver", None)
        if receiver is not None:
            receiver.__exit__(None, None, None)
