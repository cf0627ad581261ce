"""The base class every optimiser derives from."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ValidationError

from .registry import Component
from .space import ParameterSpace
from .trial import FinishedTrial, Learnt


def ask_rng(seed: int, index: int) -> np.random.Generator:
    """The generator for ask number `index` of a run seeded with `seed`."""
    return np.random.default_rng(np.random.SeedSequence([seed, 0, index]))


def structured_problem(space: ParameterSpace) -> str:
    """Why an optimiser of numbers and choices refuses `space`, naming those that search it."""
    takers = accepting(space)
    if not takers:
        named = "no registered optimiser searches"
    else:
        named = f"{takers[0]} searches" if len(takers) == 1 else f"{', '.join(takers[:-1])} and {takers[-1]} search"
    return f"needs a space of numbers and choices; this one has structured dimensions, which {named}"


def accepting(space: ParameterSpace) -> list[str]:
    """The registered optimisers that build structured values and whose `check` accepts `space`
    at their default options."""
    from .registry import names, resolve

    found = []
    for kind in names("optimisers"):
        try:
            cls = resolve("optimisers", kind)
            config = cls.Config()
        except (LookupError, ValidationError):
            continue  # a plugin that fails to load, or one without defaults, is not offered
        if cls.handles_structured and not cls.check(config, space):
            found.append(kind)
    return found


class Optimiser(Component, ABC):
    """Proposes parameter sets and learns from their outcomes.

    The runner drives every optimiser in the same order::

        opt = Cls(Cls.Config(**options), space=space, seed=seed)   # stores, computes little
        for i in 0, 1, 2, ...:
            if opt.stop_reason() is not None: break
            params = opt.ask(ask_rng(seed, i))    # a dict {dimension name: value} in the space
            ...                                   # the robot runs (failed attempts are retried
            opt.tell(trial)                       # with the same params and never told); then
                                                  # exactly one tell per ask, in order

    Rules that make runs reproducible and resumable:

    * The state is a pure function of (space, options, seed, the tells so far). Resuming a run
      rebuilds the optimiser and replays every logged tell, then asks the next index.
    * `ask` draws randomness only from the generator it is given; no global random state.
    * A told trial is completed (with `score`, higher is better) or abandoned (`score` None,
      its parameters must not be proposed again).
    * Optimisers never open ports, print or write files.

    Subclasses set `Config` to a pydantic model of their recipe options and may override
    `stop_reason` for a strategy-specific stopping rule.
    """

    #: set by optimisers that build structured values (weight matrices, genomes) themselves
    handles_structured: ClassVar[bool] = False
    #: set by online learners, whose every trial is one step of a policy that changes a little
    #: each step: their best trial is one lucky step, so runs of them show the mean score of
    #: the last trials and `final_params` instead (read through `online.is_online` only)
    online: ClassVar[bool] = False

    @classmethod
    def preparation(cls, config: BaseModel, space: ParameterSpace) -> str:
        """What building this optimiser computes when that takes a while ("computing the
        transferred prior mean: ..."), "" when it is quick: the runner's observer says it
        while the run waits, so that the optimiser itself stays silent."""
        return ""

    @classmethod
    def check(cls, config: BaseModel, space: ParameterSpace) -> list[tuple[tuple, str]]:
        """Problems with this configuration on `space`. The default refuses spaces with
        structured dimensions unless `handles_structured` is set, so an optimiser that
        proposes numbers and choices only gets a recipe error, not a failure in `ask`.
        Overrides should start from `super().check(config, space)`."""
        if not space.is_vector and not cls.handles_structured:
            return [((), structured_problem(space))]
        return []

    def __init__(self, config: BaseModel | None = None, *, space: ParameterSpace, seed: int = 0):
        self.space = space
        self.config = config if config is not None else self.Config()
        self.seed = seed
        self.history: list[FinishedTrial] = []
        # kept as trials are told, so that no ask or stopping rule scans the history
        self._completed: list[FinishedTrial] = []
        self._best: FinishedTrial | None = None

    @abstractmethod
    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        """The next parameter set to evaluate."""

    def tell(self, trial: FinishedTrial) -> None:
        self.history.append(trial)
        if trial.score is not None:
            self._completed.append(trial)
            if self._best is None or (trial.score, -trial.index) > (self._best.score, -self._best.index):
                self._best = trial

    def learnt(self) -> Learnt | None:
        """What the last tell learnt that is worth keeping (a model-based optimiser's trained
        model), or None. The runner appends it to the log as that trial's `learnt` record, its
        arrays as artifacts; on replay the trial is told with those arrays in
        `FinishedTrial.learnt`, so the optimiser restores the model rather than training it again."""
        return None

    def describe(self) -> dict[str, Any]:
        """What the run's header should record of this optimiser (resolved hyperparameters,
        the runs it learnt from and their checksums). JSON-serialisable."""
        return {}

    def final_params(self) -> dict[str, Any] | None:
        """An online learner's result: the parameters it has arrived at, as it would run
        them without exploring (by dimension name; only those that say what it learnt).
        The runner writes them into the end record. None for other optimisers."""
        return None

    def stop_reason(self) -> str | None:
        """Why the strategy wants to stop before the budget is spent, or None."""
        return None

    @property
    def completed(self) -> list[FinishedTrial]:
        """The trials told with a score, in the order told (the optimiser's own list: read only)."""
        return self._completed

    @property
    def best_trial(self) -> FinishedTrial | None:
        """The completed trial with the highest score (the earliest of equals), or None."""
        return self._best
