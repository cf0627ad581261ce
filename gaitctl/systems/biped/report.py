"""The biped paper's results from actor_critic runs on the biped: the learning curve (Fig. 2),
the roll trajectory from standing still (Fig. 3), the learned policy (Fig. 4), the return maps
before and after learning (Fig. 5), the acceptance per seed and the return-map eigenvalue table
with bootstrap intervals; and the tables of the runs that do not learn from w = 0 (references,
a terrain change, a frozen policy), which need no learning run beside them. Data first
(`extract`), renderers second."""

from __future__ import annotations

import csv
import io
from contextlib import nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gaitctl.core import cache
from gaitctl.core.space import ParameterSpace, Structured
from gaitctl.report.progress import working
from gaitctl.runs.sources import SourceRun

from .actor_critic import ActorCritic, ActorCriticConfig, learned
from .analysis import (
    CLEARANCE_BY,
    CROSSINGS,
    PASSIVE_RAMP,
    START_SPEEDS,
    TRIALS,
    VELOCITY_BY,
    Eigenvalue,
    Learning,
    eigenvalue,
    fine_axes,
    start_up,
)
from .feedback import BipedFeedbackConfig, law
from .model import FLAT, Body, Terrain
from .returnmap import fixed_point, slope
from .robot import Biped, BipedConfig
from .tiles import Axis, TilePolicy, passive
from .walker import WALKING_LIFT, Noise, State, Walker

PAPER = {"passive walking": 0.88, "hand-designed feedback": 0.78, "learned feedback": 0.74}
_SPACE = ParameterSpace({"policy": Structured(structured=True), "noise": Structured(structured=True)})


@dataclass(frozen=True)
class Windowed:
    """A run that is not learning from w = 0 on flat ground, summarised over step windows."""

    run: str
    kind: str  # "hand-designed feedback", "w = 0", "terrain change", "frozen"
    learning: Learning
    change: int | None = None  # the first step on the changed terrain
    source: str | None = None  # the run a frozen policy was learned in

    def window(self, first: int, last: int) -> tuple[float, float, float]:
        """Mean cost, median crossing velocity and walking share of steps first+1 .. last."""
        part = slice(first, last)
        return (float(np.mean(self.learning.costs[part])), float(np.median(self.learning.velocities[part])),
                self.learning.walking_share(first, last))


@dataclass(frozen=True)
class BipedReport:
    """With no learning run (only references, a terrain change or a frozen policy) the
    learning fields are empty and only the tables of the other runs are shown."""

    learning: list[Learning]
    policy: TilePolicy | None  # the first run's learned policy
    eigenvalues: list[Eigenvalue]
    per_run: dict[str, Eigenvalue]  # each run's learned eigenvalue, with its interval
    trajectory: list[tuple[float, float]]
    before: np.ndarray | None  # return-map sequences of the passive walker on flat ground (Fig. 5, left)
    others: tuple[Windowed, ...] = ()  # the same robot's other runs: references, terrain, frozen
    gains: tuple[GainRow, ...] = ()  # the hand-designed law at other gains
    usage: dict[str, float] | None = None  # how much of the tilings the learning runs' steps used
    start_ups: tuple[tuple[str, list[float]], ...] = ()  # controller, share walking from each START_SPEEDS
    fell_at: float | None = None  # s: when Fig. 3's walk from standing still fell, if it did


FEEDBACK_GAINS = (0.01, 0.02, 0.03, 0.05, 0.1)  # k of the hand-designed law; 0.1 is its own
SLOW_START = 0.3  # rad/s: below it the middle roll-velocity tile holds the whole rocking


@dataclass(frozen=True)
class GainRow:
    gain: float
    fixed_point: float | None  # noise-free
    slope: float | None  # noise-free, at the fixed point
    eigenvalue: Eigenvalue


def _gains(noise: Noise, size: dict[str, int]) -> tuple[GainRow, ...]:
    """The hand-designed law's offset against its speed: its noise-free fixed point and slope,
    and the eigenvalue fitted as for the table, at each of `FEEDBACK_GAINS`."""
    quiet, rows = Walker(Body(), noise=Noise(0.0, 0.0, 0.0)), []
    for gain in FEEDBACK_GAINS:
        policy = TilePolicy.of(law(BipedFeedbackConfig(gain=gain)), *fine_axes())
        point = fixed_point(quiet, policy, FLAT)
        rows.append(GainRow(gain, point, slope(quiet, policy, FLAT, point) if point else None,
                            eigenvalue("hand-designed feedback", policy, FLAT, noise, 0, "flat", **size)))
    return tuple(rows)


FINE_TILES = 161  # the hand-designed law sampled finer: how much of its start-up is the tiling's


def _reference_start_ups(noise: Noise, trials: int) -> tuple[tuple[str, list[float]], ...]:
    """From each of `START_SPEEDS`, the share of walks that reach the desired gait before the
    next reset: w = 0 and the hand-designed law on its tiles and on `FINE_TILES` squared."""
    fine = tuple(Axis(a.low, a.high, FINE_TILES) for a in fine_axes())
    reference = [("w = 0", passive()),
                 ("hand-designed feedback", TilePolicy.of(law(BipedFeedbackConfig()), *fine_axes())),
                 (f"hand-designed feedback on {FINE_TILES} x {FINE_TILES} tiles",
                  TilePolicy.of(law(BipedFeedbackConfig(roll_tiles=FINE_TILES, velocity_tiles=FINE_TILES)), *fine))]
    return tuple((name, start_up(policy, noise, 0, trials=trials)) for name, policy in reference)


@dataclass(frozen=True)
class References:
    """What the report compares the learned policies with: the same for every run of one robot
    noise, so it is computed once and kept (`cache`)."""

    passive: Eigenvalue  # down the paper's ramp
    feedback: Eigenvalue  # the hand-designed law on flat ground
    before: np.ndarray  # return-map sequences of w = 0 on flat ground (Fig. 5, left)
    gains: tuple[GainRow, ...]
    start_ups: tuple[tuple[str, list[float]], ...]


def _compute_references(noise: Noise, size: dict[str, int], start_trials: int, code: str) -> References:
    """`code` only keys the cache: the hash of the code these numbers come from."""
    feedback = TilePolicy.of(law(BipedFeedbackConfig()), *fine_axes())
    return References(
        eigenvalue("passive walking", passive(), Terrain(ramp=PASSIVE_RAMP), noise, 0, f"{PASSIVE_RAMP} rad ramp", **size),
        eigenvalue("hand-designed feedback", feedback, FLAT, noise, 0, "flat", **size),
        eigenvalue("passive walking", passive(), FLAT, noise, 0, "flat", **size).crossings,
        _gains(noise, size), _reference_start_ups(noise, start_trials))


def references(noise: Noise, size: dict[str, int], start_trials: int) -> References:
    code = cache.code_sha256(Path(__file__).resolve().parent)  # the walker, its law and this report
    compute, arguments = cache.cached(_compute_references), (noise, size, start_trials, code)
    kept = cache.holds(compute, *arguments)  # then nothing to wait for, nothing to say
    with nullcontext() if kept else working(
            f"computing the reference controllers on the simulator (passive walking, the hand-designed law at "
            f"{len(FEEDBACK_GAINS)} gains, {size['trials']} walks of {size['crossings']} steps each; kept for later "
            f"reports in {cache.folder()})"):
        return compute(*arguments)


def _usage(runs: list[SourceRun], learning: list[Learning]) -> dict[str, float]:
    """The share of steps that started slower than `SLOW_START`, and how many policy and value
    tiles were used in at least 1 % of the steps (the policy's) or were ever a step's start (the
    value's), over all the learning runs (tilings of the first run)."""
    options = {k: v for k, v in runs[0].recipe["optimiser"].items() if k not in ("kind", "start_from")}
    learner = ActorCritic(ActorCriticConfig(**options), space=_SPACE)
    starts = np.concatenate([run.starts for run in learning])
    counts = np.zeros(learner.weights.size)
    for run in learning:
        for used in run.tiles:
            counts[list(used)] += 1
    value_tiles = {learner.value_axis.index(v) for v in starts} - {-1}
    return {"steps": float(len(starts)), "slow_starts": float(np.mean(starts < SLOW_START)),
            "policy_tiles": float(np.sum(counts >= 0.01 * len(starts))), "policy_size": float(counts.size),
            "value_tiles": float(len(value_tiles)), "value_size": float(learner.value_axis.tiles)}


def _kind(run: SourceRun) -> str | None:
    """What a biped run is to this report: "learning" from w = 0 on flat ground (the
    acceptance), or one of `Windowed.kind`; None for anything else."""
    robot, optimiser = run.recipe["robot"], run.recipe["optimiser"]
    if robot["kind"] != "biped" or not run.completed:
        return None
    if optimiser["kind"] == "biped_feedback":
        return "hand-designed feedback"
    if optimiser["kind"] != "actor_critic":
        return None
    if optimiser.get("start_from"):
        return None if optimiser.get("learn", True) else "frozen"
    if not optimiser.get("learn", True):
        return "w = 0"
    return "terrain change" if robot.get("terrain_changes") else "learning"


def _windowed(run: SourceRun, kind: str) -> Windowed:
    changes = run.recipe["robot"].get("terrain_changes") or []
    source = run.recipe["optimiser"].get("start_from")
    return Windowed(run.path, kind, learning_of(run), changes[0]["from_step"] if changes else None,
                    source["run"] if source else None)


def learning_of(run: SourceRun) -> Learning:
    """The learning statistics of one biped run, from its log."""
    seen = [r["repeats"][-1]["observations"] for r in run.completed]
    return Learning(run.path, run.recipe.get("seed", 0), np.array([o["cost"] for o in seen]),
                    np.array([o["roll_velocity"] for o in seen]), np.array([o["clearance_mm"] for o in seen]),
                    tuple(o["outcome"] for o in seen), np.array([o["start_roll_velocity"] for o in seen]),
                    tuple(tuple(o["tiles"]) for o in seen))


def _noise(run: SourceRun) -> Noise:
    options = {k: v for k, v in run.recipe["robot"].items() if k != "kind"}
    return Biped(BipedConfig(**options), space=_SPACE).walker.noise


def _policy(run: SourceRun) -> TilePolicy:
    weights, _, _ = learned(run.path, _SPACE)
    options = {k: v for k, v in run.recipe["optimiser"].items() if k not in ("kind", "start_from")}
    return ActorCritic(ActorCriticConfig(**options), space=_SPACE).policy(weights)


def extract(runs: list[SourceRun], trials: int = TRIALS, crossings: int = CROSSINGS,
            standstill_s: float = 15.0, start_trials: int = 10) -> BipedReport | None:
    """The report of the biped runs among `runs` (None if there are none): the learning runs'
    acceptance, eigenvalues and figures, with `trials` random starts of `crossings` steps each
    per controller for the eigenvalues, `standstill_s` of walking from standing still for
    Fig. 3, `start_trials` walks from each start speed; the other runs' tables with or without
    learning runs."""
    kinds = {r.path: _kind(r) for r in runs}
    others = [_windowed(r, kinds[r.path]) for r in runs if kinds[r.path] not in (None, "learning")]
    runs = sorted((r for r in runs if kinds[r.path] == "learning"), key=lambda r: r.recipe.get("seed", 0))
    if not runs:
        return BipedReport([], None, [], {}, [], None, tuple(others)) if others else None
    noise, policy = _noise(runs[0]), _policy(runs[0])
    size = {"trials": trials, "crossings": crossings}
    refs = references(noise, size, start_trials)
    with working(f"computing the learned policies' eigenvalues and start-ups ({len(runs)} "
                 f"run{'' if len(runs) == 1 else 's'})"):
        per_run = {r.path: eigenvalue("learned feedback", _policy(r), FLAT, noise, 0, "flat", **size) for r in runs}
        start_ups = refs.start_ups + tuple((f"learned, seed {r.recipe.get('seed', 0)}",
                                            start_up(_policy(r), noise, 0, trials=start_trials)) for r in runs)
    table = [refs.passive, refs.feedback, per_run[runs[0].path]]  # the paper's comparison
    trajectory, fell_at = from_standstill(policy, noise, standstill_s)
    learning = [learning_of(r) for r in runs]
    return BipedReport(learning, policy, table, per_run, trajectory, refs.before, tuple(others), refs.gains,
                       _usage(runs, learning), start_ups, fell_at)


def from_standstill(policy: TilePolicy, noise: Noise, seconds: float) -> tuple[list[tuple[float, float]], float | None]:
    """Fig. 3: (time, theta_roll) of `seconds` of walking from standing still, and when it fell
    (the trajectory ends there: a robot that fell is on the ground, not rocking on), or None."""
    walker, state = Walker(Body(), noise=noise), State.crossing(0.05)
    rng, trajectory, clock = np.random.default_rng(0), [], 0.0
    while clock < seconds:
        step, state = walker.step(state, policy, FLAT, rng, record=True)
        trajectory += [(clock + t, roll) for t, roll in step.trajectory]
        clock += step.duration
        if step.outcome == "fell":
            return trajectory, clock
    return trajectory, None


def _fmt(e: Eigenvalue) -> str:
    return f"{e.value:.2f} [{e.low:.2f}, {e.high:.2f}]"


def markdown(report: BipedReport) -> str:
    learned = _learning_tables(report) if report.learning else []
    others = _references(report) + _terrain(report) + _frozen(report)
    return "\n".join(learned + (others if learned else others[1:])) + "\n"  # no blank line first


def _learning_tables(report: BipedReport) -> list[str]:
    lines = ["## Acceptance per seed (from w = 0 on flat ground)", "",
             "A trial is one step; its score is -g, minus the cost g = 1/2 |x - x_d|^2 of the crossing it reached, "
             "so the tables' costs are the scores with the sign turned.", "",
             f"| run | seed | steps | walking share, steps {CLEARANCE_BY // 2 + 1}-{CLEARANCE_BY} | "
             f"median crossing velocity, steps {VELOCITY_BY - 99}-{VELOCITY_BY} (rad/s) | clears | on target | "
             "learned eigenvalue [95 % interval] |", "|---|---|---|---|---|---|---|---|"]
    for run in report.learning:
        share = run.walking_share(CLEARANCE_BY // 2, CLEARANCE_BY) if run.clears_by() is not None else None
        speed = run.velocity_at(VELOCITY_BY) if run.on_target_by() is not None else None
        lines.append(f"| {run.run} | {run.seed} | {len(run.costs)} | {_number(share, 2)} | {_number(speed, 3)} | "
                     f"{_verdict(run.clears_by())} | {_verdict(run.on_target_by())} | {_fmt(report.per_run[run.run])} "
                     f"({report.per_run[run.run].trials} trials) |")
    passive_value, feedback_value = report.eigenvalues[0].value, report.eigenvalues[1].value
    below = sum(e.value < min(passive_value, feedback_value) for e in report.per_run.values())
    clearly = sum(e.high < min(report.eigenvalues[0].low, report.eigenvalues[1].low) for e in report.per_run.values())
    n = len(report.learning)
    lines += ["", f"Clearance within {CLEARANCE_BY} steps: {_count([r.clears_by() for r in report.learning], CLEARANCE_BY)}; "
              f"within 10 % of 1.0 rad/s by step {VELOCITY_BY}: "
              f"{_count([r.on_target_by() for r in report.learning], VELOCITY_BY)}; learned eigenvalue below passive "
              f"and hand-designed: {below} of {n} ({clearly} of {n} with the intervals apart).",
              "", "## Return-map eigenvalues (1-D map of the crossing roll velocity; 95 % bootstrap intervals)", "",
              "| controller | terrain | trials | largest eigenvalue | paper (9-D, largest) |", "|---|---|---|---|---|"]
    for e in report.eigenvalues:
        lines.append(f"| {e.controller} | {e.terrain} | {e.trials} | {_fmt(e)} | {PAPER[e.controller]:.2f} |")
    return lines + _gain_table(report) + _start_up_table(report) + _usage_lines(report)


def _number(value: float | None, digits: int = 2, unit: str = "", missing: str = "n/a") -> str:
    return missing if value is None else f"{value:.{digits}f}{unit}"


def _verdict(met: bool | None) -> str:
    return "n/a" if met is None else "yes" if met else "no"


def _count(verdicts: list[bool | None], step: int) -> str:
    """'k of n', saying how many runs were too short to be judged (they count neither way)."""
    judged = [v for v in verdicts if v is not None]
    short = len(verdicts) - len(judged)
    return f"{sum(judged)} of {len(judged)}" + (f" ({short} run{'s' if short > 1 else ''} shorter than {step:,} steps)"
                                                if short else "")


def _gain_table(report: BipedReport) -> list[str]:
    return _section("The hand-designed law at other gains (its offset against its speed)",
                    ["gain k (rad per rad/s)", "fixed point (noise-free)", "local slope (noise-free)",
                     "fitted eigenvalue [95 %]"],
                    [[f"{r.gain:g}", _number(r.fixed_point, unit=" rad/s", missing="-"), _number(r.slope, missing="-"),
                      _fmt(r.eigenvalue)]
                     for r in report.gains])


def _start_up_table(report: BipedReport) -> list[str]:
    return _section("Walking from a reset: the share of walks from each crossing velocity that reach the desired "
                    "gait (within 10 %) before the next reset (10 s of walking), with the robot's noise",
                    ["controller"] + [f"{speed:g} rad/s" for speed in START_SPEEDS],
                    [[name] + [f"{share:.1f}" for share in shares] for name, shares in report.start_ups])


def _usage_lines(report: BipedReport) -> list[str]:
    u = report.usage
    if not u:
        return []
    return ["", f"Tiles used over the {int(u['steps'])} steps of the learning runs: {int(u['policy_tiles'])} of the "
                f"{int(u['policy_size'])} policy tiles in at least 1 % of the steps, {int(u['value_tiles'])} of the "
                f"{int(u['value_size'])} value tiles as a step's start; {100 * u['slow_starts']:.0f} % of the steps "
                f"started below {SLOW_START} rad/s."]


def _span(values: list[float], digits: int) -> str:
    return f"{min(values):.{digits}f} - {max(values):.{digits}f}" if values else "-"


def _references(report: BipedReport) -> list[str]:
    """The acceptance statistics of the learner beside those of the runs that do not learn,
    under the same robot and resets."""
    groups = {"learned (actor_critic from w = 0)": report.learning}
    for kind in ("hand-designed feedback", "w = 0"):
        groups[kind] = [o.learning for o in report.others if o.kind == kind]
    if not any(groups[kind] for kind in ("hand-designed feedback", "w = 0")):
        return []
    rows = []
    for name, group in groups.items():
        if group:
            shares = [g.walking_share(CLEARANCE_BY // 2, CLEARANCE_BY) for g in group if g.clears_by() is not None]
            speeds = [g.velocity_at(VELOCITY_BY) for g in group if g.on_target_by() is not None]
            window = slice(CLEARANCE_BY // 2, CLEARANCE_BY)
            scuffs = [g.starts[window][g.clearance_mm[window] < 1000 * WALKING_LIFT] for g in group]
            rows.append([name, str(len(group)), f"{_count([g.clears_by() for g in group], CLEARANCE_BY)} "
                                                f"({_span(shares, 2)})",
                         f"{sum(len(x) for x in scuffs)} ({sum(int(np.sum(x < SLOW_START)) for x in scuffs)})",
                         f"{_count([g.on_target_by() for g in group], VELOCITY_BY)} ({_span(speeds, 3)})"])
    return _section("The acceptance statistics under the same robot and resets",
                    ["controller", "runs", f"walking share >= 0.9, steps {CLEARANCE_BY // 2 + 1}-{CLEARANCE_BY} (range)",
                     f"steps {CLEARANCE_BY // 2 + 1}-{CLEARANCE_BY} that did not clear (of them started below "
                     f"{SLOW_START} rad/s)",
                     f"median crossing velocity within 10 %, steps {VELOCITY_BY - 99}-{VELOCITY_BY} (range, rad/s)"],
                    rows)


def _section(title: str, columns: list[str], rows: list[list[str]]) -> list[str]:
    """A markdown table under its heading, or nothing when there are no rows."""
    if not rows:
        return []
    return ["", f"## {title}", "", "| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)] + \
        ["| " + " | ".join(row) + " |" for row in rows]


TERRAIN_WINDOW = 100


def _terrain(report: BipedReport) -> list[str]:
    """Each terrain-change run in windows of up to 100 steps (fewer where the change or the run
    comes sooner), from the last one before the change."""
    rows = []
    for o in (o for o in report.others if o.kind == "terrain change"):
        n, at = len(o.learning.costs), o.change
        windows = [(max(0, at - TERRAIN_WINDOW), at)] + [(k, min(n, k + TERRAIN_WINDOW))
                                                          for k in range(at, n, TERRAIN_WINDOW)]
        for first, last in windows:
            cost, speed, share = o.window(first, last)
            outcomes = o.learning.outcomes[first:last]
            rows.append([o.run, f"{first + 1}-{last}" + (" (before the change)" if first < at else ""),
                         f"{cost:.3f}", f"{speed:.2f}", f"{share:.2f}", str(outcomes.count("halted")),
                         str(outcomes.count("fell"))])
    return _section(f"Terrain change mid-run, in windows of up to {TERRAIN_WINDOW} steps",
                    ["run", "steps", "mean cost", "median crossing velocity (rad/s)", "walking share", "halts",
                     "falls"], rows)


def _frozen(report: BipedReport) -> list[str]:
    rows = []
    for o in (o for o in report.others if o.kind == "frozen"):
        n = len(o.learning.costs)
        cost, speed, share = o.window(0, n)
        scuffs = o.learning.starts[o.learning.clearance_mm < 1000 * WALKING_LIFT]
        rows.append([o.run, str(o.source), str(n), f"{cost:.3f}", f"{speed:.3f}", f"{share:.2f}",
                     f"{len(scuffs)} ({int(np.sum(scuffs < SLOW_START))})"])
    return _section("A learned policy frozen", ["run", "learned in", "steps", "mean cost",
                                                "median crossing velocity (rad/s)", "walking share",
                                                f"steps that did not clear (of them started below {SLOW_START} rad/s)"],
                    rows)


def csv_files(report: BipedReport) -> dict[str, str]:
    if not report.eigenvalues:
        return {}
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["controller", "terrain", "trials", "eigenvalue", "low", "high", "paper"])
    for e in report.eigenvalues:
        writer.writerow([e.controller, e.terrain, e.trials, e.value, e.low, e.high, PAPER[e.controller]])
    return {"biped_eigenvalues.csv": buffer.getvalue()}


def as_json(report: BipedReport) -> dict[str, Any]:
    return {"eigenvalues": [{"controller": e.controller, "terrain": e.terrain, "trials": e.trials, "value": e.value,
                             "interval": [e.low, e.high], "paper": PAPER[e.controller]} for e in report.eigenvalues],
            "runs": [{"run": r.run, "seed": r.seed, "steps": len(r.costs),
                      "walking_share_51_100": r.walking_share(CLEARANCE_BY // 2, CLEARANCE_BY)
                      if r.clears_by() is not None else None, "clears_by_100": r.clears_by(),
                      "median_crossing_velocity_901_1000": r.velocity_at(VELOCITY_BY)
                      if r.on_target_by() is not None else None, "on_target_by_1000": r.on_target_by(),
                      "eigenvalue": report.per_run[r.run].value,
                      "eigenvalue_interval": [report.per_run[r.run].low, report.per_run[r.run].high],
                      "eigenvalue_trials": report.per_run[r.run].trials}
                     for r in report.learning],
            "policy": report.policy.as_params() if report.policy else None,
            "feedback_gains": [{"gain": r.gain, "fixed_point": r.fixed_point, "slope": r.slope,
                                "eigenvalue": r.eigenvalue.value,
                                "interval": [r.eigenvalue.low, r.eigenvalue.high]} for r in report.gains],
            "tile_usage": {k: v if k == "slow_starts" else int(v) for k, v in report.usage.items()}
            if report.usage else None,
            "start_up": {"speeds": list(START_SPEEDS), "shares": {name: shares for name, shares in report.start_ups}},
            "others": [{"run": o.run, "kind": o.kind, "steps": len(o.learning.costs), "change": o.change,
                        "source": o.source, "clears_by_100": o.learning.clears_by(),
                        "on_target_by_1000": o.learning.on_target_by()} for o in report.others]}


def figures(report: BipedReport, out: Path) -> list[Path]:
    from .figures import draw

    return draw(report, out) if report.learning else []  # Fig. 2-5 are of learning runs
