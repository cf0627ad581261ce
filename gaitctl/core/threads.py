"""One decision for the numerical code: linear algebra on one BLAS/OpenMP thread.

The models gaitctl fits while it runs are small (a GP over tens to hundreds of points, the
soft arm's 100-unit networks, a grid ranked by an N x grid product), so extra threads add their
start-up and, on a busy machine or beside the campaign pool's other worker, oversubscription:
a GP step on the 203,520-point grid was faster on one thread than on two, and the soft arm's
training far faster than with threads contending (benchmarks/README.md, "Bayesian optimisation
on the full millirobot grid" and "Soft arm").
"""

from __future__ import annotations

import functools
from typing import Any, Callable, TypeVar

from threadpoolctl import threadpool_limits

_Function = TypeVar("_Function", bound=Callable[..., Any])


def one_blas_thread() -> threadpool_limits:
    """A context in which BLAS and OpenMP use one thread."""
    return threadpool_limits(limits=1)


def single_threaded(function: _Function) -> _Function:
    """`function` run inside `one_blas_thread()`."""
    @functools.wraps(function)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with one_blas_thread():
            return function(*args, **kwargs)
    return wrapper  # type: ignore[return-value]
