"""The gait-dynamics forward model F of eq. 5: K phase models F_k, each a scikit-learn
MLPRegressor (M K J = 144 inputs -> 100 tanh units -> N = 4 outputs, Adam), trained on the
triplets (U, y, Phi_k) of a motor-babbling recording (Section IV-B).

Training uses scikit-learn; prediction multiplies the fitted weights directly so that a swarm
of candidate gaits is evaluated for all K phases and several models in one batched product
(`MLPRegressor.predict` would be called K times per model per swarm step). The weights are the
model's artifact: `to_arrays` / `from_arrays` round-trip it exactly.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.neural_network import MLPRegressor

from gaitctl.core.threads import one_blas_thread

from . import cpg
from .arm import P_MAX_KPA

_FIELDS = ("w1", "b1", "w2", "b2", "y_mean", "y_scale")


def scaled(windows: np.ndarray) -> np.ndarray:
    """Pressures 0..90 kPa to -1..1, the range tanh units learn from best."""
    return windows / (P_MAX_KPA / 2) - 1.0


@dataclass(frozen=True)
class PhaseModels:
    """One forward model: K stacked MLPs (w1 (K, D, H), b1 (K, H), w2 (K, H, N), b2 (K, N)) and
    each phase's output standardisation."""

    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: np.ndarray
    y_mean: np.ndarray
    y_scale: np.ndarray

    def predict(self, windows: np.ndarray) -> np.ndarray:
        """Tip positions (P, K, N) for the windows each phase model sees, (P, K, D)."""
        hidden = np.tanh(np.einsum("pkd,kdh->pkh", scaled(windows), self.w1) + self.b1)
        return (np.einsum("pkh,khn->pkn", hidden, self.w2) + self.b2) * self.y_scale + self.y_mean

    def predict_gaits(self, gaits: np.ndarray) -> np.ndarray:
        """F_k((beta)^J) for base gaits (P, M, K): the sensory expectation (P, K, N)."""
        return self.predict(cpg.repeated_windows(gaits))

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in _FIELDS}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> PhaseModels:
        return cls(**{name: np.asarray(arrays[name], float) for name in _FIELDS})


@dataclass(frozen=True)
class Dataset:
    """Triplets of one recording: motor history, measured tips, phase index (0..K-1)."""

    windows: np.ndarray
    tips: np.ndarray
    phases: np.ndarray

    def of_phase(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        chosen = self.phases == k
        return self.windows[chosen], self.tips[chosen]


def dataset(gaits: np.ndarray, commands: np.ndarray, tips: np.ndarray) -> Dataset:
    """Embed a recording: per-cycle embeddings (cycles, M, K), the command log (t, psi, u...) and
    the tracked tips (t, y...). Commands and tips are read at each crossing time (eq. 4: the
    commands sent, as logged); crossings without J full cycles of history are left out (the arm
    was still leaving rest)."""
    logged = int(np.floor(commands[-1, 1] / (2 * np.pi / cpg.K) + 1e-9))  # crossings the log reaches
    times = cpg.crossing_times(commands[:, 0], commands[:, 1], min(len(gaits) * cpg.K, logged))
    values = np.stack([np.interp(times, commands[:, 0], commands[:, 2 + m]) for m in range(gaits.shape[1])], axis=1)
    ends, phases, windows = cpg.windows(values)
    inside = times[ends] <= tips[-1, 0]
    y = np.stack([np.interp(times[ends], tips[:, 0], tips[:, 1 + n]) for n in range(tips.shape[1] - 1)], axis=1)
    return Dataset(windows[inside], y[inside], phases[inside])


def train(data: Dataset, *, hidden: int = 100, epochs: int = 1000, l2: float = 1.0,
          seed: int = 0) -> tuple[PhaseModels, float]:
    """Fit the K phase models; returns the model and the mean final training loss (scaled units).

    The paper gives no penalty. About 77 triplets per phase model against 144 inputs overfit
    with scikit-learn's default (alpha = 1e-4): on held-out babbling of this simulator the
    error was 0.90 of the data's spread; alpha = 1 gave 0.52, alpha = 3 the same."""
    parts, losses = [], []
    for k in range(cpg.K):
        x, y = data.of_phase(k)
        if len(x) < 2:
            raise ValueError(f"the recording holds {len(x)} samples of phase {k + 1}; record more cycles")
        mean, scale = y.mean(axis=0), np.maximum(y.std(axis=0), 1e-6)
        # Every epoch is run (the paper trains for a fixed 1,000): no early stop on a plateau.
        net = MLPRegressor(hidden_layer_sizes=(hidden,), activation="tanh", solver="adam", alpha=l2, max_iter=epochs,
                           n_iter_no_change=epochs + 1, tol=0.0, random_state=seed + k, shuffle=True)
        # one BLAS thread (gaitctl.core.threads): also fixes the sums' order, so the weights
        with warnings.catch_warnings(), one_blas_thread():
            warnings.simplefilter("ignore", ConvergenceWarning)
            net.fit(scaled(x), (y - mean) / scale)
        parts.append((net.coefs_[0], net.intercepts_[0], net.coefs_[1], net.intercepts_[1], mean, scale))
        losses.append(net.loss_)
    stacked = [np.stack(column) for column in zip(*parts)]
    return PhaseModels(*stacked), float(np.mean(losses))


def estimation_error(model: PhaseModels, data: Dataset) -> float:
    """Mean squared estimation error (mm^2, summed over the N outputs) of a model on a dataset."""
    by_phase = np.zeros((len(data.phases), cpg.K, data.windows.shape[1]))
    by_phase[np.arange(len(data.phases)), data.phases] = data.windows
    predicted = model.predict(by_phase)[np.arange(len(data.phases)), data.phases]
    return float(np.mean(np.sum((predicted - data.tips) ** 2, axis=1)))
