"""The biped paper's results from actor_critic runs on the biped: the learning curve (Fig. 2),
the roll trajectory from standing still on both feet (Fig. 3, and whether each controller walks
from there), the learned policy (Fig. 4), the return maps before and after learning (Fig. 5),
the acceptance per seed and the paper's acceptance as one table, the return-map eigenvalues over
evaluation seeds beside the noise-free local slope; and the tables of the runs that do not learn
from w = 0 (references, a terrain change, a frozen policy), which need no learning run beside
them, with the walking steps per window at several thresholds. Data first (`extract`),
renderers second."""

from __future__ import annotations

import csv
import io
from contextlib import nullcontext
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from gaitctl.core import cache
from gaitctl.core.space import ParameterSpace, Structured
from gaitctl.report.progress import working
from gaitctl.report.render import markdown_table
from gaitctl.runs.sources import SourceRun

from .actor_critic import ActorCritic, ActorCriticConfig, learned
from .analysis import (
    AIRTIME_SHARE,
    CLEARANCE_BY,
    CROSSINGS,
    EVALUATION_SEEDS,
    PASSIVE_RAMP,
    SLOPE_STEPS,
    START_SPEEDS,
    TRIALS,
    VELOCITY_BY,
    WALKING_LIFT_MM,
    Eigenvalue,
    Learning,
    Spread,
    Standing,
    eigenvalue,
    eigenvalue_spread,
    fine_axes,
    from_standing,
    noise_free_slope,
    passive_swing_s,
    start_up,
)
from .feedback import BipedFeedbackConfig, law
from .model import FLAT, G_EARTH, Body, Terrain
from .robot import BipedConfig, walker_for
from .tiles import Axis, TilePolicy, passive

PAPER = {"passive walking": 0.88, "hand-designed feedback": 0.78, "learned feedback": 0.74}
_SPACE = ParameterSpace({"policy": Structured(structured=True), "noise": Structured(structured=True)})
AIRTIME_SHARES, LIFTS_MM = (0.25, 0.5, 0.75), (0.5, 2.0)  # the walking step's thresholds the report varies
WINDOWS = ((0, 50), (50, 100), (-100, None))  # steps 1-50, 51-100 and the last 100
NORMAL_SHARE = 0.2  # the stance normal force must stay above this share of the weight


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
class Contact:
    """What the steps of a group of runs asked of the ground and the servos, over every step
    whose observations have it (None: not measured by the model)."""

    friction_demand: float | None  # the largest |F_t|/N
    slips: int | None  # ticks the stance foot slid
    min_normal_n: float | None
    max_ankle_torque_nm: float | None


@dataclass(frozen=True)
class BipedReport:
    """With no learning run (only references, a terrain change or a frozen policy) the
    learning fields are empty and only the tables of the other runs are shown."""

    learning: list[Learning]
    policy: TilePolicy | None  # the first run's learned policy
    eigenvalues: list[Spread]  # passive down the ramp, the hand-designed law, the first run's learned policy
    per_run: dict[str, Spread]  # each run's learned eigenvalue over the evaluation seeds
    standing: tuple[Standing, ...]  # each learning run's policy, w = 0, the hand-designed law (Fig. 3: the first and those two)
    before: np.ndarray | None  # return-map sequences of the passive walker on flat ground (Fig. 5, left)
    others: tuple[Windowed, ...] = ()  # the same robot's other runs: references, terrain, frozen
    gains: tuple[GainRow, ...] = ()  # the hand-designed law at other gains
    usage: dict[str, float] | None = None  # how much of the tilings the learning runs' steps used
    start_ups: tuple[tuple[str, list[float]], ...] = ()  # controller, share walking from each START_SPEEDS
    swing_s: float | None = None  # the passive gait's swing time the walking step is measured against
    contact: dict[str, Contact] = field(default_factory=dict)  # per controller group
    weight_n: float = Body().mass * G_EARTH


FEEDBACK_GAINS = (0.01, 0.02, 0.03, 0.05, 0.1)  # k of the hand-designed law; 0.1 is its own
SLOW_START = 0.3  # rad/s: below it the middle roll-velocity tile holds the whole rocking


@dataclass(frozen=True)
class GainRow:
    gain: float
    fixed_point: float | None  # noise-free
    slope: float | None  # noise-free, at the fixed point
    eigenvalue: Eigenvalue


def _gains(walker, size: dict[str, int]) -> tuple[GainRow, ...]:
    """The hand-designed law's offset against its speed: its noise-free fixed point and slope,
    and the eigenvalue fitted as for the table, at each of `FEEDBACK_GAINS`."""
    rows = []
    for gain in FEEDBACK_GAINS:
        policy = TilePolicy.of(law(BipedFeedbackConfig(gain=gain)), *fine_axes())
        point, local = noise_free_slope(walker, policy, FLAT)
        rows.append(GainRow(gain, point, local, eigenvalue("hand-designed feedback", policy, FLAT, walker, 0, "flat",
                                                           **size)))
    return tuple(rows)


FINE_TILES = 161  # the hand-designed law sampled finer: how much of its start-up is the tiling's


def _feedback() -> TilePolicy:
    return TilePolicy.of(law(BipedFeedbackConfig()), *fine_axes())


def _reference_start_ups(walker, trials: int) -> tuple[tuple[str, list[float]], ...]:
    """From each of `START_SPEEDS`, the share of walks that reach the desired gait before the
    next reset: w = 0 and the hand-designed law on its tiles and on `FINE_TILES` squared."""
    fine = tuple(Axis(a.low, a.high, FINE_TILES) for a in fine_axes())
    reference = [("w = 0", passive()), ("hand-designed feedback", _feedback()),
                 (f"hand-designed feedback on {FINE_TILES} x {FINE_TILES} tiles",
                  TilePolicy.of(law(BipedFeedbackConfig(roll_tiles=FINE_TILES, velocity_tiles=FINE_TILES)), *fine))]
    return tuple((name, start_up(policy, walker, 0, trials=trials)) for name, policy in reference)


@dataclass(frozen=True)
class References:
    """What the report compares the learned policies with: the same for every run of one robot
    config, so it is computed once and kept (`cache`)."""

    passive: Spread  # down the paper's ramp
    feedback: Spread  # the hand-designed law on flat ground
    before: np.ndarray  # return-map sequences of w = 0 on flat ground (Fig. 5, left)
    gains: tuple[GainRow, ...]
    start_ups: tuple[tuple[str, list[float]], ...]
    standing: tuple[Standing, ...]  # w = 0 and the hand-designed law from standing still
    swing_s: float


def _compute_references(config: BipedConfig, size: dict[str, int], start_trials: int, seeds: tuple[int, ...],
                        code: str) -> References:
    """`code` only keys the cache: the hash of the code these numbers come from."""
    walker = walker_for(config)
    swing = passive_swing_s(walker)
    return References(
        eigenvalue_spread("passive walking", passive(), Terrain(ramp=PASSIVE_RAMP), walker, f"{PASSIVE_RAMP} rad ramp",
                          seeds, **size),
        eigenvalue_spread("hand-designed feedback", _feedback(), FLAT, walker, "flat", seeds, **size),
        eigenvalue("passive walking", passive(), FLAT, walker, 0, "flat", **size).crossings,
        _gains(walker, size), _reference_start_ups(walker, start_trials),
        (from_standing("w = 0", passive(), walker, swing_s=swing),
         from_standing("hand-designed feedback", _feedback(), walker, swing_s=swing)), swing)


def references(config: BipedConfig, size: dict[str, int], start_trials: int,
               seeds: tuple[int, ...] = EVALUATION_SEEDS) -> References:
    code = cache.code_sha256(Path(__file__).resolve().parent)  # the walker, its law and this report
    compute, arguments = cache.cached(_compute_references), (config, size, start_trials, tuple(seeds), code)
    kept = cache.holds(compute, *arguments)  # then nothing to wait for, nothing to say
    with nullcontext() if kept else working(
            f"computing the reference controllers on the simulator (passive walking, the hand-designed law at "
            f"{len(FEEDBACK_GAINS)} gains, {size['trials']} walks of {size['crossings']} steps each at "
            f"{_seeds(seeds)}; kept for later reports in {cache.folder()})"):
        return compute(*arguments)


def _seeds(seeds: tuple[int, ...]) -> str:
    return f"{len(seeds)} evaluation seed{'' if len(seeds) == 1 else 's'}"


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


_WALKING_KEYS = ("outcome", "airtime_s", "advance_mm", "clearance_mm")
_CONTACT_KEYS = ("friction_demand", "slips", "min_normal_n", "max_ankle_torque_nm")


def learning_of(run: SourceRun) -> Learning:
    """The learning statistics of one biped run, from its log (a log written before a key was
    observed has None for it)."""
    seen = [r["repeats"][-1]["observations"] for r in run.completed]
    return Learning(run.path, run.recipe.get("seed", 0), np.array([o["cost"] for o in seen]),
                    np.array([o["roll_velocity"] for o in seen]), np.array([o["clearance_mm"] for o in seen]),
                    tuple(o["outcome"] for o in seen), np.array([o["start_roll_velocity"] for o in seen]),
                    tuple(tuple(o["tiles"]) for o in seen),
                    tuple({k: o.get(k) for k in _WALKING_KEYS + _CONTACT_KEYS} for o in seen),
                    _swing_s(_model_key(_config(run))))


def _config(run: SourceRun) -> BipedConfig:
    return BipedConfig(**{k: v for k, v in run.recipe["robot"].items() if k != "kind"})


def _model_key(config: BipedConfig) -> str:
    """The config without what the passive swing time does not depend on (it is noise-free, on
    the passive ramp), as the key of its cache."""
    return config.model_copy(update={"terrain_changes": []}).model_dump_json(
        exclude={"noise", "reset", "terrain", "target_roll_velocity", "start_roll_velocity", "profile"})


@lru_cache(maxsize=8)
def _swing_s(key: str) -> float:
    return passive_swing_s(walker_for(BipedConfig.model_validate_json(key)))


def _policy(run: SourceRun) -> TilePolicy:
    weights, _, _ = learned(run.path, _SPACE)
    options = {k: v for k, v in run.recipe["optimiser"].items() if k not in ("kind", "start_from")}
    return ActorCritic(ActorCriticConfig(**options), space=_SPACE).policy(weights)


def _contact(group: list[Learning]) -> Contact:
    values = {k: [o[k] for g in group for o in g.steps if o.get(k) is not None] for k in _CONTACT_KEYS}
    return Contact(max(values["friction_demand"], default=None), sum(values["slips"]) if values["slips"] else None,
                   min(values["min_normal_n"], default=None), max(values["max_ankle_torque_nm"], default=None))


def extract(runs: list[SourceRun], trials: int = TRIALS, crossings: int = CROSSINGS, start_trials: int = 10,
            seeds: tuple[int, ...] = EVALUATION_SEEDS) -> BipedReport | None:
    """The report of the biped runs among `runs` (None if there are none): the learning runs'
    acceptance, eigenvalues and figures, with `trials` random starts of `crossings` steps each
    per controller and evaluation seed (`seeds`) for the eigenvalues, `start_trials` walks from
    each start speed; the other runs' tables with or without learning runs."""
    kinds = {r.path: _kind(r) for r in runs}
    others = [_windowed(r, kinds[r.path]) for r in runs if kinds[r.path] not in (None, "learning")]
    runs = sorted((r for r in runs if kinds[r.path] == "learning"), key=lambda r: r.recipe.get("seed", 0))
    if not runs:
        return BipedReport([], None, [], {}, (), None, tuple(others)) if others else None
    config, policy = _config(runs[0]), _policy(runs[0])
    walker = walker_for(config)
    size = {"trials": trials, "crossings": crossings}
    refs = references(config, size, start_trials, seeds)
    with working(f"computing the learned policies' eigenvalues at {_seeds(seeds)} and start-ups "
                 f"({len(runs)} run{'' if len(runs) == 1 else 's'})"):
        per_run = {r.path: eigenvalue_spread("learned feedback", _policy(r), FLAT, walker_for(_config(r)), "flat", seeds,
                                             **size) for r in runs}
        start_ups = refs.start_ups + tuple((f"learned, seed {r.recipe.get('seed', 0)}",
                                            start_up(_policy(r), walker_for(_config(r)), 0, trials=start_trials))
                                           for r in runs)
    table = [refs.passive, refs.feedback, per_run[runs[0].path]]  # the paper's comparison
    standing = tuple(from_standing(f"learned, seed {r.recipe.get('seed', 0)}", _policy(r), walker_for(_config(r)),
                                   swing_s=refs.swing_s) for r in runs) + refs.standing
    learning = [learning_of(r) for r in runs]
    groups = {"learned": learning, **{k: [o.learning for o in others if o.kind == k]
                                      for k in ("hand-designed feedback", "w = 0")}}
    return BipedReport(learning, policy, table, per_run, standing, refs.before, tuple(others), refs.gains,
                       _usage(runs, learning), start_ups, refs.swing_s,
                       {name: _contact(group) for name, group in groups.items() if group},
                       getattr(getattr(walker, "body", None), "mass", Body().mass) * G_EARTH)


def _fmt(e: Eigenvalue) -> str:
    if np.isnan(e.value):  # no walk from the random starts crossed often enough to fit a map
        return f"- (no fit: {e.trials} walks crossed)"
    return f"{e.value:.2f} [{e.low:.2f}, {e.high:.2f}]"


def _spread(e: Spread) -> str:
    values = [v for v in e.values if not np.isnan(v)]
    if not values:
        return "- (no fit at any evaluation seed)"
    fitted = "" if len(values) == len(e.values) else f", fitted at {len(values)} of {len(e.values)} seeds"
    return f"{np.median(values):.2f} ({min(values):.2f} - {max(values):.2f}{fitted})"


def markdown(report: BipedReport) -> str:
    learned = _learning_tables(report) if report.learning else []
    others = _references(report) + _walking_windows(report) + _terrain(report) + _frozen(report)
    return "\n".join(learned + (others if learned else others[1:])) + "\n"  # no blank line first


def _walking_definition(report: BipedReport) -> str:
    swing = f"{report.swing_s:.3f} s" if report.swing_s is not None else "the passive gait's swing time"
    return (f"A walking step crossed, its swings were off the ground for at least {AIRTIME_SHARE:g} of the passive "
            f"gait's swing time ({swing}: w = 0, noise-free, down {PASSIVE_RAMP} rad), its last swing landed a step "
            f"forward and its swings cleared {WALKING_LIFT_MM:g} mm (each the lower of the step's last two swings).")


def _learning_tables(report: BipedReport) -> list[str]:
    seeds = len(report.eigenvalues[0].fits)
    lines = ["## Acceptance per seed (from w = 0 on flat ground)", "",
             "A trial is one step; its score is -g, minus the cost g = 1/2 |x - x_d|^2 of the crossing it reached, "
             "so the tables' costs are the scores with the sign turned. " + _walking_definition(report), "",
             f"| run | seed | steps | walking share, steps {CLEARANCE_BY // 2 + 1}-{CLEARANCE_BY} | "
             f"median crossing velocity, steps {VELOCITY_BY - 99}-{VELOCITY_BY} (rad/s) | walks | on target | "
             f"learned eigenvalue, median of {seeds} evaluation seeds (range) | noise-free local slope "
             f"(+-{SLOPE_STEPS[0]:g} / +-{SLOPE_STEPS[1]:g} rad/s) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for run in report.learning:
        share = run.walking_share(CLEARANCE_BY // 2, CLEARANCE_BY) if run.clears_by() is not None else None
        speed = run.velocity_at(VELOCITY_BY) if run.on_target_by() is not None else None
        spread = report.per_run[run.run]
        lines.append(f"| {run.run} | {run.seed} | {len(run.costs)} | {_number(share, 2)} | {_number(speed, 3)} | "
                     f"{_verdict(run.clears_by())} | {_verdict(run.on_target_by())} | {_spread(spread)} | "
                     f"{_number(spread.slope, missing='-')} / {_number(spread.wide_slope, missing='-')} |")
    return lines + _acceptance(report) + _eigenvalue_table(report) + _standing_table(report) + _gain_table(report) + \
        _start_up_table(report) + _usage_lines(report)


def _acceptance(report: BipedReport) -> list[str]:
    """The paper's claims as this report tests them, each met or not."""
    n, window = len(report.learning), (CLEARANCE_BY // 2, CLEARANCE_BY)
    walked = [r.clears_by() for r in report.learning]
    on_target = [r.on_target_by() for r in report.learning]
    passive_runs = [o.learning for o in report.others if o.kind == "w = 0"]
    passive_shares = [g.walking_share(*window) for g in passive_runs if len(g.costs) >= CLEARANCE_BY]
    rows = [["walking steps on >= 90 % of steps 51-100, in >= 8 of 10 seeds (from w = 0)",
             _count(walked, CLEARANCE_BY), _met(sum(v for v in walked if v) >= 0.8 * n if None not in walked else None)],
            ["w = 0 under the same resets walks on < 10 % of steps 51-100 (every run)",
             f"{sum(x < 0.1 for x in passive_shares)} of {len(passive_shares)} ({_span(passive_shares, 2)})",
             _met(all(x < 0.1 for x in passive_shares) if passive_shares else None)],
            ["median crossing velocity within 10 % of 1.0 rad/s by step 1,000, in >= 8 of 10 seeds",
             _count(on_target, VELOCITY_BY),
             _met(sum(v for v in on_target if v) >= 0.8 * n if None not in on_target else None)]]
    rows += _contact_rows(report)
    return _section("The paper's acceptance", ["claim", "measured", "met"], rows)


def _met(verdict: bool | None) -> str:
    return "not judged" if verdict is None else "yes" if verdict else "no"


def _contact_rows(report: BipedReport) -> list[list[str]]:
    """Contact respected: one row per claim, each controller's measure where its steps have it."""
    missing = "not measured by this model"
    contact = report.contact.items()
    slips = [(n, c) for n, c in contact if c.slips is not None or c.friction_demand is not None]
    normal = [(n, c) for n, c in contact if c.min_normal_n is not None]
    torque = [(n, c) for n, c in contact if c.max_ankle_torque_nm is not None]
    return [["no slip: friction demand below mu on every tick, or the slips counted",
             "; ".join(f"{n}: max |F_t|/N {_number(c.friction_demand, 2, missing='-')}, "
                       f"{_number(c.slips, 0, missing='-')} slipping ticks" for n, c in slips) or missing,
             _met(all(c.slips == 0 for _, c in slips)) if slips and all(c.slips is not None for _, c in slips)
             else "not judged"],
            [f"stance normal force above {100 * NORMAL_SHARE:.0f} % of the weight ({report.weight_n:.1f} N)",
             "; ".join(f"{n}: lowest {c.min_normal_n:.1f} N" for n, c in normal) or missing,
             _met(all(c.min_normal_n > NORMAL_SHARE * report.weight_n for _, c in normal)) if normal else "not judged"],
            ["ankle torques within the servo limit",
             "; ".join(f"{n}: largest {c.max_ankle_torque_nm:.2f} N m" for n, c in torque) or missing,
             "not judged (the limit is the model's)" if torque else "not judged"]]


def _eigenvalue_table(report: BipedReport) -> list[str]:
    seeds = len(report.eigenvalues[0].fits)
    lines = ["", "## Return-map eigenvalues (1-D map of the crossing roll velocity)", "",
             f"The least-squares fit over {report.eigenvalues[0].fits[0].crossings.shape[0]} random starts (95 % "
             f"bootstrap interval at the first evaluation seed; median and range over {seeds} evaluation seeds, "
             "each its own starts, disturbances and estimates) and the noise-free return map's local slope at its "
             "fixed point (central differences). The fit regresses x(n+1) on estimated crossings x^(n): the "
             "estimate's noise biases it towards 0, and the more the faster the map converges, which the "
             "noise-free slope is not. Compare the ordering, not the values: the paper's map is 9-D.", "",
             "| controller | terrain | trials | fitted, first seed [95 %] | fitted, median (range) | "
             f"noise-free fixed point | noise-free local slope (+-{SLOPE_STEPS[0]:g} rad/s) | the same over "
             f"+-{SLOPE_STEPS[1]:g} rad/s | paper (9-D, largest) |", "|---|---|---|---|---|---|---|---|---|"]
    for e in report.eigenvalues:
        lines.append(f"| {e.controller} | {e.terrain} | {e.fits[0].trials} | {_fmt(e.fits[0])} | {_spread(e)} | "
                     f"{_number(e.fixed_point, unit=' rad/s', missing='-')} | {_number(e.slope, missing='-')} | "
                     f"{_number(e.wide_slope, missing='-')} | {PAPER[e.controller]:.2f} |")
    passive_walk, feedback, learned_ = report.eigenvalues
    by_fit = learned_.median < feedback.median < passive_walk.median
    slopes = [e.slope for e in report.eigenvalues]
    by_slope = None if None in slopes else slopes[2] < slopes[1] < slopes[0]
    runs = list(report.per_run.values())
    below = sum(e.median < min(passive_walk.median, feedback.median) for e in runs)
    return lines + ["", f"The paper's ordering, learned < hand-designed < passive: by the fits' medians "
                        f"{_verdict(by_fit)}, by the noise-free local slopes {_verdict(by_slope)}; the learned median "
                        f"below both in {below} of {len(runs)} seeds. A learned policy's noise-free map is not smooth "
                        "(its 5 x 7 tiles are piecewise constant), so its local slope depends on the width it is "
                        "taken over and can be negative or above 1 beside a fit below 1."]


def _standing_table(report: BipedReport) -> list[str]:
    n = max((len(s.walks) for s in report.standing), default=0)
    return _section(f"Walking from standing still on both feet (Fig. 3; {n} steps with the robot's noise, a halt "
                    "standing still again)",
                    ["controller", "walks", "first walking step", f"walking steps of the first {n}", "fell"],
                    [[s.controller, _verdict(s.first_walking is not None),
                      str(s.first_walking) if s.first_walking else "-", str(sum(s.walks)),
                      f"at {s.fell_at:.1f} s" if s.fell_at is not None else "no"] for s in report.standing])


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


def _groups(report: BipedReport) -> dict[str, list[Learning]]:
    groups = {"learned (actor_critic from w = 0)": report.learning}
    for kind in ("hand-designed feedback", "w = 0"):
        groups[kind] = [o.learning for o in report.others if o.kind == kind]
    return {name: group for name, group in groups.items() if group}


def _references(report: BipedReport) -> list[str]:
    """The acceptance statistics of the learner beside those of the runs that do not learn,
    under the same robot and resets."""
    groups = _groups(report)
    if not set(groups) & {"hand-designed feedback", "w = 0"}:
        return []
    rows = []
    for name, group in groups.items():
        shares = [g.walking_share(CLEARANCE_BY // 2, CLEARANCE_BY) for g in group if g.clears_by() is not None]
        speeds = [g.velocity_at(VELOCITY_BY) for g in group if g.on_target_by() is not None]
        window = slice(CLEARANCE_BY // 2, CLEARANCE_BY)
        idle = [g.starts[window][[w is False for w in g.walks()[window]]] for g in group]
        rows.append([name, str(len(group)), f"{_count([g.clears_by() for g in group], CLEARANCE_BY)} "
                                            f"({_span(shares, 2)})",
                     f"{sum(len(x) for x in idle)} ({sum(int(np.sum(x < SLOW_START)) for x in idle)})",
                     f"{_count([g.on_target_by() for g in group], VELOCITY_BY)} ({_span(speeds, 3)})"])
    return _section("The acceptance statistics under the same robot and resets",
                    ["controller", "runs", f"walking share >= 0.9, steps {CLEARANCE_BY // 2 + 1}-{CLEARANCE_BY} (range)",
                     f"steps {CLEARANCE_BY // 2 + 1}-{CLEARANCE_BY} that did not walk (of them started below "
                     f"{SLOW_START} rad/s)",
                     f"median crossing velocity within 10 %, steps {VELOCITY_BY - 99}-{VELOCITY_BY} (range, rad/s)"],
                    rows)


def _window_name(first: int, last: int | None) -> str:
    return f"the last {-first}" if first < 0 else f"{first + 1}-{last}"


def _walking_windows(report: BipedReport) -> list[str]:
    """The share of walking steps per window at several thresholds, for each controller under
    the same resets and seeds: what separates walking from rocking."""
    rows = []
    for name, group in _groups(report).items():
        for lift in LIFTS_MM:
            for share in AIRTIME_SHARES:
                cells = []
                for first, last in WINDOWS:
                    values = [v for v in (_window_share(g, first, last, share, lift) for g in group)
                              if not np.isnan(v)]
                    cells.append(f"{np.median(values):.2f} ({_span(values, 2)})" if values else "-")
                default = " (the walking step)" if (share, lift) == (AIRTIME_SHARE, WALKING_LIFT_MM) else ""
                rows.append([name, str(len(group)), f"{share:g}", f"{lift:g}{default}"] + cells)
    return _section("Walking steps per window, at other thresholds (median over runs, range)",
                    ["controller", "runs", "airtime share of the passive swing", "lift (mm)"] +
                    [f"steps {_window_name(*w)}" for w in WINDOWS], rows)


def _window_share(run: Learning, first: int, last: int | None, share: float, lift: float) -> float:
    n = len(run.costs)
    start, end = (max(0, n + first), n) if first < 0 else (first, min(n, last))
    return run.walking_share(start, end, share, lift) if end - start > 0 and (first < 0 or n >= last) else float("nan")


def _section(title: str, columns: list[str], rows: list[list[str]]) -> list[str]:
    """A markdown table under its heading, or nothing when there are no rows."""
    if not rows:
        return []
    return ["", f"## {title}", "", *markdown_table(columns, rows)]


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
        idle = o.learning.starts[[w is False for w in o.learning.walks()]]
        rows.append([o.run, str(o.source), str(n), f"{cost:.3f}", f"{speed:.3f}", _number(None if np.isnan(share)
                                                                                      else share, missing="-"),
                     f"{len(idle)} ({int(np.sum(idle < SLOW_START))})"])
    return _section("A learned policy frozen", ["run", "learned in", "steps", "mean cost",
                                                "median crossing velocity (rad/s)", "walking share",
                                                f"steps that did not walk (of them started below {SLOW_START} rad/s)"],
                    rows)


def csv_files(report: BipedReport) -> dict[str, str]:
    if not report.eigenvalues:
        return {}
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["controller", "terrain", "trials", "eigenvalue", "low", "high", "median", "min", "max",
                     "noise_free_slope", "paper"])
    for e in report.eigenvalues:
        first = e.fits[0]
        writer.writerow([e.controller, e.terrain, first.trials, first.value, first.low, first.high, e.median,
                         float(np.nanmin(e.values)), float(np.nanmax(e.values)), e.slope, PAPER[e.controller]])
    return {"biped_eigenvalues.csv": buffer.getvalue()}


def _spread_json(e: Spread) -> dict[str, Any]:
    return {"value": e.fits[0].value, "interval": [e.fits[0].low, e.fits[0].high], "trials": e.fits[0].trials,
            "seeds": [f.value for f in e.fits], "median": e.median, "fixed_point": e.fixed_point,
            "noise_free_slope": e.slope, "noise_free_slope_wide": e.wide_slope}


def as_json(report: BipedReport) -> dict[str, Any]:
    return {"eigenvalues": [{"controller": e.controller, "terrain": e.terrain, **_spread_json(e),
                             "paper": PAPER[e.controller]} for e in report.eigenvalues],
            "walking_step": {"airtime_share": AIRTIME_SHARE, "lift_mm": WALKING_LIFT_MM,
                             "passive_swing_s": report.swing_s},
            "runs": [{"run": r.run, "seed": r.seed, "steps": len(r.costs),
                      "walking_share_51_100": r.walking_share(CLEARANCE_BY // 2, CLEARANCE_BY)
                      if r.clears_by() is not None else None, "clears_by_100": r.clears_by(),
                      "median_crossing_velocity_901_1000": r.velocity_at(VELOCITY_BY)
                      if r.on_target_by() is not None else None, "on_target_by_1000": r.on_target_by(),
                      "eigenvalue": _spread_json(report.per_run[r.run])}
                     for r in report.learning],
            "contact": {name: {"friction_demand": c.friction_demand, "slips": c.slips, "min_normal_n": c.min_normal_n,
                               "max_ankle_torque_nm": c.max_ankle_torque_nm} for name, c in report.contact.items()},
            "standing": [{"controller": s.controller, "first_walking_step": s.first_walking,
                          "walking_steps": sum(s.walks), "steps": len(s.walks), "fell_at_s": s.fell_at}
                         for s in report.standing],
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
