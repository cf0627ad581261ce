"""A recurrent forward model of the soft arm, the foil of the paper's related work (Sections I-II:
"a dynamics model can be trained using the Recurrent Neural Networks, thus representing the
dynamic state internally").

One GRU (1 layer, `hidden` units) reads a phase model's input window as a sequence: the window's
J*K*6 values, oldest first (cpg.windows), are J*K = 24 steps of the 6 commands, and a linear
read-out of the last hidden state gives the N = 4 tip coordinates. It is ONE network for all K
phases with no phase input: the dynamic state must be carried by the network from the command
history itself, which is what a recurrent forward model does, where the paper's method gives the
state to K phase models as the CPG's phase. The history is sampled at the CPG's crossings, the
same information the MLP phase models get (forward_model), so the two differ in the model alone.

Library: PyTorch (torch.nn.GRU, Adam). scikit-learn has no recurrent network; torch is already
gaitctl's dependency for optuna_gp (the `optuna` extra), is installed alone as the `rnn` extra,
and runs a deterministic float64 CPU training. Prediction runs the GRU's forward pass in NumPy
from the stored weights (`_gru_last`), equal to torch's to rounding.

The model's artifact is `to_arrays`: the GRU's weights in torch's layout (gates r, z, n), the
read-out, the output standardisation, `kind` = "rnn" and `hidden`; `from_arrays` restores it
exactly and refuses arrays of another kind.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from gaitctl.core.extras import require

from . import cpg
from .forward_model import TORCH, Dataset, scaled

KIND = "rnn"
COMMANDS = 6  # chambers: the values of one crossing, one step of the sequence
_FIELDS = ("w_ih", "w_hh", "b_ih", "b_hh", "w_out", "b_out", "y_mean", "y_scale")


def _gru_last(x: np.ndarray, w_ih: np.ndarray, w_hh: np.ndarray, b_ih: np.ndarray, b_hh: np.ndarray) -> np.ndarray:
    """The last hidden state (B, H) of torch.nn.GRU (h0 = 0) over sequences x (B, T, inputs).

    By hand because torch's per-call overhead and its float64 sigmoid made a swarm's predict
    (400 sequences of 24 steps) slower than this loop. sigmoid(a) = (1 + tanh(a / 2)) / 2, the
    halves folded into the weights (powers of two: exact). Each step is one product of
    [x_t, h, 1] with the stacked weights (built per step: all steps' input products at once,
    24 x 400 x 3H, left the cache and were slower) and ten in-place operations."""
    h3 = w_hh.shape[0]
    hidden = h3 // 3
    m = x.shape[2]
    rz_, n_ = slice(0, 2 * hidden), slice(2 * hidden, h3)
    # columns: (r, z pre-activations) / 2, W_in x + b_in, (W_hn h + b_hn) / 2 (r multiplies it alone)
    w = np.zeros((m + hidden + 1, 4 * hidden))
    w[:m, rz_] = 0.5 * w_ih[rz_].T
    w[m:m + hidden, rz_] = 0.5 * w_hh[rz_].T
    w[-1, rz_] = 0.5 * (b_ih[rz_] + b_hh[rz_])
    w[:m, n_] = w_ih[n_].T
    w[-1, n_] = b_ih[n_]
    w[m:m + hidden, h3:] = 0.5 * w_hh[n_].T
    w[-1, h3:] = 0.5 * b_hh[n_]
    batch, steps, _ = x.shape
    rows = np.ones((steps, batch, m + hidden + 1))
    rows[:, :, :m] = np.swapaxes(x, 0, 1)
    h = np.zeros((batch, hidden))
    gates = np.empty((batch, 4 * hidden))
    n = np.empty((batch, hidden))
    spare = np.empty((batch, hidden))
    for step in range(steps):
        row = rows[step]
        row[:, m:m + hidden] = h
        np.matmul(row, w, out=gates)
        rz = gates[:, rz_]
        np.tanh(rz, out=rz)  # 2 r - 1 and 2 z - 1
        hn = gates[:, h3:]
        np.multiply(rz[:, :hidden], hn, out=n)  # r (W_hn h + b_hn) = (1 + tanh) hn
        n += hn
        n += gates[:, n_]
        np.tanh(n, out=n)
        h -= n  # h' = n + z (h - n)
        np.multiply(rz[:, hidden:], h, out=spare)
        h += spare
        h *= 0.5
        h += n
    return h


@dataclass(frozen=True)
class RecurrentModel:
    """One GRU forward model: w_ih (3H, 6), w_hh (3H, H), b_ih (3H), b_hh (3H) as torch.nn.GRU
    holds them, the read-out w_out (N, H), b_out (N), and the outputs' standardisation."""

    kind: ClassVar[str] = KIND
    w_ih: np.ndarray
    w_hh: np.ndarray
    b_ih: np.ndarray
    b_hh: np.ndarray
    w_out: np.ndarray
    b_out: np.ndarray
    y_mean: np.ndarray
    y_scale: np.ndarray

    @property
    def hidden(self) -> int:
        return self.w_hh.shape[1]

    def predict_windows(self, windows: np.ndarray) -> np.ndarray:
        """Tip positions (n, N) for motor histories (n, D), D = J*K*6, oldest first."""
        sequences = scaled(np.asarray(windows, float)).reshape(len(windows), -1, COMMANDS)
        last = _gru_last(sequences, self.w_ih, self.w_hh, self.b_ih, self.b_hh)
        return (last @ self.w_out.T + self.b_out) * self.y_scale + self.y_mean

    def predict(self, windows: np.ndarray) -> np.ndarray:
        """Tip positions (P, K, N) for the windows of each phase, (P, K, D): one network for all."""
        p, k, d = windows.shape
        return self.predict_windows(windows.reshape(p * k, d)).reshape(p, k, -1)

    def predict_at(self, windows: np.ndarray, phases: np.ndarray) -> np.ndarray:
        """Tip positions (n, N) for windows (n, D); the phase is in the history, not an input."""
        return self.predict_windows(windows)

    def predict_gaits(self, gaits: np.ndarray) -> np.ndarray:
        """The sensory expectation (P, K, N) of base gaits (P, M, K) repeated J times."""
        return self.predict(cpg.repeated_windows(gaits))

    def to_arrays(self) -> dict[str, np.ndarray]:
        arrays = {name: getattr(self, name) for name in _FIELDS}
        return {**arrays, "kind": np.array(KIND), "hidden": np.array(self.hidden)}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> RecurrentModel:
        kind = str(np.asarray(arrays.get("kind", "")))
        if kind != KIND:
            raise ValueError(f"the arrays are a forward model of kind {kind!r}, not {KIND!r}")
        model = cls(**{name: np.asarray(arrays[name], float) for name in _FIELDS})
        if model.hidden != int(arrays["hidden"]):
            raise ValueError(f"the arrays say hidden = {int(arrays['hidden'])} but hold a GRU of {model.hidden} units")
        return model


@contextlib.contextmanager
def _torch_threads(count: int) -> Iterator[None]:
    """torch on `count` threads, the previous count restored after (torch keeps it process-wide)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def train(data: Dataset, *, hidden: int = 16, epochs: int = 150, seed: int = 0, lr: float = 1e-2,
          weight_decay: float = 0.0, batch: int = 128) -> tuple[RecurrentModel, float]:
    """Fit the GRU on all triplets of a recording (phases pooled); returns the model and its final
    mean squared training error in standardised units (1.0: no better than the mean).

    Adam on mini-batches of `batch` triplets in an order drawn from `seed`, float64, one torch
    thread: two trainings with one seed give identical weights.

    The defaults were chosen on held-out babbling of the linear arm (plant: linear): one
    iteration's recording (80 babbling cycles) of each of three base gaits (zero, 45 +- 15 kPa,
    uniform 0-90), tested on a second recording of the same gait, over 16 to 64 units, 60 and
    150 epochs, weight decay and full batches (docs/soft_arm.md, "Baselines"; a comparison made
    once, which no committed script repeats). Every set-up's held-out error was below the MLP
    phase models' (forward_model.train_mlp), training error stayed below held-out error, more
    units lowered it and weight decay did not. 16 units were the most that kept a 50-particle
    swarm's predict (400 sequences) inside 3 ms (timed once with the comparison)."""
    require("the recurrent forward model's training", TORCH)
    import torch

    if len(data.windows) < 2:
        raise ValueError(f"the recording holds {len(data.windows)} triplets; record more cycles")
    mean, scale = data.tips.mean(axis=0), np.maximum(data.tips.std(axis=0), 1e-6)
    x = torch.from_numpy(scaled(data.windows).reshape(len(data.windows), -1, COMMANDS).astype(float))
    y = torch.from_numpy((data.tips - mean) / scale)
    with _torch_threads(1):
        torch.manual_seed(seed)
        gru = torch.nn.GRU(COMMANDS, hidden, batch_first=True, dtype=torch.float64)
        out = torch.nn.Linear(hidden, y.shape[1], dtype=torch.float64)
        parameters = [*gru.parameters(), *out.parameters()]
        optimiser = torch.optim.Adam(parameters, lr=lr, weight_decay=weight_decay)
        order = torch.Generator().manual_seed(seed)

        def forward(inputs: torch.Tensor) -> torch.Tensor:
            return out(gru(inputs)[1][0])

        for _ in range(epochs):
            for chosen in torch.randperm(len(x), generator=order).split(batch):
                optimiser.zero_grad()
                loss = torch.mean((forward(x[chosen]) - y[chosen]) ** 2)
                loss.backward()
                optimiser.step()
        with torch.no_grad():
            final = float(torch.mean((forward(x) - y) ** 2))
    weights = [p.detach().numpy().copy() for p in (gru.weight_ih_l0, gru.weight_hh_l0, gru.bias_ih_l0,
                                                   gru.bias_hh_l0, out.weight, out.bias)]
    return RecurrentModel(*weights, mean, scale), final
