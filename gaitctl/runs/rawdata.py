"""Raw data of each repeat, kept so that a disputed trial can be analysed again.

Robots report what they commanded and sensed (`Execution.raw`: coil duties, servo goals and
present positions, a simulator's tracks) and trackers what they saw (`Measurement.raw`:
centroids, LED and marker positions), each a `Series` with time first. The runner stores every
series as a checksummed artifact of its repeat (`raw` in the repeat's record, beside
`artifacts`), unless the recipe's `raw:` section turns capture off; a series longer than
`max_rows` is thinned evenly (its first and last rows kept) and its record says by how much.
Raw series are never told to the optimiser, so resuming does not read them; a report that
does checks each against its checksum first (`runs.log.load_artifact`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gaitctl.core.errors import InputError
from gaitctl.core.recipe import RawCapture
from gaitctl.core.trial import Series

from .log import load_artifact, store_artifact

PREFIX = "raw:"  # artifact names of raw series, apart from the optimiser's recordings


def thinned(values: np.ndarray, max_rows: int) -> tuple[np.ndarray, int]:
    """At most `max_rows` rows of `values`, evenly spaced with the first and last kept, and the
    stride taken (1: all of them)."""
    rows = len(values)
    if rows <= max_rows:
        return values, 1
    stride = -(-(rows - 1) // (max_rows - 1))  # ceil, so that first + every stride-th + last <= max_rows
    keep = np.unique(np.append(np.arange(0, rows, stride), rows - 1))
    return values[keep], stride


def store_raw(run_dir: Path, raw: dict[str, Series], settings: RawCapture) -> list[dict[str, Any]]:
    """The artifact references of one repeat's raw series, or none when capture is off."""
    if not settings.capture:
        return []
    refs = []
    for name, series in raw.items():
        values, stride = thinned(np.asarray(series.values), settings.max_rows)
        ref = store_artifact(run_dir, PREFIX + name, values)
        refs.append({**ref, "columns": list(series.columns), "rows": len(series.values),
                     **({"stride": stride} if stride > 1 else {})})
    return refs


def load_raw(run_dir: Path, repeat: dict[str, Any]) -> dict[str, Series]:
    """A logged repeat's raw series, each checked against its checksum (RunStateError if one
    is missing or damaged: never a silently different array)."""
    return {ref["name"].removeprefix(PREFIX): Series(tuple(ref["columns"]), load_artifact(run_dir, ref))
            for ref in repeat.get("raw", [])}


def trial_repeats(records: list[dict[str, Any]], trial: int) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The last logged attempt of `trial` and its repeats; InputError naming the trials there are."""
    attempts = [r for r in records if r.get("type") == "trial" and r.get("trial") == trial]
    if not attempts:
        logged = sorted({r["trial"] for r in records if r.get("type") == "trial"})
        shown = f"{logged[0]}-{logged[-1]}" if logged else "none"
        raise InputError(f"--raw {trial}: the log has no trial {trial} (trials logged: {shown})")
    return attempts[-1], attempts[-1].get("repeats", [])
