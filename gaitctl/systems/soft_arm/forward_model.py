"""The gait-dynamics forward model F of eq. 5: K phase models F_k, each a scikit-learn
MLPRegressor (M K J = 144 inputs -> 100 tanh units -> N = 4 outputs, Adam), trained on the
triplets (U, y, Phi_k) of a motor-babbling recording (Section IV-B).

Beside the paper's MLP (kind "mlp") two baselines share its interface (`ForwardModel`): a
per-phase ridge regression ("ridge", `RidgeModels`) and a recurrent network ("rnn",
`gaitctl.systems.soft_arm.rnn_model`, imported only when used: it needs PyTorch). `train`
makes one of a kind, `from_arrays` rebuilds any kind from its logged arrays (their `kind`
array names it; arrays without one are an MLP's, as logged before there were other kinds).

Training uses scikit-learn; prediction multiplies the fitted weights directly so that a swarm
of candidate gaits is evaluated for all K phases and several models in one batched product
(`MLPRegressor.predict` would be called K times per model per swarm step). The weights are the
model's artifact: `to_arrays` / `from_arrays` round-trip it exactly.
"""

from __future__ import annotations

import importlib
import warnings
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.linear_model import Ridge
from sklearn.neural_network import MLPRegressor

from gaitctl.core.extras import Extra
from gaitctl.core.threads import one_blas_thread

from . import cpg
from .arm import P_MAX_KPA

_FIELDS = ("w1", "b1", "w2", "b2", "y_mean", "y_scale")
KINDS = ("mlp", "ridge", "rnn")
TORCH = Extra("rnn", ("torch",), "PyTorch")  # the rnn kind's training; its prediction is NumPy's
# On held-out babbling of the linear arm, plant: linear (docs/soft_arm.md, "Baselines"), chosen
# on prediction error, not on the bootstrapping result.
RIDGE_ALPHA = 0.05


class ForwardModel(Protocol):
    """What the optimiser and the report need of a forward model, whatever its kind."""

    kind: ClassVar[str]

    def predict(self, windows: np.ndarray) -> np.ndarray:
        """Tip positions (P, K, N) for the windows each phase model sees, (P, K, D)."""

    def predict_at(self, windows: np.ndarray, phases: np.ndarray) -> np.ndarray:
        """Tip positions (n, N) for windows (n, D), each seen by the model of its phase (n,)."""

    def predict_gaits(self, gaits: np.ndarray) -> np.ndarray:
        """F_k((beta)^J) for base gaits (P, M, K): the sensory expectation (P, K, N)."""

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The model's artifact, its `kind` array included; `from_arrays` rebuilds it exactly."""


def scaled(windows: np.ndarray) -> np.ndarray:
    """Pressures 0..90 kPa to -1..1, the range tanh units learn from best."""
    return windows / (P_MAX_KPA / 2) - 1.0


def _by_phase(windows: np.ndarray, phases: np.ndarray, outputs: int, phase_model) -> np.ndarray:
    """Each row of windows (n, D) through `phase_model(k, scaled rows)` of its phase: one product
    per phase model (gathering each row's weights would copy them n times)."""
    x, out = scaled(windows), np.empty((len(windows), outputs))
    for k in np.unique(phases):
        rows = phases == k
        out[rows] = phase_model(k, x[rows])
    return out


@dataclass(frozen=True)
class PhaseModels:
    """One forward model: K stacked MLPs (w1 (K, D, H), b1 (K, H), w2 (K, H, N), b2 (K, N)) and
    each phase's output standardisation."""

    kind: ClassVar[str] = "mlp"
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

    def predict_at(self, windows: np.ndarray, phases: np.ndarray) -> np.ndarray:
        def phase_model(k: int, x: np.ndarray) -> np.ndarray:
            hidden = np.tanh(x @ self.w1[k] + self.b1[k])
            return (hidden @ self.w2[k] + self.b2[k]) * self.y_scale[k] + self.y_mean[k]
        return _by_phase(windows, phases, self.w2.shape[2], phase_model)

    def predict_gaits(self, gaits: np.ndarray) -> np.ndarray:
        """F_k((beta)^J) for base gaits (P, M, K): the sensory expectation (P, K, N)."""
        return self.predict(cpg.repeated_windows(gaits))

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"kind": np.array(self.kind), **{name: getattr(self, name) for name in _FIELDS}}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> PhaseModels:
        return cls(**{name: np.asarray(arrays[name], float) for name in _FIELDS})


@dataclass(frozen=True)
class RidgeModels:
    """K per-phase ridge regressions (coef (K, N, D), intercept (K, N)) on the same scaled
    windows as the MLP: the linear baseline."""

    kind: ClassVar[str] = "ridge"
    coef: np.ndarray
    intercept: np.ndarray

    def predict(self, windows: np.ndarray) -> np.ndarray:
        return np.einsum("pkd,knd->pkn", scaled(windows), self.coef) + self.intercept

    def predict_at(self, windows: np.ndarray, phases: np.ndarray) -> np.ndarray:
        return _by_phase(windows, phases, self.coef.shape[1], lambda k, x: x @ self.coef[k].T + self.intercept[k])

    def predict_gaits(self, gaits: np.ndarray) -> np.ndarray:
        return self.predict(cpg.repeated_windows(gaits))

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"kind": np.array(self.kind), "coef": self.coef, "intercept": self.intercept}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> RidgeModels:
        # C order whatever was stored: einsum sums in memory order, and the predictions must be equal to the bit
        return cls(np.ascontiguousarray(arrays["coef"], float), np.ascontiguousarray(arrays["intercept"], float))


def _rnn_module() -> Any:
    return importlib.import_module("gaitctl.systems.soft_arm.rnn_model")  # it imports torch only to train


def kind_of(arrays: dict[str, np.ndarray]) -> str:
    """The kind of model logged arrays hold; without a marker, the MLP (runs from before kinds)."""
    return str(arrays["kind"]) if "kind" in arrays else "mlp"


def from_arrays(arrays: dict[str, np.ndarray]) -> ForwardModel:
    """Any kind of forward model from its logged arrays."""
    kind = kind_of(arrays)
    if kind == "mlp":
        return PhaseModels.from_arrays(arrays)
    if kind == "ridge":
        return RidgeModels.from_arrays(arrays)
    if kind == "rnn":
        return _rnn_module().RecurrentModel.from_arrays(arrays)
    raise ValueError(f"unknown forward model kind {kind!r} (known: {', '.join(KINDS)})")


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


def concatenated(datasets: list[Dataset]) -> Dataset:
    """The triplets of several recordings as one dataset, in the order given."""
    return Dataset(*(np.concatenate([getattr(d, f) for d in datasets]) for f in ("windows", "tips", "phases")))


def train(data: Dataset, *, kind: str = "mlp", **options: Any) -> tuple[ForwardModel, float]:
    """A forward model of `kind` fitted to `data` and its training loss. Options by kind:
    mlp `hidden`, `epochs`, `l2`, `seed` (`train_mlp`); ridge `alpha` (`train_ridge`); rnn
    `hidden`, `epochs`, `seed` (`rnn_model.train`)."""
    if kind == "mlp":
        return train_mlp(data, **options)
    if kind == "ridge":
        return train_ridge(data, **options)
    if kind == "rnn":
        return _rnn_module().train(data, **options)
    raise ValueError(f"unknown forward model kind {kind!r} (known: {', '.join(KINDS)})")


def _phase_samples(data: Dataset, k: int) -> tuple[np.ndarray, np.ndarray]:
    x, y = data.of_phase(k)
    if len(x) < 2:
        raise ValueError(f"the recording holds {len(x)} samples of phase {k + 1}; record more cycles")
    return x, y


def train_ridge(data: Dataset, *, alpha: float = RIDGE_ALPHA) -> tuple[RidgeModels, float]:
    """Fit K scikit-learn Ridge models (closed form, so no seed); returns the model and its mean
    squared training error (mm^2 summed over the outputs)."""
    coef, intercept, losses = [], [], []
    for k in range(cpg.K):
        x, y = _phase_samples(data, k)
        with one_blas_thread():
            fitted = Ridge(alpha=alpha).fit(scaled(x), y)
            losses.append(float(np.mean(np.sum((fitted.predict(scaled(x)) - y) ** 2, axis=1))))
        coef.append(fitted.coef_)
        intercept.append(fitted.intercept_)
    return RidgeModels(np.ascontiguousarray(np.stack(coef)), np.stack(intercept)), float(np.mean(losses))


def train_mlp(data: Dataset, *, hidden: int = 100, epochs: int = 1000, l2: float = 1.0,
              seed: int = 0) -> tuple[PhaseModels, float]:
    """Fit the K phase models; returns the model and the mean final training loss (scaled units).

    The paper gives no penalty. About 77 triplets per phase model against 144 inputs overfit
    with scikit-learn's default (alpha = 1e-4): on held-out babbling of the linear arm (plant:
    linear) its error was larger than alpha = 1's (docs/soft_arm.md, "The method": a comparison
    made once, which no committed script repeats)."""
    parts, losses = [], []
    for k in range(cpg.K):
        x, y = _phase_samples(data, k)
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


def estimation_error(model: ForwardModel, data: Dataset) -> float:
    """Mean squared estimation error (mm^2, summed over the N outputs) of a model on a dataset."""
    predicted = model.predict_at(data.windows, data.phases)
    return float(np.mean(np.sum((predicted - data.tips) ** 2, axis=1)))
