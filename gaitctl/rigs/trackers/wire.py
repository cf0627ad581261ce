"""Strict JSON, capped lines and shared-token files for the trackers that listen on the network,
and the gate of their TCP servers: who may connect, how often, and nothing held before the
token handshake."""

from __future__ import annotations

import collections
import dataclasses
import ipaddress
import json
import math
import selectors
import socket
import stat
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from gaitctl.core.errors import InputError, Problem


def load_token(path: str | Path, what: str = "the tracker token") -> str:
    """The shared secret, from a file no one but its owner can read; `what` names it in errors
    (a tracker's token, the live view's)."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
        text = path.read_text().strip()
    except OSError as exc:
        raise InputError(Problem(str(path), f"cannot read {what}: {exc.strerror}")) from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise InputError(Problem(str(path), f"{what} must be readable only by its owner (chmod 600)"))
    if len(text) < 16:
        raise InputError(Problem(str(path), f"{what} is shorter than 16 characters"))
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


class LineReader:
    """Reads newline-terminated lines from a socket, refusing any longer than `max_line`."""

    def __init__(self, sock: socket.socket, max_line: int, buffer: bytes = b""):
        self.sock = sock
        self.max_line = max_line
        self.buffer = buffer  # what came after the lines already read (the handshake's)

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


def _network(text: str) -> str:
    try:
        ipaddress.ip_network(text)
    except ValueError as exc:
        raise ValueError(f"not an address or CIDR network ({exc})") from None
    return text


class Admission(BaseModel):
    """Who may connect to a tracker's TCP server and how much they may hold: the options of the
    wiitrack server and of the mocap TCP receiver."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    allow: list[Annotated[str, AfterValidator(_network)]] | None = Field(
        None, description="addresses or CIDR networks that may connect (default: any); others are closed at accept")
    handshake_s: float = Field(2.0, gt=0, description="a connection must authenticate within this; till then "
                                                     "it holds no client slot")
    max_handshakes: int = Field(16, ge=1, le=1024, description="connections in handshake at once; a new one "
                                                               "beyond them closes the oldest")
    per_address: int = Field(4, ge=1, description="connections one address may have in handshake at once")
    connects_per_s: float = Field(2.0, gt=0, description="connects per second one address may make; "
                                                         "beyond them, closed unread")
    connect_burst: int = Field(5, ge=1, description="connects one address may make at once")
    max_clients: int = Field(8, ge=1, description="authenticated clients served at once")

    def networks(self) -> tuple[ipaddress.IPv4Network | ipaddress.IPv6Network, ...] | None:
        return None if self.allow is None else tuple(ipaddress.ip_network(text) for text in self.allow)


def allowed(networks: tuple | None, address: str) -> bool:
    """Whether `address` lies in one of `networks` (None: any); an IPv4 peer of a dual-stack
    socket, ::ffff:a.b.c.d, is a.b.c.d."""
    if networks is None:
        return True
    ip = ipaddress.ip_address(address)
    mapped = getattr(ip, "ipv4_mapped", None)
    return any(ip in network or (mapped is not None and mapped in network) for network in networks)


class ConnectRate:
    """A token bucket per address: `burst` connects at once, then `per_s` a second. Written here
    because it is a dozen lines; the rate-limit libraries bring storage backends it needs none of."""

    MAX_ADDRESSES = 4096  # memory stays bounded however many addresses connect

    def __init__(self, per_s: float, burst: int, clock: Callable[[], float] = time.monotonic):
        self.per_s, self.burst, self.clock = per_s, burst, clock
        self.buckets: dict[str, tuple[float, float]] = {}  # address -> (tokens, when counted)

    def take(self, address: str) -> bool:
        now = self.clock()
        if address not in self.buckets and len(self.buckets) >= self.MAX_ADDRESSES:
            self._forget(now)
        tokens = self._tokens(address, now)
        granted = tokens >= 1
        self.buckets[address] = (tokens - 1 if granted else tokens, now)
        return granted

    def _tokens(self, address: str, now: float) -> float:
        tokens, when = self.buckets.get(address, (self.burst, now))
        return min(self.burst, tokens + (now - when) * self.per_s)

    def _forget(self, now: float) -> None:
        """Drop the buckets that have filled again (as good as never seen), else the oldest half."""
        full = [address for address in self.buckets if self._tokens(address, now) >= self.burst]
        for address in full or list(self.buckets)[: len(self.buckets) // 2]:
            del self.buckets[address]


@dataclasses.dataclass
class _Handshake:
    sock: socket.socket
    address: str
    deadline: float
    buffer: bytes = b""


class Gate:
    """The accept loop of a tracker's TCP server. A connection from an address outside `allow`,
    beyond its address's connect rate, or beyond `per_address` handshakes of that address, is
    closed unread. The others are read here, all in one selector, until their first line: a
    handshake that `hello` accepts (it raises ValueError otherwise) within `handshake_s` takes
    a client slot and a thread running `serve`; any other is handed to `refuse` and closed. A
    connection in handshake holds no slot and no thread, and when `max_handshakes` are open a
    new one closes the oldest, so silent connections cannot keep an honest client out."""

    ACCEPTS_PER_ROUND = 64  # a connect flood still leaves the handshakes read

    def __init__(self, listener: socket.socket, admission: Admission, max_line: int, handshake_s: float,
                 hello: Callable[[bytes], None], serve: Callable[[socket.socket, LineReader], None],
                 refuse: Callable[[socket.socket, str], None]):
        self.listener, self.admission, self.max_line, self.handshake_s = listener, admission, max_line, handshake_s
        self.hello, self.serve, self.refuse = hello, serve, refuse
        self.networks = admission.networks()
        self.rate = ConnectRate(admission.connects_per_s, admission.connect_burst)
        self.slots = threading.BoundedSemaphore(admission.max_clients)
        self.pending: dict[socket.socket, _Handshake] = {}  # oldest first
        self.per_address: collections.Counter[str] = collections.Counter()
        self.selector = selectors.DefaultSelector()

    def run(self, stopping: threading.Event) -> None:
        self.listener.setblocking(False)
        self.selector.register(self.listener, selectors.EVENT_READ)
        try:
            while not stopping.is_set():
                self.round(self.selector.select(self._wait()))
        except OSError:
            return  # the listener was closed
        finally:
            for handshake in list(self.pending.values()):
                self._close(handshake)
            self.selector.close()

    def round(self, events: list) -> None:
        """One pass over what the selector reported: new connections, handshake bytes, deadlines."""
        for key, _ in events:
            if key.fileobj is self.listener:
                self._accept()
            elif key.data.sock in self.pending:  # not closed by an earlier event of this round
                self._read(key.data)
        self._expire()

    def _wait(self) -> float:
        soonest = min((h.deadline for h in self.pending.values()), default=math.inf)
        return max(0.0, min(0.2, soonest - time.monotonic()))  # 0.2 s: `stopping` is seen soon

    def _accept(self) -> None:
        for _ in range(self.ACCEPTS_PER_ROUND):
            try:
                sock, peer = self.listener.accept()
            except BlockingIOError:
                return
            except OSError:
                if self.listener.fileno() < 0:
                    raise  # closed: the server is stopping
                return  # a connection aborted before it was taken, or no descriptor free: next round
            address = peer[0]
            if not (allowed(self.networks, address) and self.rate.take(address)
                    and self.per_address[address] < self.admission.per_address):
                sock.close()
                continue
            if len(self.pending) >= self.admission.max_handshakes:
                self._refuse(next(iter(self.pending.values())), "too many connections in handshake")
            sock.setblocking(False)
            handshake = _Handshake(sock, address, time.monotonic() + self.handshake_s)
            self.pending[sock] = handshake
            self.per_address[address] += 1
            self.selector.register(sock, selectors.EVENT_READ, handshake)

    def _read(self, handshake: _Handshake) -> None:
        try:
            chunk = handshake.sock.recv(self.max_line)
        except BlockingIOError:
            return
        except OSError:
            chunk = b""
        if not chunk:  # the peer is gone
            if handshake.buffer:
                self._refuse(handshake, "closed in the middle of the handshake")
            else:
                self._close(handshake)
            return
        handshake.buffer += chunk
        line, newline, rest = handshake.buffer.partition(b"\n")
        if len(line) > self.max_line:
            self._refuse(handshake, f"line longer than {self.max_line} bytes")
        elif newline:
            self._greet(handshake, line, rest)

    def _greet(self, handshake: _Handshake, line: bytes, rest: bytes) -> None:
        try:
            self.hello(line)
        except ValueError as exc:
            self._refuse(handshake, str(exc))
            return
        if not self.slots.acquire(blocking=False):
            self._refuse(handshake, "every client slot is taken")
            return
        self._forget(handshake)
        handshake.sock.setblocking(True)
        threading.Thread(target=self._serve, args=(handshake.sock, LineReader(handshake.sock, self.max_line, rest)),
                         daemon=True).start()

    def _serve(self, sock: socket.socket, lines: LineReader) -> None:
        try:
            self.serve(sock, lines)
        finally:
            sock.close()
            self.slots.release()

    def _expire(self) -> None:
        now = time.monotonic()
        for handshake in [h for h in self.pending.values() if h.deadline <= now]:
            self._refuse(handshake, f"handshake timed out: no complete line within {self.handshake_s:g} s")

    def _refuse(self, handshake: _Handshake, reason: str) -> None:
        self.refuse(handshake.sock, reason)
        self._close(handshake)

    def _forget(self, handshake: _Handshake) -> None:
        if self.pending.get(handshake.sock) is not handshake:
            return  # forgotten already (refused, then met again in the same round)
        self.selector.unregister(handshake.sock)
        del self.pending[handshake.sock]
        self.per_address[handshake.address] -= 1
        if not self.per_address[handshake.address]:
            del self.per_address[handshake.address]

    def _close(self, handshake: _Handshake) -> None:
        self._forget(handshake)
        handshake.sock.close()
