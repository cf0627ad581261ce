"""Strict JSON, capped lines and shared-token files for the trackers that listen on the network,
and the per-address connection cap of their TCP servers."""

from __future__ import annotations

import json
import math
import socket
import stat
import threading
import time
from pathlib import Path
from typing import Any

from gaitctl.core.errors import InputError, Problem


def load_token(path: str | Path) -> str:
    """The shared secret, from a file no one but its owner can read."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
        text = path.read_text().strip()
    except OSError as exc:
        raise InputError(Problem(str(path), f"cannot read the tracker token: {exc.strerror}")) from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise InputError(Problem(str(path), "the tracker token must be readable only by its owner (chmod 600)"))
    if len(text) < 16:
        raise InputError(Problem(str(path), "the tracker token is shorter than 16 characters"))
    return text


def _reject_constant(name: str) -> Any:
    raise ValueError(f"{name} is not allowed")


def _finite(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text} is not a finite number")  # 1e999 would otherwise become inf
    return value


MAX_DEPTH = 8  # our messages nest 3 deep; Python's parser recurses once per level


def _depth(text: bytes) -> int:
    """How deep brackets nest outside strings: checked before parsing, since json's recursion
    on a kilobyte of '[' raises RecursionError (which no caller expects) instead of ValueError."""
    depth = deepest = 0
    in_string = escaped = False
    for byte in text:
        if in_string:
            escaped, in_string = (False, True) if escaped else (byte == 0x5C, byte != 0x22)
        elif byte == 0x22:
            in_string = True
        elif byte in b"[{":
            depth += 1
            deepest = max(deepest, depth)
        elif byte in b"]}":
            depth -= 1
    return deepest


def decode_strict(line: bytes) -> dict[str, Any]:
    if _depth(line) > MAX_DEPTH:
        raise ValueError(f"JSON nested deeper than {MAX_DEPTH} levels")
    message = json.loads(line, parse_constant=_reject_constant, parse_float=_finite)
    if not isinstance(message, dict):
        raise ValueError("expected a JSON object")
    return message


class AddressCap:
    """At most `per_address` open connections from one address: a few slow clients from one
    host cannot take every slot."""

    def __init__(self, per_address: int):
        self.per_address = per_address
        self.open: dict[str, int] = {}
        self._lock = threading.Lock()

    def take(self, address: str) -> bool:
        with self._lock:
            if self.open.get(address, 0) >= self.per_address:
                return False
            self.open[address] = self.open.get(address, 0) + 1
            return True

    def give_back(self, address: str) -> None:
        with self._lock:
            self.open[address] -= 1
            if not self.open[address]:
                del self.open[address]


class LineReader:
    """Reads newline-terminated lines from a socket, refusing any longer than `max_line`."""

    def __init__(self, sock: socket.socket, max_line: int):
        self.sock = sock
        self.max_line = max_line
        self.buffer = b""

    def read(self, within: float | None = None) -> bytes | None:
        """The next line, or None when the peer closed; ValueError for an overlong line, and
        TimeoutError when the whole line has not come `within` seconds (not per byte: a client
        trickling one byte a second cannot hold the connection)."""
        deadline = None if within is None else time.monotonic() + within
        while b"\n" not in self.buffer:
            if len(self.buffer) > self.max_line:
                raise ValueError(f"line longer than {self.max_line} bytes")
            if deadline is not None:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"no complete line within {within:g} s")
                self.sock.settimeout(left)
            chunk = self.sock.recv(self.max_line)
            if not chunk:
                return None
            self.buffer += chunk
        line, _, self.buffer = self.buffer.partition(b"\n")
        if len(line) > self.max_line:
            raise ValueError(f"line longer than {self.max_line} bytes")
        return line
