"""Exact Gaussian-process posterior over every feasible point of a discrete grid.

The squared-exponential kernel with one length scale per dimension factorises over
dimensions, k(x, c) = s2 * prod_j e_j(x_j, c_j), and the candidates are (a constrained subset
of) a Cartesian grid. Splitting the dimensions into a prefix and a suffix group therefore
writes any weighted sum of kernel rows over the whole grid as one matrix product:

    sum_i w_i k(x_i, C) = s2 * (A^T diag(w) B).ravel()[feasible]

where A (N x P) and B (N x Q) hold each observation's kernel values against the P grid
points of the prefix and the Q of the suffix. Adding the (N+1)-th observation then costs one
(P x N) @ (N x Q) product, the O(N*M) update, done by BLAS, while memory stays O(M + N*(P+Q))
instead of the O(N*M) of a stored cross-covariance. Means and variances are updated
incrementally and equal a full recompute (`full_posterior`) to rounding error.

Written here rather than taken from scikit-learn because GaussianProcessRegressor.predict
recomputes the N x M cross-covariance at every call (see benchmarks/bench_bayesian.py).
"""

from __future__ import annotations

import math
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from scipy.linalg import cho_factor, cho_solve, solve_triangular
from scipy.special import erfcx, log_ndtr

if TYPE_CHECKING:
    from gaitctl.core.space import ParameterSpace

JITTER = 1e-10  # added to the noise variance so a repeated point never makes K singular
_MIN_VARIANCE = 1e-30


class GridGP:
    """Posterior of a GP (fixed hyperparameters) at the feasible points of a grid.

    `levels[j]` are the values of dimension j; `feasible` the flat C-order indices of the
    candidate points into the full grid; `prior_mean` the prior mean at each candidate.
    """

    def __init__(self, levels: list[np.ndarray], feasible: np.ndarray, length_scales: np.ndarray,
                 signal_variance: float, noise_variance: float, prior_mean: np.ndarray | float = 0.0,
                 chunk: int = 1 << 18):
        self.levels = [np.asarray(level, dtype=float) for level in levels]
        self.feasible = np.asarray(feasible, dtype=np.int64)
        self.length_scales = np.asarray(length_scales, dtype=float)
        self.signal_variance = float(signal_variance)
        self.noise_variance = float(noise_variance)
        self.chunk = chunk
        sizes = [len(level) for level in self.levels]
        self._split = _balanced_split(sizes)
        self._p = math.prod(sizes[: self._split])
        self._q = math.prod(sizes[self._split:])
        m = len(self.feasible)
        self.prior = np.broadcast_to(np.asarray(prior_mean, dtype=float), (m,)).copy()
        self.mean = self.prior.copy()
        self.variance = np.full(m, self.signal_variance)
        self.x = np.empty((0, len(self.levels)))
        self.y = np.empty(0)
        self._prior_at_x = np.empty(0)
        self._chol = np.empty((0, 0))
        self._beta = np.empty(0)
        self._a = np.empty((0, self._p))
        self._b = np.empty((0, self._q))

    @property
    def n(self) -> int:
        return len(self.y)

    # -- kernel pieces ---------------------------------------------------------------------
    def _per_dim(self, x: np.ndarray) -> list[np.ndarray]:
        return [np.exp(-0.5 * ((level - xj) / lj) ** 2) for level, xj, lj in zip(self.levels, x, self.length_scales)]

    def _group_rows(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        per_dim = self._per_dim(x)
        return _kron(per_dim[: self._split]), _kron(per_dim[self._split:])

    def kernel(self, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
        """k between the rows of x1 (n1 x d) and x2 (n2 x d)."""
        scaled = (x1[:, None, :] - x2[None, :, :]) / self.length_scales
        return self.signal_variance * np.exp(-0.5 * np.sum(scaled**2, axis=2))

    def weighted_rows(self, weights: np.ndarray, a: np.ndarray | None = None, b: np.ndarray | None = None) -> np.ndarray:
        """sum_i weights[i] * k(x_i, C) at every candidate, in chunks of the prefix group."""
        a = self._a if a is None else a
        b = self._b if b is None else b
        out = np.empty(len(self.feasible))
        rows_per_chunk = max(1, self.chunk // max(1, self._q))
        weighted = a * weights[:, None]
        for start in range(0, self._p, rows_per_chunk):
            stop = min(self._p, start + rows_per_chunk)
            lo, hi = np.searchsorted(self.feasible, [start * self._q, stop * self._q])
            if lo == hi:
                continue
            block = (weighted[:, start:stop].T @ b).ravel()
            out[lo:hi] = block[self.feasible[lo:hi] - start * self._q]
        return self.signal_variance * out

    # -- updates ---------------------------------------------------------------------------
    def add(self, x: np.ndarray, y: float, prior_at_x: float) -> None:
        """Condition on one more observation y at point x (values, on or off the grid)."""
        x = np.asarray(x, dtype=float)
        a_row, b_row = self._group_rows(x)
        k_new = self.signal_variance * _gather(a_row, b_row, self.feasible, self._q)
        noise = self.noise_variance + JITTER
        if self.n:
            k_old = self.kernel(self.x, x[None, :])[:, 0]
            ell = solve_triangular(self._chol, k_old, lower=True, check_finite=False)
            w = solve_triangular(self._chol.T, ell, lower=False, check_finite=False)
            projected = self.weighted_rows(w)
        else:
            ell = np.empty(0)
            projected = 0.0
        d2 = self.signal_variance + noise - float(ell @ ell)
        d = math.sqrt(max(d2, JITTER))
        v = (k_new - projected) / d
        residual = y - prior_at_x
        beta_new = (residual - float(ell @ self._beta)) / d
        self.mean += v * beta_new
        self.variance -= v * v
        np.maximum(self.variance, _MIN_VARIANCE, out=self.variance)
        n = self.n
        chol = np.zeros((n + 1, n + 1))
        chol[:n, :n] = self._chol
        chol[n, :n] = ell
        chol[n, n] = d
        self._chol = chol
        self._beta = np.append(self._beta, beta_new)
        self._a = np.vstack([self._a, a_row])
        self._b = np.vstack([self._b, b_row])
        self.x = np.vstack([self.x, x])
        self.y = np.append(self.y, y)
        self._prior_at_x = np.append(self._prior_at_x, prior_at_x)

    def mean_at(self, x: np.ndarray, prior_at_x: float) -> float:
        """Posterior mean at one point anywhere (on the grid or off it)."""
        if not self.n:
            return prior_at_x
        alpha = solve_triangular(self._chol.T, self._beta, lower=False, check_finite=False)
        return prior_at_x + float(self.kernel(self.x, np.asarray(x, dtype=float)[None, :])[:, 0] @ alpha)

    def full_posterior(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and variance recomputed from scratch (for checking the incremental path)."""
        if not self.n:
            return self.prior.copy(), np.full(len(self.feasible), self.signal_variance)
        gram = self.kernel(self.x, self.x) + (self.noise_variance + JITTER) * np.eye(self.n)
        factor = cho_factor(gram, lower=True)
        alpha = cho_solve(factor, self.y - self._prior_at_x)
        mean = self.prior + self.weighted_rows(alpha)
        variance = np.empty(len(self.feasible))
        grid = self.points
        for start in range(0, len(self.feasible), self.chunk):
            cross = self.kernel(self.x, grid[start:start + self.chunk])
            solved = solve_triangular(factor[0], cross, lower=True)
            variance[start:start + self.chunk] = self.signal_variance - np.sum(solved**2, axis=0)
        return mean, np.maximum(variance, _MIN_VARIANCE)

    @cached_property
    def points(self) -> np.ndarray:
        """(M x d) values of the candidates."""
        index = np.unravel_index(self.feasible, [len(level) for level in self.levels])
        return np.stack([level[i] for level, i in zip(self.levels, index)], axis=1)


def log_expected_improvement(mean: np.ndarray, variance: np.ndarray, best: float, xi: float) -> np.ndarray:
    """log EI, accurate where EI itself underflows to zero (Ament et al., 2023, "logEI").

    EI = sigma * h(z) with z = (mean - best - xi) / sigma and h(z) = z Phi(z) + phi(z).
    """
    sigma = np.sqrt(variance)
    z = (mean - best - xi) / sigma
    return np.log(sigma) + _log_h(z)


def log_expected_improvement_with_gradient(mean: np.ndarray, variance: np.ndarray, best: float, xi: float):
    """log EI and its derivatives with respect to the mean and to the variance.

    d log h / dz = Phi(z) / h(z), taken in log space so that it stays finite where h underflows.
    """
    sigma = np.sqrt(variance)
    z = (mean - best - xi) / sigma
    log_h = _log_h(z)
    ratio = np.exp(log_ndtr(z) - log_h)
    return np.log(sigma) + log_h, ratio / sigma, (1.0 - ratio * z) / (2.0 * variance)


def _log_h(z: np.ndarray) -> np.ndarray:
    out = np.empty_like(z)
    upper = z > -1.0
    zu = z[upper]
    out[upper] = np.log(zu * np.exp(log_ndtr(zu)) + np.exp(-0.5 * zu**2) / math.sqrt(2 * math.pi))
    lower = ~upper
    zl = z[lower]
    far = zl < -1e6  # beyond this, h(z) ~ phi(z) / z^2 to double precision
    log_phi = -0.5 * zl**2 - 0.5 * math.log(2 * math.pi)
    with np.errstate(divide="ignore", invalid="ignore"):
        inner = np.log(erfcx(-zl / math.sqrt(2)) * np.abs(zl)) + 0.5 * math.log(math.pi / 2)
        near = log_phi + _log1mexp(inner)
    out[lower] = np.where(far, log_phi - 2 * np.log(np.abs(zl)), near)
    return out


def _log1mexp(x: np.ndarray) -> np.ndarray:
    """log(1 - exp(x)) for x < 0, accurate at both ends."""
    return np.where(x > -math.log(2), np.log(-np.expm1(x)), np.log1p(-np.exp(x)))


def _balanced_split(sizes: list[int]) -> int:
    """Prefix length whose grid size is closest to the suffix's (in log terms)."""
    total = math.log(math.prod(sizes)) if sizes else 0.0
    best, best_gap = 0, float("inf")
    running = 0.0
    for k in range(len(sizes) + 1):
        gap = abs(2 * running - total)
        if gap < best_gap:
            best, best_gap = k, gap
        if k < len(sizes):
            running += math.log(sizes[k])
    return best


def _kron(vectors: list[np.ndarray]) -> np.ndarray:
    out = np.ones(1)
    for v in vectors:
        out = np.multiply.outer(out, v).ravel()
    return out


def _gather(a_row: np.ndarray, b_row: np.ndarray, feasible: np.ndarray, q: int) -> np.ndarray:
    return a_row[feasible // q] * b_row[feasible % q]


def grid_gp(space: ParameterSpace, length_scales: list[float], signal_variance: float, noise_variance: float,
            prior: np.ndarray | float) -> GridGP:
    return GridGP(space.levels(), space.flat_indices(), np.asarray(length_scales), signal_variance, noise_variance, prior)
