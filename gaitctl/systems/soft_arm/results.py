"""The soft arm runs as the paper's report reads them: each run's iterations (errors measured and
predicted, the models and gaits), and what the figures compute from them."""


from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from pydantic_core import to_jsonable_python
from scipy.stats import mannwhitneyu, wilcoxon

from gaitctl.core.errors import GaitctlError
from gaitctl.report.intervals import mean_half_width
from gaitctl.runs.log import load_artifact
from gaitctl.runs.sources import SourceRun, read_run

from . import calibrate, cpg, forward_model, tasks


# The forward-model options of cpg_bootstrap and their defaults: a log written before they
# existed reads as the paper's method, "ensemble (mlp)".
VARIANT_DEFAULTS = {"model": "mlp", "pooling": "ensemble", "bootstrap": True}
BASELINE = "ensemble (mlp)"
ALPHA = 0.05  # the level below which a variant is called worse or better than the ensemble


def variant(optimiser_options: dict) -> str:
    """The forward-model variant a run's optimiser options name: "ensemble (mlp)", "pooled
    (ridge)", "one-shot (mlp)", ...; a data-support term is added as "+ <kind> support"."""
    o = {**VARIANT_DEFAULTS, **{k: v for k, v in optimiser_options.items() if k in VARIANT_DEFAULTS}}
    kind = "one-shot" if not o["bootstrap"] else "pooled" if o["pooling"] == "pooled" else "ensemble"
    support = optimiser_options.get("support")
    return f"{kind} ({o['model']})" + (f" + {support} support" if support not in (None, "none", False) else "")


def quartiles(values) -> tuple[float, float, float]:
    """Median and interquartile range (numpy's linear percentiles)."""
    q1, median, q3 = np.percentile(np.asarray(values, dtype=float), [25, 50, 75])
    return float(median), float(q1), float(q3)


@dataclass(eq=False)  # by identity: a reused run's iterations, and their errors, are shared by the runs reusing it
class Iteration:
    trial: int
    gait: np.ndarray
    measured: float
    predicted: float | None
    model: forward_model.PhaseModels  # F^c, trained on this iteration's recording
    recording: dict[str, np.ndarray]
    selected: list[str]  # the origins of the models that synthesised this iteration's gait
    _errors: dict[Iteration, float] = field(default_factory=dict, init=False, repr=False)

    @cached_property
    def data(self) -> forward_model.Dataset:
        """D^c: the triplets of this iteration's recording."""
        return forward_model.dataset(self.recording["gaits"], self.recording["commands"], self.recording["tips"])

    def error_on(self, other: Iteration) -> float:
        """The estimation error of this iteration's model on `other`'s dataset (mm^2), computed once."""
        if other not in self._errors:
            self._errors[other] = forward_model.estimation_error(self.model, other.data)
        return self._errors[other]


@dataclass
class ArmRun:
    path: str
    task: str
    strategy: str
    target: np.ndarray
    iterations: list[Iteration] = field(default_factory=list)
    variant: str = BASELINE
    seed: int = 0
    reused: list[Iteration] = field(default_factory=list)  # the iterations of the run whose ensemble it reads
    reused_path: str | None = None
    reused_problem: str | None = None  # why the reused run could not be read (its iterations are then missing)
    reference_point: np.ndarray | None = None  # reach: the static reach point's distal XY
    reference_error: float | None = None  # reach: the error of holding the static reach point
    settle_cycles: int = cpg.J
    measure_cycles: int = 2
    reach_phase: int = 2
    tracked: bool = False  # a rig's run: scored on the tips its tracker recorded, not on a plant's truth

    def ensemble(self) -> list[Iteration]:
        """Every iteration whose model the run's ensemble holds: the reused run's, then its own."""
        return [*self.reused, *self.iterations]

    def matrix(self) -> tuple[np.ndarray, np.ndarray]:
        """Estimation error of model c on dataset c' (mm^2) and the base-gait differences (kPa^2),
        over the whole ensemble (a reuse run's includes the reused run's models and datasets)."""
        members = self.ensemble()
        error = np.array([[i.error_on(j) for j in members] for i in members])
        gaits = np.array([i.gait.ravel() for i in members])
        return error, ((gaits[:, None] - gaits[None]) ** 2).sum(axis=2)

    def correlation(self) -> float:
        error, difference = self.matrix()
        return float(np.corrcoef(error.ravel(), difference.ravel())[0, 1])

    def synthesising_models(self, iteration: Iteration) -> list[forward_model.PhaseModels]:
        """The models eq. 9 summed to synthesise `iteration`'s gait, as its learnt record names
        them ("trial N" of this run, "RUN trial N" of the reused one): the models before it."""
        own = {f"trial {i.trial}": i.model for i in self.iterations}
        reused = {f"{self.reused_path} trial {i.trial}": i.model for i in self.reused}
        return [{**reused, **own}[name] for name in iteration.selected if name in own or name in reused]

    def unresolved(self, iteration: Iteration) -> list[str]:
        """The names in `iteration`'s learnt record that name no model of the ensemble read."""
        known = {f"trial {i.trial}" for i in self.iterations}
        known |= {f"{self.reused_path} trial {i.trial}" for i in self.reused}
        return [name for name in iteration.selected if name not in known]

    def notes(self) -> list[str]:
        """What of this run the report could not read, one sentence each (empty when all of it)."""
        out = []
        if self.reused_problem is not None:
            out.append(f"{self.path}: the run whose ensemble it reuses, {self.reused_path}, cannot be read "
                       f"({self.reused_problem}); its ensemble, r and figures hold its own models only")
        for it in self.iterations:
            missing = self.unresolved(it)
            if missing and self.reused_problem is None:  # else the sentence above says why
                out.append(f"{self.path}, iteration {it.trial + 1}: {len(missing)} of the {len(it.selected)} models "
                           f"that synthesised its gait are not in the ensemble read ({', '.join(missing)}); "
                           "Fig. 2 draws the others' estimates only")
        return out

    def caveat(self) -> str:
        """The notes in a few words, for a figure's title ("" when there is none)."""
        if self.reused_problem is not None:
            return f"reused run {self.reused_path} unreadable: own models only"
        missing = sum(len(self.unresolved(it)) for it in self.iterations)
        return f"{missing} synthesising model(s) not found" if missing else ""

    def phase_points(self, iteration: Iteration, phase: int | None = None) -> np.ndarray:
        """The tips (measure cycles, 4) the tracker saw at sampling phase `phase` (default the
        reach phase) of the base gait's measured cycles."""
        commands, tips = iteration.recording["commands"], iteration.recording["tips"]
        k = (phase or self.reach_phase) - 1
        clean = self.settle_cycles + self.measure_cycles
        measured = cpg.crossing_times(commands[:, 0], commands[:, 1], clean * cpg.K)[self.settle_cycles * cpg.K:]
        measured = measured.reshape(self.measure_cycles, cpg.K)[:, k]
        return np.stack([np.interp(measured, tips[:, 0], tips[:, 1 + n]) for n in range(tasks.N)], axis=1)


def task_label(robot: dict) -> str:
    """A task as the report names it: reach by its point (reach-1..3, or its XY when given)."""
    task = robot.get("task", "double_loop")
    if task != "reach":
        return task
    if robot.get("reach_point_mm") is not None:
        x, y = robot["reach_point_mm"]
        return f"reach ({x:g}, {y:g})"
    return f"reach-{robot.get('reach_point', 1)}"


def _static_reference(robot: dict, target: np.ndarray) -> tuple[np.ndarray | None, float | None]:
    """The static reach point of the plant the run configured, and the error of holding it."""
    if robot.get("task") != "reach" or robot.get("profile") is not None or robot.get("reach_point_mm") is not None:
        return None, None
    from .robot import SoftArm  # the plant as the run built it, whatever its options

    # the log holds every option, defaults included; those at their defaults are left out, as
    # in the recipe, so that the Config built here holds as given (model_fields_set) what the
    # run's recipe gave
    fields = SoftArm.Config.model_fields
    given = {k: v for k, v in robot.items()
             if k in fields and to_jsonable_python(fields[k].get_default(call_default_factory=True)) != v}
    soft_arm = SoftArm(SoftArm.Config(**given), space=None)
    soft_arm.connect()
    point = robot.get("reach_point", 1)
    return tasks.static_reach(soft_arm.arm, point), tasks.static_reference_error(soft_arm.arm, target, point)


def _iterations(run: SourceRun) -> list[Iteration]:
    out = []
    for trial, record in sorted(run.state.final.items()):
        learnt = run.state.learnt.get(trial)
        if record["status"] != "completed" or learnt is None:
            continue
        repeat = record["repeats"][-1]
        model = forward_model.from_arrays({a["name"]: load_artifact(run.path, a) for a in learnt["artifacts"]})
        out.append(Iteration(trial, tasks.gait_from_params(record["params"]), -record["score"],
                             learnt.get("predicted_error"), model,
                             {a["name"]: load_artifact(run.path, a) for a in repeat["artifacts"]},
                             learnt.get("selected", [])))
    return out


def _load(run: SourceRun, reused: dict[Path, list[Iteration] | GaitctlError]) -> ArmRun | None:
    """One run; `reused` holds the runs whose ensembles were read already, so that the runs
    reusing one share its iterations (and the errors computed on them)."""
    recipe = run.recipe
    if recipe["robot"]["kind"] != "soft_arm" or recipe["optimiser"]["kind"] != "cpg_bootstrap":
        return None
    robot, options = recipe["robot"], recipe["optimiser"]
    iterations = _iterations(run)
    if not iterations:
        return None
    final = run.state.final[iterations[-1].trial]
    target = np.array(final["repeats"][-1]["observations"]["target"], dtype=float)
    out = ArmRun(run.path, task_label(robot), options.get("strategy", "select-last-three"), target, iterations,
                 variant(options), int(recipe.get("seed", 0)),
                 settle_cycles=robot.get("settle_cycles", cpg.J), measure_cycles=robot.get("measure_cycles", 2),
                 reach_phase=robot.get("reach_phase", 2), tracked=robot.get("profile") is not None)
    out.reference_point, out.reference_error = _static_reference(robot, target)
    source = (run.header.get("optimiser") or {}).get("ensemble")
    if source:
        out.reused_path = source["run"]
        where = Path(source["run"]).resolve()
        if where not in reused:
            try:
                reused[where] = _iterations(read_run(source["run"]))
            except GaitctlError as exc:  # not where it was read from, or damaged: noted in the report and figures
                reused[where] = exc
        if isinstance(reused[where], GaitctlError):
            out.reused_problem = str(reused[where]).replace("\n", "; ")
        else:
            out.reused = reused[where]
    return out


@dataclass(frozen=True)
class Group:
    task: str
    strategy: str
    variant: str

    @property
    def name(self) -> str:
        return f"{self.task} ({self.strategy}, {self.variant})"


@dataclass
class SoftArmReport:
    runs: list[ArmRun]

    def groups(self) -> dict[Group, list[ArmRun]]:
        """Runs by task, strategy and forward-model variant, each group's runs by seed."""
        out: dict[Group, list[ArmRun]] = {}
        for run in self.runs:
            out.setdefault(Group(run.task, run.strategy, run.variant), []).append(run)
        return {g: sorted(runs, key=lambda r: (r.seed, r.path)) for g, runs in out.items()}

    def by_task(self) -> dict[tuple[str, str], dict[str, list[ArmRun]]]:
        """(task, strategy) -> variant -> runs: the variants side by side."""
        out: dict[tuple[str, str], dict[str, list[ArmRun]]] = {}
        for group, runs in self.groups().items():
            out.setdefault((group.task, group.strategy), {})[group.variant] = runs
        return out


def extract(runs: list[SourceRun]) -> SoftArmReport | None:
    reused: dict[Path, list[Iteration] | GaitctlError] = {}
    loaded = [r for r in (_load(run, reused) for run in runs) if r is not None]
    return SoftArmReport(loaded) if loaded else None


def _at(run: ArmRun, n: int) -> float:
    """The measured error at iteration n (from 1), or the run's last if it is shorter."""
    return run.iterations[min(n, len(run.iterations)) - 1].measured


def _verdict(p: float, higher: bool) -> str:
    """A variant against the ensemble: worse or better only below ALPHA (a higher error is worse)."""
    if p < ALPHA:
        return "worse" if higher else "better"
    return f"not distinguishable at p = {ALPHA:g}"


def _one_per_seed(runs: list[ArmRun]) -> dict[int, ArmRun]:
    """The run of each seed that has exactly one (a pair is one run of each side on a seed)."""
    seeds = [r.seed for r in runs]
    return {r.seed: r for r in runs if seeds.count(r.seed) == 1}


def compare(runs: list[ArmRun], baseline: list[ArmRun]) -> dict[str, Any]:
    """A variant's runs against the ensemble's at the last iteration every run of both reached:
    the two-sided Mann-Whitney U of the variant over all runs (unpaired), and the two-sided
    Wilcoxon signed-rank test of the per-seed differences, variant minus ensemble, over the
    seeds both ran (a seed's runs share the iteration-1 recording and the swarm's and the
    training's seeds, so they pair up)."""
    n = min(len(r.iterations) for r in [*runs, *baseline])
    mine, theirs = [r.iterations[n - 1].measured for r in runs], [r.iterations[n - 1].measured for r in baseline]
    u = mannwhitneyu(mine, theirs, alternative="two-sided")
    out = {"iteration": n, "runs": [len(mine), len(theirs)], "median": quartiles(mine)[0],
           "baseline_median": quartiles(theirs)[0],
           "mann_whitney": {"U": float(u.statistic), "p": float(u.pvalue),
                            "verdict": _verdict(u.pvalue, u.statistic > len(mine) * len(theirs) / 2)},
           "wilcoxon": None}
    a, b = _one_per_seed(runs), _one_per_seed(baseline)
    seeds = sorted(a.keys() & b.keys())
    if seeds:
        d = np.array([a[s].iterations[n - 1].measured - b[s].iterations[n - 1].measured for s in seeds])
        ranked = np.count_nonzero(d)  # the zero differences are dropped (scipy's default, Wilcoxon's own)
        if ranked:
            p = float(wilcoxon(d).pvalue)
            w_plus = float(wilcoxon(d, alternative="greater").statistic)  # the ranks of the seeds the variant lost
        else:
            p, w_plus = 1.0, 0.0  # every pair equal: nothing to tell apart (scipy returns NaN)
        out["wilcoxon"] = {"seeds": seeds, "median_difference": float(np.median(d)), "W_plus": w_plus, "p": p,
                           "verdict": _verdict(p, w_plus > ranked * (ranked + 1) / 4)}
    return out


def group_summary(runs: list[ArmRun], baseline: list[ArmRun] | None = None) -> dict[str, Any]:
    """One variant's row: median and IQR at iteration 2, at the last iteration all its runs
    reached and at their best; how many runs improved from iteration 2 and from iteration 1
    (beta = 0) to that last; `compare` against the `baseline` runs; r."""
    last_n = min(len(r.iterations) for r in runs)
    second = [_at(r, 2) for r in runs]
    first = [r.iterations[0].measured for r in runs]
    last = [_at(r, last_n) for r in runs]
    best = [min(i.measured for i in r.iterations) for r in runs]
    correlations = [r.correlation() for r in runs if len(r.ensemble()) > 2]
    out = {"runs": len(runs), "seeds": [r.seed for r in runs], "iterations": [len(r.iterations) for r in runs],
           "last_iteration": last_n, "second": quartiles(second), "last": quartiles(last), "best": quartiles(best),
           "improved_from_2": sum(b < a for a, b in zip(second, last)),
           "improved_from_1": sum(b < a for a, b in zip(first, last)),
           "correlation": mean_half_width(correlations) if correlations else None,
           "correlations": correlations, "against_ensemble": compare(runs, baseline) if baseline else None,
           "below_static": None, "notes": [note for r in runs for note in r.notes()]}
    references = [r.reference_error for r in runs]
    if all(e is not None for e in references):
        out["reference_error"] = quartiles(references)[0]
        out["below_static"] = {"last": sum(v < e for v, e in zip(last, references)),
                               "best": sum(v < e for v, e in zip(best, references))}
    return out


def summary(report: SoftArmReport) -> dict[str, dict[str, dict[str, Any]]]:
    """(task, strategy) name -> variant -> its row; baselines tested against "ensemble (mlp)"."""
    out = {}
    for (task, strategy), variants in report.by_task().items():
        baseline = variants.get(BASELINE)
        out[f"{task} ({strategy})"] = {name: group_summary(runs, baseline if name != BASELINE else None)
                                       for name, runs in variants.items()}
    return out


def predicted_response(model: forward_model.PhaseModels, gait: np.ndarray, rng: np.random.Generator,
                       repeats: int = 10) -> np.ndarray:
    """Fig. 6: mean magnitude (mm) of the change F predicts d = 0..K-1 phases after one random
    change of the command of a phase of the base gait, over phases and `repeats` changes."""
    base = model.predict_gaits(gait[None])[0]
    response = np.zeros(cpg.K)
    for _ in range(repeats):
        for k in range(cpg.K):
            changed = cpg.repeated_windows(gait[None])[0].reshape(cpg.K, cpg.K * cpg.J, 6).copy()
            value = rng.uniform(0, 90, 6)
            for d in range(cpg.K):  # phase k + d sees the change d crossings back in its window
                changed[(k + d) % cpg.K, -1 - d] = value
            moved = model.predict(changed.reshape(1, cpg.K, -1))[0]
            response += np.array([np.linalg.norm(moved[(k + d) % cpg.K] - base[(k + d) % cpg.K]) for d in range(cpg.K)])
    return response / (repeats * cpg.K)


def measured_lag(recording: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    commands, tips = recording["commands"], recording["tips"]
    dt = float(commands[1, 0] - commands[0, 0])
    return calibrate.lagged_correlation(commands[:, 2:], tips[:, 1:], dt)
