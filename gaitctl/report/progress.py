"""What a report's long computations say while they run (a paper's reference controllers, its
figures): `working(what)` around one, `each(items, what)` over a counted one. They show
nothing unless the caller, the CLI, has said how with `shown_by`: library code never prints."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from contextlib import AbstractContextManager, contextmanager, nullcontext
from contextvars import ContextVar
from typing import TypeVar

T = TypeVar("T")
Status = Callable[[str], AbstractContextManager]
Counted = Callable[[Iterable, str], Iterable]

_shown: ContextVar[tuple[Status, Counted] | None] = ContextVar("report_progress", default=None)


def working(what: str) -> AbstractContextManager:
    """Held while `what` ("computing the reference controllers ...") is computed."""
    shown = _shown.get()
    return shown[0](what) if shown else nullcontext()


def each(items: Iterable[T], what: str) -> Iterable[T]:
    """`items`, counted off as they are done ("drawing learning curves")."""
    shown = _shown.get()
    return shown[1](items, what) if shown else items


@contextmanager
def shown_by(status: Status, counted: Counted) -> Iterator[None]:
    """Within it, `working` and `each` are shown by `status(what)` and `counted(items, what)`."""
    token = _shown.set((status, counted))
    try:
        yield
    finally:
        _shown.reset(token)
