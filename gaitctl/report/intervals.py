"""95 % confidence intervals the paper reports share: over runs (seeds) of one kind."""

from __future__ import annotations

import statistics

import numpy as np


def mean_ci(values: list[float]) -> tuple[float, float, float]:
    """Mean of the runs' values and its 95 % t interval over the runs (nan bounds for one run)."""
    from scipy import stats

    mean = statistics.fmean(values)
    if len(values) < 2:
        return mean, np.nan, np.nan
    half = stats.t.ppf(0.975, len(values) - 1) * statistics.stdev(values) / np.sqrt(len(values))
    return mean, mean - half, mean + half


def mean_of_means_ci(groups: list[list[float]]) -> tuple[float, float, float]:
    """Mean over groups of each group's mean (the average over a table's columns) and its 95 %
    percentile-bootstrap interval, resampling runs within each group."""
    from scipy import stats

    groups = [list(g) for g in groups if g]
    point = statistics.fmean(statistics.fmean(g) for g in groups)
    if min(len(g) for g in groups) < 2:
        return point, np.nan, np.nan

    def statistic(*samples, axis=-1):
        return np.mean([np.mean(s, axis=axis) for s in samples], axis=0)

    result = stats.bootstrap(groups, statistic, n_resamples=4000, method="percentile",
                             random_state=np.random.default_rng(0))
    return point, float(result.confidence_interval.low), float(result.confidence_interval.high)


def format_interval(value: float, low: float, high: float, form: str = "{:.2f}") -> str:
    return form.format(value) + ("" if np.isnan(low) else f" [{form.format(low)}, {form.format(high)}]")
