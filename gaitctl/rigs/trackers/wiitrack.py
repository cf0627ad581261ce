"""The overhead IR tracker of QuadraTot (after its WiiTrackServer and WiiTrackClient): a Wii
remote on the ceiling sees an IR LED on the robot; a small server reports the LED's position.

Wire protocol: JSON objects, one per line, over TCP. The client opens with
{"hello": "gaitctl-wiitrack/1", "token": ...}; the server answers {"ok": true} or
{"error": ...} and hangs up. Then each {"get": "position"} is answered with
{"t": seconds, "x": px, "y": px, "visible": bool}.

Hardening: the server binds to loopback unless told otherwise; the token comes from a file
only its owner may read; lines are capped at MAX_LINE bytes and JSON at MAX_DEPTH levels;
strict JSON (NaN and Infinity refused). Connections pass `wire.Gate`: only from `allow`, at
most `connects_per_s` per address, and a client slot only once the whole hello has come,
within `handshake_s`; until then a connection holds none (silent ones cannot keep a client
out). Each request must come within `timeout`. A malformed or hostile client (a non-ASCII
token, deep JSON) is answered with an error and dropped, and never takes the server or
another client down.
"""

from __future__ import annotations

import contextlib
import hmac
import json
import math
import socket
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.background import Background
from gaitctl.core.errors import GaitctlError, RobotFault, RobotLost
from gaitctl.core.tracker import Tracker
from gaitctl.core.trial import Execution, Measurement, Series, TrialContext

from .wire import Admission, Gate, LineReader, decode_strict, load_token

HELLO = "gaitctl-wiitrack/1"
MAX_LINE = 4096
FRAME = (1024, 768)  # the Wii remote camera's resolution
Source = Callable[[], tuple[float, float, bool]]


def _send(sock: socket.socket, message: dict[str, Any]) -> None:
    sock.sendall(json.dumps(message, allow_nan=False).encode() + b"\n")


class WiiTrackServer(Background):
    """Serves positions from `source` (the Wii remote, or a simulation) to authenticated clients;
    `admission` holds the options of `wire.Admission` (who may connect, how often, how many)."""

    def __init__(self, source: Source, token: str, host: str = "127.0.0.1", port: int = 0,
                 timeout: float = 5.0, **admission: Any):
        super().__init__()
        self.source, self.token, self.timeout = source, token.encode(), timeout
        self.admission = Admission(**admission)
        self._listener = socket.create_server((host, port))
        self.address = self._listener.getsockname()[:2]
        self.errors = 0  # clients dropped for misbehaving
        self._gate = Gate(self._listener, self.admission, MAX_LINE, min(self.admission.handshake_s, timeout),
                          self._hello, self._serve, self._refuse)

    def release(self) -> None:
        self._listener.close()

    def work(self) -> None:
        self._gate.run(self.stopping)

    def _hello(self, line: bytes) -> None:
        hello = decode_strict(line)
        token = str(hello.get("token", "")).encode("utf-8", "replace")
        if hello.get("hello") != HELLO or not hmac.compare_digest(token, self.token):
            raise ValueError("hello refused")

    def _refuse(self, client: socket.socket, reason: str) -> None:
        self.errors += 1
        with contextlib.suppress(OSError):  # a client that is gone cannot be told
            _send(client, {"error": reason[:200]})

    def _serve(self, client: socket.socket, lines: LineReader) -> None:
        try:
            client.settimeout(self.timeout)
            _send(client, {"ok": True})
            while not self.stopping.is_set():
                line = lines.read(within=self.timeout)
                if line is None:
                    return
                if decode_strict(line).get("get") != "position":
                    raise ValueError("unknown request")
                x, y, visible = self.source()
                _send(client, {"t": time.time(), "x": float(x), "y": float(y), "visible": bool(visible)})
        except (ValueError, OSError) as exc:
            self._refuse(client, str(exc))


class WiiTrackClient:
    """One connection to a WiiTrackServer."""

    def __init__(self, host: str, port: int, token: str, timeout: float = 2.0):
        try:
            self.sock = socket.create_connection((host, port), timeout=timeout)
        except OSError as exc:
            raise GaitctlError(f"cannot reach the tracker at {host}:{port}: {exc}") from None
        self.sock.settimeout(timeout)
        self.lines = LineReader(self.sock, MAX_LINE)
        reply = self._ask({"hello": HELLO, "token": token})
        if not reply.get("ok"):
            self.close()
            raise GaitctlError(f"the tracker at {host}:{port} refused the connection: {reply.get('error')}")

    def _ask(self, message: dict[str, Any]) -> dict[str, Any]:
        try:
            _send(self.sock, message)
            line = self.lines.read()
            if line is None:
                raise RobotFault("the tracker closed the connection")
            return decode_strict(line)
        except (OSError, ValueError, UnicodeDecodeError) as exc:
            raise RobotFault(f"tracker link: {exc}") from None

    def position(self) -> tuple[float, float]:
        """The LED's position in camera pixels; RobotFault if it is not seen or the reply is bad."""
        reply = self._ask({"get": "position"})
        if "error" in reply:
            raise RobotFault(f"tracker: {reply['error']}")
        x, y = reply.get("x"), reply.get("y")
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in (x, y)):
            raise RobotFault(f"tracker sent a position that is not two finite numbers: {reply}")
        if not (0 <= x <= FRAME[0] and 0 <= y <= FRAME[1]):
            raise RobotLost(f"tracker position ({x}, {y}) is outside the {FRAME[0]}x{FRAME[1]} frame")
        if not reply.get("visible", False):
            raise RobotLost("the tracker cannot see the robot's LED")
        return float(x), float(y)

    def close(self) -> None:
        self.sock.close()


class WiiTrackConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    host: str = "127.0.0.1"
    port: int = Field(ge=1, le=65535)
    token_file: str = Field(description="file holding the shared token, readable only by its owner")
    timeout_s: float = Field(2.0, gt=0)
    pixels_per_body_length: float = Field(6 / 0.0838, gt=0, description="QuadraTot: 71.6 px")
    run_s: float = Field(10.0, gt=0, description="run length when the robot does not report one")


class WiiTrackTracker(Tracker):
    """Speed in body lengths per minute from the LED's positions before and after each run."""

    Config = WiiTrackConfig

    @classmethod
    def score_unit(cls, config: WiiTrackConfig) -> str:
        return "body lengths/min"

    def connect(self) -> None:
        c = self.config
        self.client = WiiTrackClient(c.host, c.port, load_token(c.token_file), c.timeout_s)

    def begin(self, context: TrialContext) -> None:
        self._start = self.client.position()
        self._began = time.monotonic()

    def measure(self, execution: Execution, context: TrialContext, rng: np.random.Generator) -> Measurement:
        end = self.client.position()
        pixels = math.dist(self._start, end)
        seconds = float(execution.observations.get("duration_s", self.config.run_s))
        speed = pixels / self.config.pixels_per_body_length / (seconds / 60.0)
        samples = Series(("t_s", "x_px", "y_px"), np.array([(0.0, *self._start), (time.monotonic() - self._began, *end)]))
        return Measurement(speed, {**execution.observations, "start_px": list(self._start), "end_px": list(end)},
                           execution.artifacts, raw={"wiitrack_led": samples})

    def close(self) -> None:
        client = getattr(self, "client", None)
        if client is not None:
            client.close()
