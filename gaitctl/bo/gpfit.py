"""A Gaussian process with fitted hyperparameters, for Bayesian optimisation on any space.

Inputs live in the unit cube, outputs are standardised; the kernel is Matern 5/2 (as Optuna's
GPSampler and scikit-optimize's gp_minimize use) or squared-exponential, with one length scale
per input. Hyperparameters are maximum a posteriori estimates under the priors
of current BO practice (docs/bayesian.md):

* length scales: log-normal with location sqrt(2) + log(D) / 2 and scale sqrt(3) (Hvarfner,
  Hellsten and Nardi, "Vanilla Bayesian optimization performs great in high dimensions", 2024;
  BoTorch's default since 0.12), so that longer scales are preferred as the dimension grows;
* noise variance (of the standardised outputs): log-normal with location -4 and scale 1
  (BoTorch's default), bounded below by `MIN_NOISE`;
* signal variance: 1, the variance of the standardised outputs.

Written here rather than taken from scikit-learn because GaussianProcessRegressor has no
priors on its hyperparameters (only bounds, which make few-point fits run to a bound) and
gives no gradient of its posterior with respect to the inputs, which a gradient-based search
of the acquisition function needs. Its posterior equals scikit-learn's for the same
hyperparameters and kernel (tests/test_bayesian_fitted.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve, solve_triangular
from scipy.optimize import minimize

MIN_NOISE = 1e-6
MAX_NOISE = 1.0
LOG_SCALE_BOUNDS = (math.log(2.5e-2), math.log(1e3))  # BoTorch's lower bound
NOISE_PRIOR = (-4.0, 1.0)
JITTER = 1e-9


def length_scale_prior(dims: int) -> tuple[float, float]:
    """(location, scale) of the log-normal prior on each length scale in D dimensions."""
    return math.sqrt(2) + 0.5 * math.log(dims), math.sqrt(3)


def kernel_of(kind: str, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """k(r) and g = -2 dk/d(r^2) at scaled squared distances `r2`: every derivative the fit and
    the acquisition search need follows from g (d k / d log l_d = g * r2_d, d k / d p = -g * diff / l^2).
    In place where it can be: over a whole grid these arrays are the ask's largest."""
    if kind == "rbf":
        k = np.exp(-0.5 * r2)
        return k, k
    root = np.sqrt(5.0 * r2)
    decay = np.exp(-root)
    g = root + 1.0
    k = np.multiply(r2, 5.0 / 3.0)
    k += g
    k *= decay
    g *= decay
    g *= 5.0 / 3.0
    return k, g


@dataclass(frozen=True)
class Hyperparameters:
    length_scales: np.ndarray
    noise_variance: float  # of the standardised outputs
    kernel: str  # "matern52" or "rbf"

    def as_dict(self, names: list[str]) -> dict:
        return {"length_scales": dict(zip(names, map(float, self.length_scales))),
                "noise_variance": float(self.noise_variance)}


def _sq_dist(a: np.ndarray, b: np.ndarray, scales: np.ndarray) -> np.ndarray:
    a, b = a / scales, b / scales
    d = a @ b.T
    d *= -2.0
    d += (a * a).sum(1)[:, None]
    d += (b * b).sum(1)[None, :]
    return np.maximum(d, 0.0, out=d)


def _neg_log_posterior(theta: np.ndarray, x: np.ndarray, y: np.ndarray, prior: tuple[float, float], kernel: str):
    """Minus (log marginal likelihood + log prior) and its gradient in theta = (log l, log s2)."""
    scales, noise = np.exp(theta[:-1]), math.exp(theta[-1])
    n = len(y)
    diff2 = (x[:, None, :] - x[None, :, :]) ** 2 / scales**2  # (n, n, D)
    k, g = kernel_of(kernel, diff2.sum(-1))
    try:
        factor = cho_factor(k + (noise + JITTER) * np.eye(n), lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        return 1e25, np.zeros_like(theta)
    alpha = cho_solve(factor, y, check_finite=False)
    lml = -0.5 * y @ alpha - np.log(np.diag(factor[0])).sum() - 0.5 * n * math.log(2 * math.pi)
    w = np.outer(alpha, alpha) - cho_solve(factor, np.eye(n), check_finite=False)
    grad = np.empty_like(theta)
    grad[:-1] = 0.5 * np.einsum("ij,ijd->d", w * g, diff2)
    grad[-1] = 0.5 * noise * np.trace(w)
    # log-normal densities of the length scales and the noise variance themselves (not of
    # their logarithms), as BoTorch adds them: hence the -theta term, which puts the prior's
    # mode at exp(loc - scale^2)
    log_prior, prior_grad = _log_normal(theta[:-1], *prior)
    noise_prior, noise_grad = _log_normal(theta[-1:], *NOISE_PRIOR)
    grad[:-1] += prior_grad
    grad[-1] += noise_grad[0]
    return -(lml + log_prior + noise_prior), -grad


def _log_normal(theta: np.ndarray, loc: float, spread: float) -> tuple[float, np.ndarray]:
    """log density (up to a constant) of exp(theta) under LogNormal(loc, spread), and its
    gradient in theta; flat when spread is infinite (maximum likelihood)."""
    if math.isinf(spread):
        return 0.0, np.zeros_like(theta)
    z = (theta - loc) / spread
    return float((-theta - 0.5 * z * z).sum()), -1.0 - z / spread


def fit_hyperparameters(x: np.ndarray, y: np.ndarray, rng: np.random.Generator, kernel: str, restarts: int = 3,
                        use_prior: bool = True) -> Hyperparameters:
    """MAP hyperparameters for standardised `y` at unit-cube inputs `x`: L-BFGS-B from the priors'
    modes and from `restarts - 1` random starts around them (or plain maximum likelihood from the
    same starts when `use_prior` is false)."""
    dims = x.shape[1]
    loc, spread = length_scale_prior(dims)
    starts = [np.r_[np.full(dims, loc - spread**2), NOISE_PRIOR[0] - NOISE_PRIOR[1] ** 2]]  # the modes
    for _ in range(restarts - 1):
        starts.append(np.r_[rng.normal(loc - spread**2, spread, dims), rng.normal(*NOISE_PRIOR)])
    prior = (loc, spread) if use_prior else (loc, math.inf)
    bounds = [LOG_SCALE_BOUNDS] * dims + [(math.log(MIN_NOISE), math.log(MAX_NOISE))]
    best = None
    for start in starts:
        start = np.clip(start, [b[0] for b in bounds], [b[1] for b in bounds])
        result = minimize(_neg_log_posterior, start, args=(x, y, prior, kernel), jac=True, method="L-BFGS-B",
                          bounds=bounds, options={"maxiter": 200})
        if best is None or result.fun < best.fun:
            best = result
    return Hyperparameters(np.exp(best.x[:-1]), float(math.exp(best.x[-1])), kernel)


class FittedGP:
    """Posterior of a zero-mean, unit-variance GP on standardised observations."""

    def __init__(self, x: np.ndarray, y: np.ndarray, hyper: Hyperparameters):
        self.x, self.y, self.hyper = x, y, hyper
        n = len(y)
        k, _ = kernel_of(hyper.kernel, _sq_dist(x, x, hyper.length_scales))
        self._factor = cho_factor(k + (hyper.noise_variance + JITTER) * np.eye(n), lower=True, check_finite=False)
        self._alpha = cho_solve(self._factor, y, check_finite=False)

    def predict(self, points: np.ndarray, chunk: int = 2_048) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and variance at `points` (m, D), in chunks small enough to stay in cache
        (over the 203,520-point millirobot grid at N = 143, chunks of 2,048 cost less CPU than
        chunks of 65,536, to the same bits)."""
        means, variances = [], []
        lower = self._factor[0]
        for start in range(0, len(points), chunk):
            ks, _ = kernel_of(self.hyper.kernel, _sq_dist(points[start:start + chunk], self.x, self.hyper.length_scales))
            v = solve_triangular(lower, ks.T, lower=True, check_finite=False)
            means.append(ks @ self._alpha)
            variances.append(np.maximum(1.0 - (v * v).sum(0), 1e-12))
        return np.concatenate(means), np.concatenate(variances)

    def predict_with_gradient(self, points: np.ndarray):
        """Mean and variance at `points` (m, D) and their gradients (m, D) with respect to them."""
        scales2 = self.hyper.length_scales ** 2
        ks, g = kernel_of(self.hyper.kernel, _sq_dist(points, self.x, self.hyper.length_scales))  # (m, n)
        diff = points[:, None, :] - self.x[None, :, :]  # (m, n, D)
        dks = -g[:, :, None] * diff / scales2  # d k(p, x_j) / d p
        mean = ks @ self._alpha
        dmean = np.einsum("mnd,n->md", dks, self._alpha)
        kinv_ks = cho_solve(self._factor, ks.T, check_finite=False).T  # (m, n)
        variance = 1.0 - (ks * kinv_ks).sum(1)
        dvariance = -2 * np.einsum("mnd,mn->md", dks, kinv_ks)
        floor = variance < 1e-12
        variance = np.where(floor, 1e-12, variance)
        dvariance[floor] = 0.0
        return mean, variance, dmean, dvariance
