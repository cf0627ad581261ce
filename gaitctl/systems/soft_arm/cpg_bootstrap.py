"""Bootstrapping an ensemble of CPG-phase forward models (Szadkowski et al., the soft arm paper).

One trial is one bootstrapping iteration. `ask` synthesises the base gait beta^c: zero for the
first iteration, afterwards the particle swarm's minimum of eq. 9 over the models the strategy
selects. The robot plays it with motor babbling and returns the recording; `tell` embeds the
recording into triplets, trains the forward model F^c (K MLPs) and adds it to the ensemble.
The model goes to the log through `learnt` (its weights as artifacts, the predicted
performance error of beta^c beside the measured one), so a resumed run restores it instead of
training it again; a run killed while training trains it again, identically (seeded).

Strategies (Sections V-B and V-E): `select-last-three`, the newest `selected` models;
`select-competent-three`, the `selected` models whose sensory expectation F^c(beta^c) lies
closest to the target. The sensory target comes from the robot: every execution reports the
`target` (K, N) it was given, so it is written once, in the robot's options.
`ensemble` reads the models of an earlier run (reuse for new targets), as priors read runs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.errors import InputError
from gaitctl.core.optimiser import Optimiser
from gaitctl.core.space import Continuous, ParameterSpace
from gaitctl.core.threads import one_blas_thread
from gaitctl.core.trial import FinishedTrial, Learnt, TrialStatus
from gaitctl.runs.log import load_artifact
from gaitctl.runs.sources import RunRef, RunSource, read_run, run_path, unreadable_source

from . import cpg, forward_model, pso, tasks

_TRAIN_STREAM = 4
# What the phase models take in, said in the log's header so that a reuse can refuse models
# trained on other inputs (runs from before the inputs became the commands have no marker).
_INPUTS = "commands at the sampling phases"


class CPGBootstrapConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    strategy: Literal["select-last-three", "select-competent-three"] = "select-last-three"
    selected: int = Field(3, ge=1, le=50, description="how many models the loss (eq. 9) sums")
    hidden: int = Field(100, ge=1, le=2000, description="tanh units of each phase model")
    epochs: int = Field(1000, ge=1, le=100_000, description="Adam epochs per phase model")
    l2: float = Field(1.0, ge=0, description="L2 penalty of the phase models (MLPRegressor alpha)")
    particles: int = Field(50, ge=2, le=10_000, description="swarm size")
    iterations: int = Field(500, ge=1, le=100_000, description="swarm iterations per gait synthesis")
    ensemble: RunRef | None = Field(None, description="a run whose models join the ensemble (reuse)")


@dataclass(frozen=True)
class Member:
    """One forward model F^c with the base gait beta^c of its context and where it came from."""

    model: forward_model.PhaseModels
    gait: np.ndarray
    origin: str  # "trial N" or "RUN trial N"


class CPGBootstrap(Optimiser):
    Config = CPGBootstrapConfig

    @classmethod
    def check(cls, config: CPGBootstrapConfig, space: ParameterSpace) -> list[tuple[tuple, str]]:
        names = tasks.dimension_names()
        if sorted(space.names) != sorted(names) or not all(isinstance(space.dimensions[n], Continuous) for n in names):
            return [((), f"cpg_bootstrap searches the soft arm's gait: exactly the continuous dimensions u1_1 .. u6_{cpg.K}")]
        problem = unreadable_source(config.ensemble) if config.ensemble is not None else None
        return [(("ensemble",), problem)] if problem else []

    @classmethod
    def prerequisites(cls, config: CPGBootstrapConfig) -> list[tuple[str, str]]:
        ref = config.ensemble
        return [(ref.run, ref.recipe)] if isinstance(ref, RunSource) and ref.recipe else []

    def __init__(self, config: CPGBootstrapConfig | None = None, *, space: ParameterSpace, seed: int = 0):
        super().__init__(config, space=space, seed=seed)
        names = tasks.dimension_names()
        self.low = np.array([space.dimensions[n].low for n in names])
        self.high = np.array([space.dimensions[n].high for n in names])
        self.target: np.ndarray | None = None
        self.members: list[Member] = []
        self.source: dict[str, Any] | None = None
        self._learnt: Learnt | None = None
        if self.config.ensemble is not None:
            self._read_ensemble(run_path(self.config.ensemble))

    def _read_ensemble(self, path: str) -> None:
        run = read_run(path)
        if run.header.get("optimiser", {}).get("inputs") != _INPUTS:
            raise InputError(f"{path}: its forward models were trained on the gait embedding's values, not on "
                             "the commands at the sampling phases (eq. 4) that this version feeds them; run it again")
        for trial, record in sorted(run.state.learnt.items()):
            arrays = {a["name"]: load_artifact(path, a) for a in record.get("artifacts", [])}
            model = forward_model.PhaseModels.from_arrays(arrays)
            gait = tasks.gait_from_params(run.state.final[trial]["params"])
            self.members.append(Member(model, gait, f"{path} trial {trial}"))
        if not self.members:
            raise InputError(f"{path}: the run holds no trained forward models to reuse")
        self.source = {"run": path, "log_sha256": run.log_sha256, "models": len(self.members)}

    def describe(self) -> dict[str, Any]:
        c = self.config
        return {"strategy": c.strategy, "selected": c.selected, "hidden": c.hidden, "epochs": c.epochs, "l2": c.l2,
                "particles": c.particles, "iterations": c.iterations, "K": cpg.K, "J": cpg.J, "inputs": _INPUTS,
                **({"ensemble": self.source} if self.source else {})}

    # -- the ensemble ------------------------------------------------------------------------
    def selection(self) -> list[Member]:
        """The models eq. 9 sums (w_F = 1), by the configured strategy."""
        n = self.config.selected
        if self.config.strategy == "select-last-three" or len(self.members) <= n:
            return self.members[-n:]
        expectations = np.stack([m.model.predict_gaits(m.gait[None])[0] for m in self.members])
        order = np.argsort(tasks.performance_error(expectations, self.target), kind="stable")
        return [self.members[i] for i in sorted(order[:n])]

    def predicted_errors(self, gaits: np.ndarray, members: list[Member]) -> np.ndarray:
        """Mean predicted performance error over `members` of base gaits (P, M, K)."""
        windows = cpg.repeated_windows(gaits)
        return np.mean([tasks.performance_error(m.model.predict(windows), self.target) for m in members], axis=0)

    # -- the optimiser -----------------------------------------------------------------------
    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        if self.target is None or not self.members:
            return tasks.params_from_gait(np.clip(0.0, self.low, self.high))  # iteration 1: beta = 0
        members = self.selection()
        with one_blas_thread():
            found = pso.minimise(lambda x: self.predicted_errors(x.reshape(-1, 6, cpg.K), members), self.low, self.high,
                                 particles=self.config.particles, iterations=self.config.iterations, rng=rng)
        return tasks.params_from_gait(found.best.reshape(6, cpg.K))

    def tell(self, trial: FinishedTrial) -> None:
        super().tell(trial)
        self._learnt = None
        if trial.status is not TrialStatus.COMPLETED or not trial.repeats:
            return
        measured = trial.repeats[-1]
        self.target = np.array(measured.observations["target"], dtype=float)  # None (free) -> NaN
        gait = tasks.gait_from_params(trial.params)
        members = self.selection() if self.members else []
        if trial.learnt:
            self.members.append(Member(forward_model.PhaseModels.from_arrays(trial.learnt), gait, f"trial {trial.index}"))
            return
        start = time.perf_counter()
        data = forward_model.dataset(measured.artifacts["gaits"], measured.artifacts["commands"], measured.artifacts["tips"])
        seed = int(np.random.SeedSequence([self.seed, _TRAIN_STREAM, trial.index]).generate_state(1)[0] % 2**31)
        model, loss = forward_model.train(data, hidden=self.config.hidden, epochs=self.config.epochs,
                                          l2=self.config.l2, seed=seed)
        predicted = float(self.predicted_errors(gait[None], members)[0]) if members else None
        self.members.append(Member(model, gait, f"trial {trial.index}"))
        self._learnt = Learnt({"predicted_error": predicted, "measured_error": -trial.score,
                               "selected": [m.origin for m in members], "training_loss": loss,
                               "samples": int(len(data.phases)), "training_seconds": round(time.perf_counter() - start, 3)},
                              model.to_arrays())

    def learnt(self) -> Learnt | None:
        return self._learnt
