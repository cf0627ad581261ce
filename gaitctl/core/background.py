"""A worker thread that runs while a `with` block lasts: servers, receivers, emulators."""

from __future__ import annotations

import threading


class Background:
    """Subclasses define `work()` (loop until `stopping` is set) and `release()`."""

    def __init__(self) -> None:
        self.stopping = threading.Event()
        self._thread = threading.Thread(target=self.work, daemon=True)

    def work(self) -> None:
        raise TypeError(f"{type(self).__name__} must define work()")

    def release(self) -> None:
        """Close what `work` used."""

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc_info) -> None:
        self.stopping.set()
        self._thread.join(timeout=2)
        self.release()
