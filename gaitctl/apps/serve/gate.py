"""The live view's connections until each has sent a whole request: one thread holds them
all, so a client that opens connections and never finishes a request (or keeps one idle)
ties up no thread that answers; each is closed when its time is up.

Hand-written on `selectors`: the standard library's servers give every connection a thread
that blocks reading it, so a few dozen half-open connections would stop every answer.
"""

from __future__ import annotations

import queue
import selectors
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable

MAX_HEAD = 65536  # bytes of a request line and headers, as http.server allows a line
Answer = Callable[[socket.socket, Any, bytes, bytes], None]  # (connection, address, request head, bytes after it)


@dataclass
class _Waiting:
    address: Any
    deadline: float
    received: bytearray = field(default_factory=bytearray)


class Gate:
    """Connections waiting for their next request (a new one, or one kept alive after an
    answer), at most `limit` open at once, each closed if no whole request head came within
    `timeout` seconds of its beginning to wait. A whole one is queued for `answer`, which
    `workers` threads call in turn; `answer` gives the connection back to `wait` (kept
    alive) or to `close`."""

    def __init__(self, answer: Answer, *, timeout: float, limit: int, workers: int):
        self.timeout = timeout
        self.limit = limit
        self._answer = answer
        self._selector = selectors.DefaultSelector()
        self._waiting: dict[socket.socket, _Waiting] = {}  # only the gate's thread touches it
        self._arrivals: queue.SimpleQueue[tuple[socket.socket, Any, bytes]] = queue.SimpleQueue()
        self._wake_read, self._wake_write = socket.socketpair()
        self._selector.register(self._wake_read, selectors.EVENT_READ)
        self._open = 0  # connections held: waiting here or being answered
        self._count = threading.Lock()
        self._requests: queue.SimpleQueue[tuple[socket.socket, Any, bytes, bytes] | None] = queue.SimpleQueue()
        self._stopping = threading.Event()
        # daemon threads, as ThreadingHTTPServer's: a posterior being rebuilt does not hold the exit
        self._threads = [threading.Thread(target=self._serve, daemon=True, name="serve-gate")]
        self._threads += [threading.Thread(target=self._work, daemon=True, name=f"serve-{i}") for i in range(workers)]
        for thread in self._threads:
            thread.start()

    def admit(self, connection: socket.socket, address: Any) -> bool:
        """Take a new connection; False, taking nothing, when `limit` are open."""
        with self._count:
            if self._open >= self.limit:
                return False
            self._open += 1
        self.wait(connection, address)
        return True

    def wait(self, connection: socket.socket, address: Any, received: bytes = b"") -> None:
        """Hold an open connection (thread-safe) until its next request is whole; `received`:
        what it has sent of it already."""
        self._arrivals.put((connection, address, received))
        self._wake_write.send(b"\0")

    def close(self, connection: socket.socket) -> None:
        """Close a held connection; its place is free before the peer can see it closed."""
        with self._count:
            self._open -= 1
        try:
            connection.shutdown(socket.SHUT_WR)  # the answer is sent before the close
        except OSError:
            pass
        connection.close()

    def stop(self) -> None:
        self._stopping.set()
        self._wake_write.send(b"\0")
        for _ in self._threads[1:]:
            self._requests.put(None)
        self._threads[0].join()
        for connection in list(self._waiting):
            self._drop(connection)
        self._selector.close()
        self._wake_read.close()
        self._wake_write.close()

    def _serve(self) -> None:
        while not self._stopping.is_set():
            soonest = min((w.deadline for w in self._waiting.values()), default=None)
            for key, _ in self._selector.select(None if soonest is None else max(0.0, soonest - time.monotonic())):
                if key.fileobj is self._wake_read:
                    self._take_arrivals()
                else:
                    self._receive(key.fileobj)
            now = time.monotonic()
            for connection in [c for c, w in self._waiting.items() if w.deadline <= now]:
                self._drop(connection)

    def _take_arrivals(self) -> None:
        self._wake_read.recv(4096)
        while True:
            try:
                connection, address, received = self._arrivals.get_nowait()
            except queue.Empty:
                return
            connection.setblocking(False)
            self._waiting[connection] = _Waiting(address, time.monotonic() + self.timeout, bytearray(received))
            self._selector.register(connection, selectors.EVENT_READ)
            if received:
                self._hand_on_if_whole(connection)

    def _receive(self, connection: socket.socket) -> None:
        try:
            data = connection.recv(MAX_HEAD)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        if not data:  # the client closed it
            return self._drop(connection)
        self._waiting[connection].received += data
        self._hand_on_if_whole(connection)

    def _hand_on_if_whole(self, connection: socket.socket) -> None:
        waiting = self._waiting[connection]
        received = waiting.received
        end = received.find(b"\r\n\r\n")
        end = end + 4 if end >= 0 else (received.find(b"\n\n") + 2 if b"\n\n" in received else -1)
        if end < 0:
            if len(received) > MAX_HEAD:
                self._drop(connection)
            return
        self._selector.unregister(connection)
        del self._waiting[connection]
        connection.setblocking(True)
        self._requests.put((connection, waiting.address, bytes(received[:end]), bytes(received[end:])))

    def _drop(self, connection: socket.socket) -> None:
        self._selector.unregister(connection)
        del self._waiting[connection]
        self.close(connection)

    def _work(self) -> None:
        while (request := self._requests.get()) is not None:
            self._answer(*request)
