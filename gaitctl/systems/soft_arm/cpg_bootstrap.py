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

Baselines (not in the paper; docs/soft_arm.md, "Baselines"): `model` picks the kind of forward
model (the paper's `mlp`, a per-phase `ridge` regression, a recurrent `rnn`); `pooling: pooled`
keeps one model, retrained each iteration on every recording so far, in place of the ensemble;
`bootstrap: false` trains only on iteration 1's recording (babbling around beta = 0) and
synthesises every later gait from that one model.

Data support (not in the paper): eq. 9 with one targeted point has a manifold of exact zeros,
so `support` adds a term to the swarm's cost that grows where the models have no data.
`disagreement`: support_weight times the variance of the selected models' predictions (mm^2,
summed over the N outputs and averaged over the K phases as eq. 9 averages its errors), at
every output: at the targeted ones alone it is zero wherever eq. 9 is (each model predicts the
target there), so it would leave the same manifold of optima. While the ensemble holds one
model (iteration 2, unless an ensemble is reused) the variance is zero, so that iteration
minimises eq. 9 alone; the recipe check sees only the configuration (`selected`, pooling,
one-shot), not how many models exist.
`trust_region`: support_weight times TRUST_MM2_PER_KPA2 times the squared distance (kPa^2) from
the gait to the nearest of the balls of the recordings the selected models learnt from, a
hinge: each ball is centred on its recording's base gait beta^c with the RMS distance of its
babbled cycles from beta^c as radius (with 15 kPa babbling over the 48 values, about 73 kPa
around beta = 0 and 104 kPa around a 45 kPa gait), and inside a ball the term is exactly zero.
It removes eq. 9's zeros far from the data, not those inside a ball, so a one-point target
keeps a set of optima there. The reuse recipes (reuse*.yaml), whose targets are one point too,
use it as reach.yaml does; soft_arm_reuse.yaml runs them with eq. 9 alone as well.
The logged `predicted_error` is eq. 9's loss divided by the number of models it sums (the
mean of their performance errors, the term not included); `support` beside it is the term
that was added.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gaitctl.core.errors import InputError
from gaitctl.core.optimiser import Optimiser
from gaitctl.core.registry import Inapplicable
from gaitctl.core.space import Continuous, ParameterSpace
from gaitctl.core.threads import one_blas_thread
from gaitctl.core.trial import FinishedTrial, Learnt, TrialStatus
from gaitctl.runs.log import load_artifact
from gaitctl.runs.sources import RunRef, RunSource, read_run, run_path, unreadable_source

from . import cpg, forward_model, pso, tasks

_TRAIN_STREAM = 4
# kPa^2 of gait distance to mm^2 of tip error: about the square of the linear arm's (plant:
# linear) static gain in distal tip travel per kPa (docs/soft_arm.md, the measurements table's
# per-kPa row, linear column), used on either plant; the nonlinear plant's gain changes with
# pressure and falls at high pressures (the same row's nonlinear column).
TRUST_MM2_PER_KPA2 = 3.0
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
    model: Literal["mlp", "ridge", "rnn"] = Field("mlp", description="kind of forward model: the paper's MLP, "
                                                 "per-phase ridge regression, or a recurrent network")
    ridge_alpha: float = Field(forward_model.RIDGE_ALPHA, gt=0, description="L2 penalty of the ridge models")
    rnn_hidden: int = Field(16, ge=1, le=2000, description="hidden units of the recurrent model")
    rnn_epochs: int = Field(150, ge=1, le=100_000, description="training epochs of the recurrent model")
    pooling: Literal["ensemble", "pooled"] = Field("ensemble", description="an ensemble of one model per iteration, "
                                                   "or one model retrained on all recordings so far")
    bootstrap: bool = Field(True, description="false: only iteration 1's recording is learnt (one-shot)")
    support: Literal["none", "disagreement", "trust_region"] = Field(
        "none", description="data-support term added to eq. 9 (not in the paper)")
    support_weight: float = Field(1.0, ge=0, description="weight of the support term")


def _models_in_use(config: CPGBootstrapConfig) -> int:
    """How many models eq. 9 can sum at most."""
    return 1 if config.pooling == "pooled" or not config.bootstrap else config.selected


def _combination_problems(config: CPGBootstrapConfig) -> list[tuple[tuple, str]]:
    problems = []
    if config.pooling == "pooled":
        if config.strategy == "select-competent-three":
            problems.append((("pooling",), "a pooled model is one model: select-competent-three has nothing to choose "
                                           "from; use strategy: select-last-three"))
        if config.ensemble is not None:
            problems.append((("pooling",), "pooled retrains one model on this run's recordings; it cannot reuse an "
                                           "ensemble's models"))
    if not config.bootstrap:
        if config.pooling == "pooled":
            problems.append((("bootstrap",), "one-shot trains once, so pooling: pooled has nothing to pool"))
        if config.strategy == "select-competent-three":
            problems.append((("bootstrap",), "one-shot keeps one model: select-competent-three has nothing to choose "
                                             "from"))
        if config.ensemble is not None:
            problems.append((("bootstrap",), "one-shot learns only from this run's first recording; it cannot reuse "
                                             "an ensemble"))
    if config.support == "disagreement" and _models_in_use(config) < 2:
        problems.append((("support",), "disagreement is the variance between the selected models, and eq. 9 sums "
                                       "one model here; use trust_region"))
    return problems


def _inapplicable(config: CPGBootstrapConfig) -> list[Inapplicable]:
    given, idle = config.model_fields_set, []
    if "support_weight" in given and config.support == "none":
        idle.append(Inapplicable("support_weight", "support: none", "there is no support term to weigh: set support"))
    if "ridge_alpha" in given and config.model != "ridge":
        idle.append(Inapplicable("ridge_alpha", f"model: {config.model}",
                                 f"applies to model: ridge, not {config.model}"))
    idle += [Inapplicable(name, f"model: {config.model}", f"applies to model: rnn, not {config.model}")
             for name in ("rnn_hidden", "rnn_epochs") if name in given and config.model != "rnn"]
    # At its default such an option is accepted: every shipped recipe states the MLP's defaults,
    # and `--set optimiser.model=ridge` on one of them must stay valid.
    fields = type(config).model_fields
    if config.model != "mlp":
        instead = {"ridge": "ridge_alpha", "rnn": "rnn_hidden and rnn_epochs"}[config.model]
        idle += [Inapplicable(name, f"model: {config.model}", f"applies to model: mlp, not {config.model} (its "
                              f"options: {instead}); leave it out or at its default, {fields[name].default}")
                 for name in ("hidden", "epochs", "l2") if _changed(config, name)]
    if _changed(config, "selected") and _models_in_use(config) == 1:
        one, setting = (("pooling: pooled keeps one model", "pooling: pooled") if config.pooling == "pooled" else
                        ("bootstrap: false keeps one model", "bootstrap: false"))
        idle.append(Inapplicable("selected", setting, f"{one}, so eq. 9 sums that one; leave selected out or at its "
                                                      f"default, {fields['selected'].default}"))
    return idle


def _changed(config: CPGBootstrapConfig, name: str) -> bool:
    """Whether the recipe gives `name` a value other than its default."""
    return name in config.model_fields_set and getattr(config, name) != type(config).model_fields[name].default


def _ensemble_problem(header: dict[str, Any], config: CPGBootstrapConfig) -> str | None:
    """Why an earlier run's models cannot join this ensemble (its header's options), or None."""
    logged = header.get("optimiser", {})
    kind = logged.get("model", "mlp")  # runs from before model kinds trained MLPs
    if kind != config.model:
        return f"its forward models are {kind}, and this run's model is {config.model}"
    if logged.get("pooling", "ensemble") == "pooled" or not logged.get("bootstrap", True):
        return "it kept one model (pooled or one-shot), not an ensemble of one model per iteration"
    return None


@dataclass(frozen=True)
class Context:
    """A recording a model learnt from: its base gait beta^c and its babbling radius (kPa)."""

    gait: np.ndarray
    radius: float


def babbling_context(gaits: np.ndarray, base: np.ndarray) -> Context:
    """The recording's context: the RMS distance of its babbled cycles (those that are not the
    clean base gait) from the base gait."""
    distance = np.linalg.norm((gaits - base).reshape(len(gaits), -1), axis=1)
    babbled = distance[distance > 0]
    return Context(base, float(np.sqrt(np.mean(babbled ** 2))) if len(babbled) else 0.0)


@dataclass(frozen=True)
class Member:
    """One forward model F^c with the base gait beta^c of its context and where it came from."""

    model: forward_model.ForwardModel
    gait: np.ndarray
    origin: str  # "trial N" or "RUN trial N"
    contexts: tuple[Context, ...]  # the recordings it learnt from
    trained_on: tuple[str, ...]  # their origins


class CPGBootstrap(Optimiser):
    Config = CPGBootstrapConfig

    @classmethod
    def needs(cls, config: CPGBootstrapConfig) -> tuple:
        return (forward_model.TORCH,) if config.model == "rnn" else ()

    @classmethod
    def inapplicable(cls, config: CPGBootstrapConfig) -> list[Inapplicable]:
        return _inapplicable(config)

    @classmethod
    def check(cls, config: CPGBootstrapConfig, space: ParameterSpace) -> list[tuple[tuple, str]]:
        names = tasks.dimension_names()
        if sorted(space.names) != sorted(names) or not all(isinstance(space.dimensions[n], Continuous) for n in names):
            return [((), f"cpg_bootstrap searches the soft arm's gait: exactly the continuous dimensions u1_1 .. u6_{cpg.K}")]
        problems = _combination_problems(config)
        if config.ensemble is not None:
            problem = unreadable_source(config.ensemble)
            if problem is None and not (isinstance(config.ensemble, RunSource) and config.ensemble.recipe):
                problem = _ensemble_problem(read_run(run_path(config.ensemble)).header, config)
            problems += [(("ensemble",), problem)] if problem else []
        return problems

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
        self.datasets: list[forward_model.Dataset] = []  # pooled: every recording so far
        self.contexts: list[Context] = []  # of this run's recordings, in order
        self.origins: list[str] = []
        self.source: dict[str, Any] | None = None
        self._learnt: Learnt | None = None
        if self.config.ensemble is not None:
            self._read_ensemble(run_path(self.config.ensemble))

    def _read_ensemble(self, path: str) -> None:
        run = read_run(path)
        if run.header.get("optimiser", {}).get("inputs") != _INPUTS:
            raise InputError(f"{path}: its forward models were trained on the gait embedding's values, not on "
                             "the commands at the sampling phases (eq. 4) that this version feeds them; run it again")
        problem = _ensemble_problem(run.header, self.config)
        if problem:
            raise InputError(f"{path}: {problem}")
        for trial, record in sorted(run.state.learnt.items()):
            arrays = {a["name"]: load_artifact(path, a) for a in record.get("artifacts", [])}
            model = forward_model.from_arrays(arrays)
            final = run.state.final[trial]
            gait = tasks.gait_from_params(final["params"])
            recorded = {a["name"]: a for a in final["repeats"][-1]["artifacts"]}
            context = babbling_context(load_artifact(path, recorded["gaits"]), gait)
            origin = f"{path} trial {trial}"
            self.members.append(Member(model, gait, origin, (context,), (origin,)))
        if not self.members:
            raise InputError(f"{path}: the run holds no trained forward models to reuse")
        self.source = {"run": path, "log_sha256": run.log_sha256, "models": len(self.members)}

    def describe(self) -> dict[str, Any]:
        c = self.config
        by_kind = {"ridge": {"ridge_alpha": c.ridge_alpha},
                   "rnn": {"rnn_hidden": c.rnn_hidden, "rnn_epochs": c.rnn_epochs}}
        support = {"none": {}, "disagreement": {"support_weight": c.support_weight},
                   "trust_region": {"support_weight": c.support_weight, "support_mm2_per_kpa2": TRUST_MM2_PER_KPA2}}
        return {"strategy": c.strategy, "selected": c.selected, "hidden": c.hidden, "epochs": c.epochs, "l2": c.l2,
                "particles": c.particles, "iterations": c.iterations, "K": cpg.K, "J": cpg.J, "inputs": _INPUTS,
                "model": c.model, **by_kind.get(c.model, {}), "pooling": c.pooling, "bootstrap": c.bootstrap,
                "support": c.support, **support[c.support], **({"ensemble": self.source} if self.source else {})}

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
        return self.losses(gaits, members)[0]

    def losses(self, gaits: np.ndarray, members: list[Member]) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 9's loss divided by the number of models it sums, and the support term, each (P,),
        of base gaits (P, M, K)."""
        windows = cpg.repeated_windows(gaits)
        predictions = np.stack([m.model.predict(windows) for m in members])  # (C, P, K, N)
        loss = np.mean([tasks.performance_error(p, self.target) for p in predictions], axis=0)
        if self.config.support == "disagreement":
            # every output, not only the targeted ones: where each model predicts the target
            # exactly (eq. 9's zeros) they agree there, so that variance is zero on all of them
            term = predictions.var(axis=0).sum(axis=-1).mean(axis=-1)
        elif self.config.support == "trust_region":
            contexts = [c for m in members for c in m.contexts]
            flat = gaits.reshape(len(gaits), -1)
            beyond = np.min([np.maximum(np.linalg.norm(flat - c.gait.ravel(), axis=1) - c.radius, 0.0) ** 2
                             for c in contexts], axis=0)
            term = beyond * TRUST_MM2_PER_KPA2
        else:
            term = np.zeros(len(gaits))
        return loss, self.config.support_weight * term

    # -- the optimiser -----------------------------------------------------------------------
    def ask(self, rng: np.random.Generator) -> dict[str, Any]:
        if self.target is None or not self.members:
            return tasks.params_from_gait(np.clip(0.0, self.low, self.high))  # iteration 1: beta = 0
        members = self.selection()

        def cost(x: np.ndarray) -> np.ndarray:
            loss, support = self.losses(x.reshape(-1, 6, cpg.K), members)
            return loss + support

        with one_blas_thread():
            found = pso.minimise(cost, self.low, self.high, particles=self.config.particles,
                                 iterations=self.config.iterations, rng=rng)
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
        recording = measured.artifacts
        origin = f"trial {trial.index}"
        pooled = self.config.pooling == "pooled"
        if pooled:  # replayed trials too: the next pooled model learns from every recording
            self.datasets.append(forward_model.dataset(recording["gaits"], recording["commands"], recording["tips"]))
        self.contexts.append(babbling_context(recording["gaits"], gait))
        self.origins.append(origin)
        contexts, trained_on = (tuple(self.contexts), tuple(self.origins)) if pooled else \
            ((self.contexts[-1],), (origin,))
        if not self.config.bootstrap and self.members:  # one-shot: nothing is learnt after the first recording
            if not trial.learnt:
                self._note(gait, members, -trial.score, self.members[-1], {})
            return
        if trial.learnt:  # replayed: the model as it was trained
            self._keep(Member(forward_model.from_arrays(trial.learnt), gait, origin, contexts, trained_on))
            return
        start = time.perf_counter()
        data = forward_model.concatenated(self.datasets) if pooled else \
            forward_model.dataset(recording["gaits"], recording["commands"], recording["tips"])
        seed = int(np.random.SeedSequence([self.seed, _TRAIN_STREAM, trial.index]).generate_state(1)[0] % 2**31)
        c = self.config
        options = {"mlp": {"hidden": c.hidden, "epochs": c.epochs, "l2": c.l2, "seed": seed},
                   "ridge": {"alpha": c.ridge_alpha},
                   "rnn": {"hidden": c.rnn_hidden, "epochs": c.rnn_epochs, "seed": seed}}[c.model]
        model, loss = forward_model.train(data, kind=c.model, **options)
        member = Member(model, gait, origin, contexts, trained_on)
        self._note(gait, members, -trial.score, member, {"training_loss": loss, "samples": int(len(data.phases)),
                                                          "training_seconds": round(time.perf_counter() - start, 3)})
        self._keep(member)

    def _keep(self, member: Member) -> None:
        if self.config.pooling == "pooled":
            self.members = [member]  # the pooled model replaces its predecessor
        else:
            self.members.append(member)

    def _note(self, gait: np.ndarray, members: list[Member], measured: float, member: Member,
              training: dict[str, Any]) -> None:
        """The learnt record: the models that chose the gait, what they predicted, and the model
        after this iteration (one-shot: the first one again, as nothing was trained)."""
        predicted, support = None, {}
        if members:
            loss, term = self.losses(gait[None], members)
            predicted = float(loss[0])
            support = {"support": float(term[0])} if self.config.support != "none" else {}
        self._learnt = Learnt({"predicted_error": predicted, **support, "measured_error": measured,
                               "selected": [m.origin for m in members], "trained_on": list(member.trained_on),
                               **training}, member.model.to_arrays())

    def learnt(self) -> Learnt | None:
        return self._learnt
