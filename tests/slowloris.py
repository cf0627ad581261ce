"""A reconnecting slow loris for the trackers' TCP servers, and connections from chosen loopback
addresses (all of 127.0.0.0/8 is loopback on Linux, so a test can be many hosts)."""

from __future__ import annotations

import contextlib
import socket
import threading
from typing import Self


def connect_from(source: str, address: tuple[str, int], timeout: float = 30.0) -> socket.socket:
    """A connection to `address` from `source` (`timeout` only guards against a hang)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.settimeout(timeout)
    sock.bind((source, 0))
    sock.connect(address)
    return sock


class SlowLoris:
    """`per_source` silent connections from each of `sources`, each opened again as soon as the
    server drops it; `opened` counts the connections made."""

    def __init__(self, address: tuple[str, int], sources=("127.0.0.1", "127.0.0.2"), per_source: int = 4):
        self.address = address
        self.holders = [threading.Thread(target=self._hold, args=(source,), daemon=True)
                        for source in sources for _ in range(per_source)]
        self.opened = 0
        self.changed = threading.Condition()
        self.stopping = False
        self.open: set[socket.socket] = set()

    def _hold(self, source: str) -> None:
        while True:
            try:
                sock = connect_from(source, self.address)
            except OSError:  # refused while the server's backlog is full: at it again
                if self.stopping:
                    return
                continue
            with self.changed:
                if self.stopping:
                    sock.close()
                    return
                self.open.add(sock)
                self.opened += 1
                self.changed.notify_all()
            try:
                while sock.recv(1024):  # silent, until the server hangs up (it may first say why)
                    pass
            except OSError:
                pass
            with self.changed:
                self.open.discard(sock)
            sock.close()

    def wait_opened(self, count: int, guard: float = 60.0) -> bool:
        """Until `count` connections have been made (`guard` only guards against a hang)."""
        with self.changed:
            return self.changed.wait_for(lambda: self.opened >= count, timeout=guard)

    def __enter__(self) -> Self:
        for holder in self.holders:
            holder.start()
        assert self.wait_opened(len(self.holders))
        return self

    def __exit__(self, *exc_info) -> None:
        with self.changed:
            self.stopping = True
            for sock in self.open:
                with contextlib.suppress(OSError):  # already dropped by the server
                    sock.shutdown(socket.SHUT_RDWR)  # wakes its holder's recv
        for holder in self.holders:
            holder.join(timeout=30)
