"""What the peer optimisers (Optuna's samplers, scikit-optimize's GP) share behind gaitctl's
ask/tell: their optional packages, the space as dimensions of their own, and one ask/tell.

A peer sees each free dimension over the same values as gaitctl: a continuous one as a float
range; a grid (stepped, piecewise) as the integer index of its value, an ordinal the peer
models as a number (so the exact grid values come back, with no step arithmetic in floats);
choices as a categorical index. Dimensions with one value are filled in, never asked.

Peers minimise and gaitctl maximises: they are told -score. An abandoned trial is told as
failed where the peer has the notion (each adapter says how).

Resuming: every ask builds the peer afresh from the tells so far, in order, with its seed
drawn from the ask's generator (itself derived from the run's seed and the ask's index), so
the state is a pure function of (space, options, seed, tells) and a resumed run proposes what
the uninterrupted one would have.

Constraints: neither peer keeps linear constraints as hard ones (Optuna's `constraints_func`
is a soft feasibility model learnt from told trials), so a proposal outside them is moved to
the nearest feasible point (`Encoding.nearest_feasible`), and that point is what is measured
and told. A proposal equal to an abandoned point is replaced by a uniform feasible draw.
"""

from __future__ import annotations

import importlib.metadata
from abc import abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel

from gaitctl.bo.acquisition import Encoding
from gaitctl.core.errors import OptimiserError
from gaitctl.core.extras import Extra
from gaitctl.core.optimiser import Optimiser
from gaitctl.core.space import Choices, Continuous, ParameterSpace
from gaitctl.core.threads import one_blas_thread

_REDRAWS = 1000


@dataclass(frozen=True)
class PeerDimension:
    """One dimension as a peer sees it: a float range (`values` None) or an index into `values`."""

    name: str
    low: float = 0.0
    high: float = 0.0
    values: tuple | None = None
    ordinal: bool = True  # a grid's index (a number to the peer), else a categorical one


def peer_dimensions(space: ParameterSpace) -> list[PeerDimension]:
    dims = []
    for name in space.free:
        dim = space.dimensions[name]
        if isinstance(dim, Continuous):
            dims.append(PeerDimension(name, dim.low, dim.high))
        elif len(dim.values()) > 1:
            dims.append(PeerDimension(name, values=tuple(dim.values()), ordinal=not isinstance(dim, Choices)))
    return dims


def to_peer(dims: list[PeerDimension], params: dict[str, Any]) -> dict[str, Any]:
    """A point of the space as the peer's values (indices for grids and choices)."""
    return {d.name: float(params[d.name]) if d.values is None else d.values.index(params[d.name]) for d in dims}


def from_peer(space: ParameterSpace, dims: list[PeerDimension], raw: dict[str, Any]) -> dict[str, Any]:
    """The peer's values as a point of the space, the single-valued dimensions filled in."""
    by_name = {d.name: d for d in dims}
    params = {}
    for name, dim in space.dimensions.items():
        peer = by_name.get(name)
        if peer is None:
            params[name] = dim.values()[0]
        elif peer.values is None:
            params[name] = float(np.clip(float(raw[name]), peer.low, peer.high))
        else:
            params[name] = peer.values[int(raw[name])]
    return params


class PeerOptimiser(Optimiser):
    """An optimiser of another library, rebuilt from the tells on every ask (module docstring).
    Subclasses set `requires` (their optional packages) and `library`, and implement `_propose`."""

    requires: ClassVar[Extra]
    library: ClassVar[str]  # the distribution whose version the run's header records

    @classmethod
    def needs(cls, config: BaseModel) -> tuple[Extra, ...]:
        return (cls.requires,)

    def __init__(self, config: BaseModel | None = None, *, space: ParameterSpace, seed: int = 0):
        super().__init__(config, space=space, seed=seed)
        self.dims = peer_dimensions(space)
        self.encoding = Encoding(space)
        self._abandoned: set[tuple] = set()

    def tell(self, trial) -> None:
        super().tell(trial)
        if trial.score is None:
            self._abandoned.add(self._key(trial.params))

    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        sampler_seed = int(rng.integers(2**32))  # drawn first, so the peer's draws do not depend on repairs
        with one_blas_thread():  # the peers' models are small too (gaitctl.core.threads)
            raw = self._propose(sampler_seed) if self.dims else {}
        params = from_peer(self.space, self.dims, raw)
        if self.space.violation(params) is not None:
            params = self.encoding.nearest_feasible(self.encoding.encode(params), rng)
        for _ in range(_REDRAWS):
            if self._key(params) not in self._abandoned:
                return params
            params = self.space.sample(rng)
        raise OptimiserError(f"{_REDRAWS} feasible draws were all abandoned points; the space has little else left")

    def describe(self) -> dict[str, Any]:
        """The peer's distribution and version: another version may propose other points, so a
        resume under it is refused unless forced."""
        return {"library": f"{self.library} {importlib.metadata.version(self.library)}"}

    @abstractmethod
    def _propose(self, sampler_seed: int) -> dict[str, Any]:
        """The peer's next point in its own values, from a peer built on `self.history`."""

    def _key(self, params: dict[str, Any]) -> tuple:
        return tuple(params[n] for n in self.space.names)
