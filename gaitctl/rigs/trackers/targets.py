"""How far tracked positions are from the positions they were meant to reach."""

from __future__ import annotations

import numpy as np


def tracking_error(positions: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Mean over the targeted rows of the squared distance summed over the outputs.

    `positions` and `targets` share their last two axes (rows, outputs); a NaN target is a free
    output, a row with no target at all is left out. With rows the K sampling phases this is
    the soft arm paper's performance error K^-1 sum_k ||y(Phi_k) - y*(Phi_k)||^2."""
    free = np.isnan(targets)
    squared = np.where(free, 0.0, (positions - np.where(free, 0.0, targets)) ** 2)
    return squared.sum(axis=-1)[..., ~np.all(free, axis=-1)].mean(axis=-1)
