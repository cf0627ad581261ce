"""Optimisers compared over seeds, as plain data: per problem, budget and optimiser the median
and inter-quartile range of the best-so-far curves, simple regret, P_LR and ranks, and a
two-sided Mann-Whitney U test between each pair of optimisers.

An online learner (gaitctl/runs/online.py) is judged by the mean score of its last `RECENT` trials
at each budget, and its curve is that moving mean: its best trial is one lucky step. Online
and other optimisers of one problem are never ranked or tested together (one judged by a mean,
the other by a maximum, the maximum would win): each is ranked among its own, with a note.

The runs come labelled (`Member`): by a campaign's manifest, or, for any set of runs, by what
their logs say (problem = recipe name, optimiser = kind, budget = budget.trials).
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from gaitctl.core.recipe import logged_as_read
from gaitctl.runs.online import RECENT, recent_mean

from .extract import RunReport, p_lr

BEST, RECENT_MEAN = "best", "recent_mean"  # what a run is judged by: its best score, or an online run's recent mean


@dataclass(frozen=True)
class Member:
    problem: str
    optimiser: str
    budget: int
    seed: int
    optimum: float | None
    report: RunReport


@dataclass(frozen=True)
class Curve:
    """Best so far (an online learner: the mean of the last RECENT trials) after each completed
    trial: median and quartiles over the runs reaching it."""

    problem: str
    budget: int
    optimiser: str
    runs: list[int]  # per trial: how many runs it summarises
    median: list[float]
    q25: list[float]
    q75: list[float]
    statistic: str = BEST  # BEST: best so far; RECENT_MEAN: the moving mean of an online learner


@dataclass(frozen=True)
class Rank:
    problem: str
    budget: int
    optimiser: str
    runs: int
    median: float  # of each run's result: its best score, or an online run's recent mean (`statistic`)
    q25: float
    q75: float
    median_regret: float | None  # optimum - the best measured score, where the optimum is known (noise included)
    median_p_lr: float
    mean_rank: float  # among every run of the problem at this budget judged as these are; 1 is the best
    statistic: str = BEST


@dataclass(frozen=True)
class Pair:
    problem: str
    budget: int
    first: str
    second: str
    u: float  # the first optimiser's U statistic
    p: float  # two-sided
    statistic: str = BEST


@dataclass(frozen=True)
class Comparison:
    curves: list[Curve]
    ranks: list[Rank]
    pairs: list[Pair]
    score_unit: str = ""  # the unit every problem shares, "" when they differ
    skipped: list[tuple[str, str]] = field(default_factory=list)  # (run, why it is not compared)
    problem_units: dict[str, str] = field(default_factory=dict)  # each problem's own unit
    notes: list[str] = field(default_factory=list)  # problems whose online and other optimisers are ranked apart

    def unit_of(self, problem: str) -> str:
        return self.problem_units.get(problem, self.score_unit)

    def as_json(self) -> dict:
        return asdict(self)


def members_of_runs(run_dirs: list[Path]) -> list[Member]:
    """Runs labelled by their logs: problem = recipe name, optimiser = its kind and the options
    in which runs of that kind differ (`nelder_mead(initial_step=0.3)`), so two configurations
    of one kind are never one row."""
    from .run import load_run

    runs = list(map(load_run, run_dirs))
    # as a resume reads each: two runs that differ only in an option idle in one ran alike
    sections = [logged_as_read(run.recipe, ("optimiser",)).get("optimiser") or {} for run in runs]
    return [Member(run.summary.name, _optimiser_label(section, sections), run.summary.budget, run.recipe["seed"],
                   None, run.summary) for run, section in zip(runs, sections)]


def _optimiser_label(section: dict, sections: list[dict]) -> str:
    kind = section.get("kind", "")
    same_kind = [s for s in sections if s.get("kind", "") == kind]
    keys = sorted({key for s in same_kind for key in s} - {"kind"})
    differing = [key for key in keys if len({repr(s.get(key)) for s in same_kind}) > 1]
    if not differing:
        return kind
    return f"{kind}({', '.join(f'{key}={section.get(key)!r}' for key in differing)})"


def comparable(members: list[Member], counts: list[int] | None) -> tuple[list[Member], list[tuple[str, str]]]:
    """The members to compare, and those left out with why: without `counts`, runs that have
    not ended completed; with them, each run read at every count N (`at_evaluations`), where a
    run that has not done N trials, and has not ended completed (a converged simplex may end
    early), is left out of row N."""
    if counts:
        return at_evaluations(members, counts)
    unfinished = [m for m in members if m.report.status != "completed"]
    return ([m for m in members if m not in unfinished],
            [(m.report.run, f"{m.report.status}, {m.report.trials} of {m.budget} trials") for m in unfinished])


def at_evaluations(members: list[Member], counts: list[int]) -> tuple[list[Member], list[tuple[str, str]]]:
    """Each run read after its first N trials, for every N in `counts` its budget reaches, and
    labelled with budget N: one campaign of 50-trial runs compared at 20 and at 50. (An optimiser
    that does not plan by its budget proposes the same first 20 trials in a run of 20 as in
    one of 50.) Each seed counts once at N: of its runs, the one of the smallest budget that
    reaches N. A seed whose runs are all short of N trials and unfinished is listed as skipped."""
    out, skipped = [], []
    for count in counts:
        # one sample per seed: a campaign with budgets 20 and 50 has two runs of each seed whose
        # first 20 trials are alike, and counting both would double the seeds a test sees
        runs: dict[tuple, list[Member]] = {}
        for m in members:
            if m.budget >= count:
                runs.setdefault((m.problem, m.optimiser, m.seed), []).append(m)
        for same in runs.values():
            reached = [m for m in same if m.report.trials >= count or m.report.status == "completed"]
            if not reached:
                m = min(same, key=lambda m: m.budget)
                skipped.append((m.report.run, f"at {count}: {m.report.trials} of {count} trials"))
                continue
            m = min(reached, key=lambda m: m.budget)  # the run planned for this budget, else the next
            out.append(replace(m, budget=count, report=_first_trials(m.report, count)))
    return out, skipped


def _first_trials(report: RunReport, count: int) -> RunReport:
    """`report` as it stood after its first `count` trials (a moving mean's prefix is its own)."""
    keep = [i for i, trial in enumerate(report.trial_index) if trial < count]
    scores = [report.scores[i] for i in keep]
    recent = recent_mean(scores) if report.online else None
    return replace(report, trial_index=[report.trial_index[i] for i in keep], scores=scores,
                   best_so_far=[report.best_so_far[i] for i in keep],
                   moving_mean=[report.moving_mean[i] for i in keep] if report.online else [],
                   recent={"mean": recent[0], "trials": recent[1]} if recent else None)


def compare(members: list[Member], skipped: list[tuple[str, str]] = ()) -> Comparison:
    """`skipped`: runs already left out (`comparable`), listed with the report."""
    groups: dict[tuple[str, int], dict[str, list[Member]]] = {}
    skipped = [*skipped, *((m.report.run, "no completed trial") for m in members if not m.report.best_so_far)]
    for m in members:
        if m.report.best_so_far:
            groups.setdefault((m.problem, m.budget), {}).setdefault(m.optimiser, []).append(m)
    curves, ranks, pairs, notes = [], [], [], []
    for (problem, budget), by_optimiser in sorted(groups.items()):
        curves += [_curve(problem, budget, name, runs) for name, runs in by_optimiser.items()]
        apart = {statistic: {name: runs for name, runs in by_optimiser.items() if _statistic(runs) == statistic}
                 for statistic in (BEST, RECENT_MEAN)}
        for statistic, among in apart.items():
            if among:
                ranks += _ranks(problem, budget, among, statistic)
                pairs += _pairs(problem, budget, among, statistic)
        if all(apart.values()):
            notes.append(f"{problem}, {budget} trials: the online learners ({', '.join(apart[RECENT_MEAN])}) are "
                         f"ranked and tested among themselves by the mean of their last {RECENT} trials, the "
                         f"other optimisers ({', '.join(apart[BEST])}) by their best score; the two are not "
                         "ranked or tested against each other")
    units = {m.report.score_unit for m in members}
    by_problem: dict[str, set[str]] = {}
    for m in members:
        by_problem.setdefault(m.problem, set()).add(m.report.score_unit)
    return Comparison(curves, ranks, pairs, units.pop() if len(units) == 1 else "", skipped,
                      {problem: found.pop() for problem, found in by_problem.items() if len(found) == 1}, notes)


def _statistic(runs: list[Member]) -> str:
    """What an optimiser's runs are judged by: the recent mean if it learns online."""
    return RECENT_MEAN if any(m.report.online for m in runs) else BEST


def _finals(runs: list[Member]) -> np.ndarray:
    """Each run's result: an online run's mean of its last RECENT scores, as the console shows it."""
    if _statistic(runs) == RECENT_MEAN:
        return np.array([recent_mean(m.report.scores)[0] for m in runs])
    return np.array([m.report.best_so_far[-1] for m in runs])


def _curve(problem: str, budget: int, optimiser: str, runs: list[Member]) -> Curve:
    statistic = _statistic(runs)
    lines = [m.report.moving_mean if statistic == RECENT_MEAN else m.report.best_so_far for m in runs]
    table = np.full((len(runs), max(map(len, lines))), np.nan)
    for row, line in zip(table, lines):
        row[: len(line)] = line
    q25, median, q75 = np.nanpercentile(table, [25, 50, 75], axis=0)
    return Curve(problem, budget, optimiser, np.sum(~np.isnan(table), axis=0).tolist(), median.tolist(),
                 q25.tolist(), q75.tolist(), statistic)


def _ranks(problem: str, budget: int, by_optimiser: dict[str, list[Member]], statistic: str) -> list[Rank]:
    from scipy.stats import rankdata

    names = list(by_optimiser)
    finals = [_finals(by_optimiser[n]) for n in names]
    ranked = rankdata(-np.concatenate(finals))  # the highest score ranks 1; ties share the mean rank
    bounds = np.cumsum([0, *map(len, finals)])
    rows = []
    for i, name in enumerate(names):
        runs, values = by_optimiser[name], finals[i]
        optimum = runs[0].optimum
        q25, median, q75 = np.percentile(values, [25, 50, 75])
        regret = optimum is not None and statistic == BEST  # of the measured best; a mean is no best
        rows.append(Rank(problem, budget, name, len(runs), float(median), float(q25), float(q75),
                         float(np.median(optimum - values)) if regret else None,
                         float(np.median([p_lr(m.report.scores) for m in runs])),
                         float(np.mean(ranked[bounds[i]:bounds[i + 1]])), statistic))
    return sorted(rows, key=lambda r: r.mean_rank)


def _pairs(problem: str, budget: int, by_optimiser: dict[str, list[Member]], statistic: str) -> list[Pair]:
    from scipy.stats import mannwhitneyu

    out = []
    for first, second in itertools.combinations(by_optimiser, 2):
        test = mannwhitneyu(_finals(by_optimiser[first]), _finals(by_optimiser[second]), alternative="two-sided")
        out.append(Pair(problem, budget, first, second, float(test.statistic), float(test.pvalue), statistic))
    return out
