"""Ctrl-C and SIGTERM during a run.

The first Ctrl-C asks the run to stop after the current trial. A second Ctrl-C, or SIGTERM,
aborts the trial by raising `Aborted` in the main thread, except inside a critical section
(a log write), where it is held until the section ends so no record is ever torn. While
nothing is in progress (`interruptible`: waiting for a window, a rig or a run directory) the
first Ctrl-C aborts at once, since there is no trial to finish.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from gaitctl.core.errors import EXIT_INTERRUPTED, EXIT_TERMINATED, Aborted

_entered: list[SignalGuard] = []  # the main thread's guards, innermost last


class SignalGuard:
    def __init__(self, on_stop_request: Callable[[], None] = lambda: None):
        self.stop_requested = False
        self._on_stop_request = on_stop_request
        self._critical = 0
        self._held: Aborted | None = None
        self._aborted = False
        self._previous: dict[int, object] = {}
        self._waiting = 0

    def __enter__(self) -> SignalGuard:
        if threading.current_thread() is threading.main_thread():
            for signum in (signal.SIGINT, signal.SIGTERM):
                self._previous[signum] = signal.signal(signum, self._handle)
            _entered.append(self)
        return self

    def __exit__(self, *exc_info) -> None:
        if self in _entered:
            _entered.remove(self)
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()

    def _handle(self, signum: int, frame) -> None:  # noqa: ANN001 - signal API
        if signum == signal.SIGINT and not self.stop_requested and not self._waiting:
            self.stop_requested = True
            self._on_stop_request()
            return
        self.stop_requested = True
        if self._aborted:
            return  # already winding down: let clean-up finish
        self._aborted = True
        name = "SIGINT" if signum == signal.SIGINT else "SIGTERM"
        abort = Aborted(name, EXIT_INTERRUPTED if signum == signal.SIGINT else EXIT_TERMINATED)
        if self._critical:
            self._held = abort
            return
        raise abort

    def wind_down(self) -> None:
        """From now on signals only mark the stop request: the run is writing its end."""
        self._aborted = True
        self._held = None

    @contextmanager
    def waiting(self) -> Iterator[None]:
        """Nothing is in progress: a stop asked for ends the wait (Aborted), the first Ctrl-C too."""
        if self.stop_requested:
            raise Aborted("SIGINT", EXIT_INTERRUPTED)
        self._waiting += 1
        try:
            yield
        finally:
            self._waiting -= 1

    @contextmanager
    def critical(self) -> Iterator[None]:
        self._critical += 1
        try:
            yield
        finally:
            self._critical -= 1
            if not self._critical and self._held is not None:
                held, self._held = self._held, None
                raise held


@contextmanager
def interruptible() -> Iterator[None]:
    """A wait in which the innermost SignalGuard, if any, ends on the first Ctrl-C; without one
    Ctrl-C is Python's KeyboardInterrupt, which ends any wait."""
    if not _entered:
        yield
        return
    with _entered[-1].waiting():
        yield
