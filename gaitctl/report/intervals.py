"""95 % confidence intervals the paper reports share: over runs (seeds) of one kind. With one
run there is no interval, and every report says so rather than printing a zero width."""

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


def mean_half_width(values: list[float]) -> tuple[float, float | None]:
    """Mean of the runs' values and the half-width of its 95 % t interval (None for one run)."""
    mean, low, high = mean_ci(values)
    return mean, None if np.isnan(low) else float(high - mean)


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
    """`value [low, high]`, or `value (no interval)` when a group had one run (nan bounds)."""
    return form.format(value) + (" (no interval)" if np.isnan(low) else f" [{form.format(low)}, {form.format(high)}]")


def format_plus_minus(mean: float, half: float | None, form: str = "{:.2f}") -> str:
    """`mean ± half` of a t interval, or `mean (1 run, no interval)` when there was one run."""
    return form.format(mean) + (" (1 run, no interval)" if half is None else f" ± {form.format(half)}")


def runs_label(count: int) -> str:
    return "1 run" if count == 1 else f"{count} runs"
