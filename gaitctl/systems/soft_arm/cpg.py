"""The CPG phase, the motor embedding and the gait commands of the paper's Section IV.

Phase (eq. 3):        d phi / dt = omega + p(t) sin phi; the paper runs it open loop, p = 0,
                      so phi = omega t and one gait cycle lasts T = 2 pi / omega (1.40 s).
Sampling phases:      Phi_k = 2 pi k / K, k = 1..K. Crossing j (j = 1, 2, ...) is the moment the
                      unwrapped phase reaches 2 pi j / K: cycle (j - 1) // K, phase k = (j - 1) % K + 1.
Commands (eq. 7-8):   u(phi) = sum_k softmax_k(-d(phi, Phi_k)^2) mu[k], d the distance on the circle
                      (eq. 8 prints the exponent without its minus sign; a softmax that weights the
                      nearest phase most needs it). Near a cycle's ends the neighbouring crossings
                      of the adjacent cycles take part, so consecutive gaits join without a jump.
Motor history (eq. 4): mu(t) = (u(sampling time of Phi_k))_k, the commands u(t) read at the
                      crossings, so at crossing j the window U_j is the commands at crossings
                      j - JK + 1 .. j (oldest first), M x K x J numbers. The commands, not the
                      embedding values: eq. 7-8 smooth each value over its neighbours (at a crossing
                      u = 0.44 mu[k] + 0.24 (mu[k-1] + mu[k+1]) + ...), so the embedding carries
                      directions the arm never sees, and the next crossing's value already acts.
"""

from __future__ import annotations

import numpy as np

OMEGA = 4.5
K = 8
J = 3


def period(omega: float = OMEGA) -> float:
    return 2 * np.pi / omega


def phase(t: np.ndarray, omega: float = OMEGA, p: np.ndarray | None = None) -> np.ndarray:
    """Unwrapped CPG phase at times t (from phi(0) = 0): exact for p = 0, Euler steps otherwise."""
    t = np.asarray(t, float)
    if p is None:
        return omega * t
    phi = np.zeros_like(t)
    for n in range(1, len(t)):
        phi[n] = phi[n - 1] + (t[n] - t[n - 1]) * (omega + p[n - 1] * np.sin(phi[n - 1]))
    return phi


def crossing_values(gaits: np.ndarray) -> np.ndarray:
    """Commanded values per crossing (cycles * K, M) from per-cycle embeddings (cycles, M, K)."""
    return np.transpose(gaits, (0, 2, 1)).reshape(-1, gaits.shape[1])


def commands(gaits: np.ndarray, psi: np.ndarray, k: int = K) -> np.ndarray:
    """Motor commands (T, M) at unwrapped phases psi for consecutive gaits (cycles, M, K), eq. 7-8.

    Crossings before the first one repeat the first gait, those after the last repeat the last."""
    values = crossing_values(gaits)
    step = 2 * np.pi / k
    nearest = np.rint(psi / step).astype(int)  # crossing number nearest to each sample
    offsets = np.arange(-(k // 2) + 1, k // 2 + 1)
    j = nearest[:, None] + offsets[None, :]
    weights = -((psi[:, None] - j * step) ** 2)
    weights = np.exp(weights - weights.max(axis=1, keepdims=True))
    weights /= weights.sum(axis=1, keepdims=True)
    first, last = values[:k], values[-k:]
    index = j - 1
    before, after = index < 0, index >= len(values)
    picked = values[np.clip(index, 0, len(values) - 1)]
    picked = np.where(before[..., None], first[index % k], picked)
    picked = np.where(after[..., None], last[index % k], picked)
    return np.einsum("tn,tnm->tm", weights, picked)


def crossing_commands(gaits: np.ndarray, k: int = K) -> np.ndarray:
    """The commands (eq. 7-8) at crossings 1..cycles * K, (cycles * K, M), of consecutive gaits."""
    return commands(gaits, 2 * np.pi * np.arange(1, len(gaits) * k + 1) / k, k)


def crossing_times(t: np.ndarray, psi: np.ndarray, count: int, k: int = K) -> np.ndarray:
    """Times of crossings 1..count from a recorded unwrapped phase (interpolated)."""
    return np.interp(2 * np.pi * np.arange(1, count + 1) / k, psi, t)


def windows(values: np.ndarray, k: int = K, j: int = J) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Motor histories at every crossing with J full cycles behind it, from the commands at the
    crossings (crossings, M).

    Returns (crossing indices from 0, phase indices 0..K-1, windows (n, J*K*M) oldest first)."""
    span = k * j
    ends = np.arange(span - 1, len(values))
    taken = np.stack([values[e - span + 1:e + 1] for e in ends]) if len(ends) else np.zeros((0, span, values.shape[1]))
    return ends, ends % k, taken.reshape(len(ends), -1)


def repeated_windows(gaits: np.ndarray, k: int = K, j: int = J) -> np.ndarray:
    """For base gaits (P, M, K) repeated J times: the window each phase model sees, (P, K, J*K*M)."""
    smoothing = crossing_commands(np.eye(k)[None], k)  # (crossing, phase): eq. 7-8 weights of a repeated gait
    values = np.einsum("ic,pmc->pim", smoothing, gaits)  # (P, K, M): the commands at a cycle's crossings
    cyclic = np.concatenate([values] * (j + 1), axis=1)  # enough history for every phase
    out = [cyclic[:, p + 1:p + 1 + k * j] for p in range(k)]  # the J*K crossings ending at phase p
    return np.stack(out, axis=1).reshape(gaits.shape[0], k, -1)
