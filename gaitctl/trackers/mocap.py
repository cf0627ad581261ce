"""Motion-capture positions streamed over UDP (one datagram per sample) or TCP (one line per
sample): {"body": {"marker": name, "t": seconds, "xyz": [x, y, z]}, "mac": hex}, where mac is
the HMAC-SHA256 of the body's compact JSON under the shared token. A bridge from the lab's
mocap system sends them with `send_sample`.

Hardening, as the IR tracker's: the receiver binds to loopback unless told otherwise; the
token comes from an owner-only file; samples over MAX_SAMPLE bytes, with a wrong MAC, with
non-finite numbers or of the wrong shape are counted and dropped (a TCP sender that overruns
the line cap or falls silent is hung up on); a sample older than `max_age_s` is a lost
marker, not a silent stale reading. Nothing a sender does stops the receiver.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import math
import socket
import threading
import time
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..background import Background
from ..errors import RobotFault, RobotLost
from ..trial import Execution, Measurement, TrialContext
from .base import Tracker
from .wire import LineReader, decode_strict, load_token

MAX_SAMPLE = 1024
_SILENT_SENDER_S = 5.0


def _mac(token: str, body: dict[str, Any]) -> str:
    payload = json.dumps(body, separators=(",", ":"), sort_keys=True, allow_nan=False).encode()
    return hmac.new(token.encode(), payload, hashlib.sha256).hexdigest()


def sample_message(token: str, marker: str, xyz: list[float], t: float | None = None) -> bytes:
    body = {"marker": marker, "t": time.time() if t is None else t, "xyz": [float(v) for v in xyz]}
    return json.dumps({"body": body, "mac": _mac(token, body)}).encode()


def send_sample(sock: socket.socket, address: tuple[str, int], token: str, marker: str,
                xyz: list[float], t: float | None = None) -> None:
    """One sample: a datagram on a UDP socket, a line on a connected TCP one."""
    message = sample_message(token, marker, xyz, t)
    if sock.type == socket.SOCK_DGRAM:
        sock.sendto(message, address)
    else:
        sock.sendall(message + b"\n")


class MocapReceiver(Background):
    def __init__(self, token: str, host: str = "127.0.0.1", port: int = 0, transport: str = "udp",
                 max_senders: int = 4):
        super().__init__()
        self.token = token
        self.transport = transport
        if transport == "udp":
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.sock.bind((host, port))
        else:
            self.sock = socket.create_server((host, port))
        self.sock.settimeout(0.1)
        self.address = self.sock.getsockname()[:2]
        self.latest: dict[str, tuple[float, np.ndarray]] = {}
        self.rejected = 0
        self._senders = threading.BoundedSemaphore(max_senders)

    def release(self) -> None:
        self.sock.close()

    def work(self) -> None:
        while not self.stopping.is_set():
            try:
                if self.transport == "udp":
                    self._take(self.sock.recv(MAX_SAMPLE + 1))
                else:
                    self._accept(self.sock.accept()[0])
            except TimeoutError:
                continue
            except OSError:
                return

    def _accept(self, conn: socket.socket) -> None:
        if not self._senders.acquire(blocking=False):
            conn.close()
            return
        threading.Thread(target=self._serve, args=(conn,), daemon=True).start()

    def _serve(self, conn: socket.socket) -> None:
        try:
            conn.settimeout(_SILENT_SENDER_S)
            lines = LineReader(conn, MAX_SAMPLE)
            while not self.stopping.is_set():
                line = lines.read()
                if line is None:
                    return
                self._take(line)
        except (ValueError, OSError):
            self.rejected += 1
        finally:
            conn.close()
            self._senders.release()

    def _take(self, sample: bytes) -> None:
        try:
            marker, t, xyz = self._parse(sample)
        except (ValueError, TypeError, KeyError, UnicodeDecodeError):
            self.rejected += 1
            return
        self.latest[marker] = (t, xyz)

    def _parse(self, sample: bytes) -> tuple[str, float, np.ndarray]:
        if len(sample) > MAX_SAMPLE:
            raise ValueError("sample too large")
        message = decode_strict(sample)
        body, mac = message["body"], message["mac"]
        if not isinstance(body, dict) or not isinstance(mac, str) or not hmac.compare_digest(_mac(self.token, body), mac):
            raise ValueError("bad MAC")
        marker, t, xyz = body["marker"], body["t"], body["xyz"]
        if not isinstance(marker, str) or not isinstance(xyz, list) or len(xyz) != 3:
            raise ValueError("bad shape")
        values = [float(v) for v in [t, *xyz] if not isinstance(v, bool)]
        if len(values) != 4 or not all(math.isfinite(v) for v in values):
            raise ValueError("not finite")
        return marker, values[0], np.array(values[1:])

    def position(self, marker: str, max_age_s: float) -> np.ndarray:
        sample = self.latest.get(marker)
        if sample is None:
            raise RobotLost(f"motion capture has not seen marker {marker!r}")
        age = time.time() - sample[0]
        if age > max_age_s:
            raise RobotLost(f"marker {marker!r} was last seen {age:.2f} s ago")
        return sample[1]


class MocapConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    marker: str = Field(description="the marker whose displacement is the score")
    transport: Literal["udp", "tcp"] = Field("udp", description="datagrams, or lines on TCP connections")
    host: str = "127.0.0.1"
    port: int = Field(ge=1, le=65535)
    token_file: str = Field(description="file holding the shared token, readable only by its owner")
    max_age_s: float = Field(0.5, gt=0, description="older samples count as a lost marker")


class MocapTracker(Tracker):
    """Score: how far (mm) the marker moved between the start and the end of the execution."""

    Config = MocapConfig

    @classmethod
    def score_unit(cls, config: MocapConfig) -> str:
        return "mm"

    def connect(self) -> None:
        c = self.config
        self.receiver = MocapReceiver(load_token(c.token_file), c.host, c.port, c.transport).__enter__()

    def begin(self, context: TrialContext) -> None:
        self._start = self.receiver.position(self.config.marker, self.config.max_age_s).copy()

    def measure(self, execution: Execution, context: TrialContext, rng: np.random.Generator) -> Measurement:
        end = self.receiver.position(self.config.marker, self.config.max_age_s)
        return Measurement(float(np.linalg.norm(end - self._start)),
                           {**execution.observations, "start_xyz": self._start.tolist(), "end_xyz": end.tolist()},
                           execution.artifacts)

    def close(self) -> None:
        receiver = getattr(self, "receiver", None)
        if receiver is not None:
            receiver.__exit__(None, None, None)
