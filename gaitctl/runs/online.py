"""What a run of an online learner shows in place of its best trial.

An online learner (`Optimiser.online`, such as the biped's actor_critic) changes its policy a
little on every trial, and every trial runs that policy plus exploration noise for one step.
Its best trial is one lucky step, not a result. What matters is how well the policy does now,
the mean score of the last `RECENT` trials, and the policy it ends with
(`Optimiser.final_params`, which the runner writes into the end record).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

#: the trials whose mean score is an online run's result (all of them when there are fewer)
RECENT = 100


def is_online(kind: str) -> bool:
    """Whether the optimiser registered as `kind` learns online (False for a kind that cannot
    be loaded here: a plugin that is gone is reported like any other run)."""
    from gaitctl.core import registry

    try:
        return bool(registry.resolve("optimisers", kind).online)
    except LookupError:
        return False


def recent_mean(scores: Sequence[float]) -> tuple[float, int] | None:
    """The mean of the last `RECENT` scores and how many that is; None before any."""
    last = list(scores)[-RECENT:]
    return (float(np.mean(last)), len(last)) if last else None


def recent_text(scores: Sequence[float]) -> str:
    """"mean -0.0123 over the last 100 trials", as the console and the report say it."""
    recent = recent_mean(scores)
    if recent is None:
        return ""
    mean, count = recent
    return f"mean {mean:.4g} over the last {count} trial{'s' if count != 1 else ''}"


def moving_mean(scores: Sequence[float]) -> list[float]:
    """After each score, the mean of the last `RECENT` up to it: an online run's curve in
    place of best so far."""
    total = np.cumsum(np.concatenate([[0.0], np.asarray(scores, dtype=float)]))
    ends = np.arange(1, len(scores) + 1)
    starts = np.maximum(0, ends - RECENT)
    return ((total[ends] - total[starts]) / (ends - starts)).tolist()
