"""The soft arm paper's figures from bootstrapping runs (robot `soft_arm`, optimiser `cpg_bootstrap`):

  Fig. 3  measured and predicted performance error per iteration, median and IQR over the runs
          (seeds) of each task, strategy and forward-model variant; for reach, the error of
          holding the static reach point as a line
  variants  each variant's measured error per iteration (median, IQR) on one axis per task
  Fig. 4  estimation error of model c on dataset c' (one run; a reuse run's whole ensemble),
          and across all runs the correlation of that error with |beta^c - beta^c'|^2
  Fig. 2  commands and tip trajectories against the targets, early (first synthesised), best
          and last iteration of one run, with the estimates of the models that synthesised
          each gait (its learnt record's `selected`) and phase numerals
  Fig. 5  (right) per reach point, the distal tip at the reach phase per iteration, the static
          reference and the target; the final trajectory in blue
  Fig. 6  the response F^1 predicts to a change of one command, by phases later, beside the
          measured lag correlation of |u| and |y| in the first recording
  Fig. 7  the reuse set-ups: target and the trajectories of the gaits synthesised
Everything is computed from the logs and their artifacts (recordings and trained models).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

from gaitctl.report.intervals import format_plus_minus

from .figures import draw
from .results import BASELINE, SoftArmReport, extract, summary

__all__ = ["as_json", "csv_files", "extract", "figures", "markdown"]  # the paper-report interface

PAPER_CORRELATION = (0.80, 0.04)
CORRELATION_BAND = 0.10  # the acceptance band around the paper's 0.80


def _quartiles(q: tuple[float, float, float]) -> str:
    return f"{q[0]:.0f} [{q[1]:.0f}-{q[2]:.0f}]"


def _row(variant: str, s: dict[str, Any]) -> str:
    corr = s["correlation"]
    test = s["against_ensemble"]
    below = s["below_static"]
    paired = test and test["wilcoxon"]
    return " | ".join([
        f"| {variant}", str(s["runs"]), _quartiles(s["second"]), str(s["last_iteration"]), _quartiles(s["last"]),
        _quartiles(s["best"]), f"{s['improved_from_2']} of {s['runs']}", f"{s['improved_from_1']} of {s['runs']}",
        f"{below['last']} / {below['best']} of {s['runs']} (static {s['reference_error']:.0f})" if below else "",
        f"{test['iteration']}: U = {test['mann_whitney']['U']:g}, p = {test['mann_whitney']['p']:.3g}" if test else "",
        f"{len(paired['seeds'])} seeds: {paired['median_difference']:+.0f} mm², p = {paired['p']:.3g}" if paired else "",
        format_plus_minus(*corr) if corr else ""]) + " |"


def _improvement(name: str, variant: str, s: dict[str, Any]) -> str:
    n, last = s["runs"], s["last_iteration"]
    return (f"- {name}, {variant}: improves from iteration 2 to {last} in {s['improved_from_2']} of {n} runs, "
            f"from iteration 1 (beta = 0) in {s['improved_from_1']} of {n}")


def _against_paper(name: str, variants: dict[str, dict[str, Any]]) -> tuple[list[str], list[str]]:
    """The acceptance sentences, each beside the paper's number and the criterion, and the
    sentences of what was measured where the paper has no number (other tasks, the variants)."""
    paper, measured = [], []
    for variant, s in variants.items():
        n, last = s["runs"], s["last_iteration"]
        if s["below_static"] is not None:  # reach: Section V-D, "reached the vicinity of the target point"
            below = s["below_static"]
            paper.append(f"- {name}, {variant}: below the static reach error ({s['reference_error']:.0f} mm²) at "
                         f"iteration {last} in {below['last']} of {n} runs, at its best in {below['best']} of {n} "
                         "(criterion: 4 of 6 by iteration 22).")
        elif name.endswith("(select-competent-three)"):  # reuse: Section V-E, "approached the target point"
            paper.append(f"- {name}, {variant}: better than beta = 0 at iteration {last} in "
                         f"{s['improved_from_1']} of {n} runs (criterion: 5 of 6).")
        elif name.startswith("double_loop ") and variant == BASELINE:  # Section V-C, the paper's method
            paper.append(f"{_improvement(name, variant, s)} (the paper: every run improved; criterion: 5 of 6 "
                         "from iteration 2).")
        else:  # a baseline, or a target not in the paper: no number to meet
            measured.append(f"{_improvement(name, variant, s)}.")
        if s["correlation"] is not None and name.startswith("double_loop") and variant == BASELINE:
            mean, half = s["correlation"]
            low, high = PAPER_CORRELATION[0] - CORRELATION_BAND, PAPER_CORRELATION[0] + CORRELATION_BAND
            interval = "one run, no interval" if half is None else f"95 % interval {mean - half:.2f}-{mean + half:.2f}"
            paper.append(f"- {name}: error-context r {mean:.2f} ({interval}), "
                         f"{'within' if low <= mean <= high else 'not within'} {PAPER_CORRELATION[0]:.2f} ± "
                         f"{CORRELATION_BAND:.2f} (the paper's {PAPER_CORRELATION[0]:.2f} ± {PAPER_CORRELATION[1]:.2f}).")
        test = s["against_ensemble"]
        if test is not None:
            u, paired = test["mann_whitney"], test["wilcoxon"]
            runs, baseline_runs = test["runs"]
            line = (f"- {name}, {variant}: at iteration {test['iteration']}, median {test['median']:.0f} mm² against "
                    f"the ensemble's {test['baseline_median']:.0f}; unpaired: {u['verdict']} (two-sided Mann-Whitney, "
                    f"the variant's U = {u['U']:g}, p = {u['p']:.3g}; {runs} and {baseline_runs} runs)")
            if paired:
                line += (f"; paired by seed: {paired['verdict']} (two-sided Wilcoxon signed-rank of the variant's "
                         f"error minus the ensemble's on {len(paired['seeds'])} seeds, median difference "
                         f"{paired['median_difference']:+.0f} mm², W+ = {paired['W_plus']:g} over the seeds where "
                         f"the variant's error is higher, p = {paired['p']:.3g})")
            else:
                line += "; no seed ran both, so no paired test"
            measured.append(line + ".")
    return paper, measured


def markdown(report: SoftArmReport) -> str:
    lines = ["## Soft arm: bootstrapping the CPG-phase forward-model ensemble", ""]
    paper, measured = [], []
    for name, variants in summary(report).items():
        lines += [f"### {name}", "",
                  "| variant | runs | error at iteration 2 (mm²) | last iteration | error there | best | "
                  "improved 2 -> last | improved 1 -> last | below the static reach (last / best) | "
                  f"against {BASELINE} at iteration: Mann-Whitney U of the variant | paired by seed: Wilcoxon, "
                  "median of variant − ensemble | error-context r |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        lines += [_row(variant, s) for variant, s in variants.items()] + [""]
        notes = [note for s in variants.values() for note in s["notes"]]
        lines += [f"Note: {note}." for note in notes] + ([""] if notes else [])
        found = _against_paper(name, variants)
        paper += found[0]
        measured += found[1]
    tracked = "; a rig's runs on the tips its tracker recorded" if any(r.tracked for r in report.runs) else ""
    lines += ["Medians with the interquartile range [25th-75th percentile] over the runs (seeds); errors "
              "are K⁻¹ Σ_k ‖y(Φ_k) − y*(Φ_k)‖², measured on the tips' true positions (the plant's process noise "
              "included, the tracker's noise not) at the base gait's measured cycles' crossings of Φ_k"
              f"{tracked}. Iteration 1 "
              "plays beta = 0, iteration 2 the first synthesised gait; a row's last iteration is the last all its "
              f"runs reached, and each variant is compared with {BASELINE} at the last iteration both reached. r "
              "is the mean over runs with its 95 % t-interval; a reuse run's r is over its whole ensemble (the "
              "reused run's models and datasets and its own).", ""]
    if paper:
        lines += ["Against the paper:", "", *paper, ""]
    if measured:
        lines += ["Measured where the paper gives no number:", "", *measured, ""]
    return "\n".join(lines)


def as_json(report: SoftArmReport) -> dict[str, Any]:
    return {"tasks": summary(report),
            "runs": [{"run": r.path, "task": r.task, "strategy": r.strategy, "variant": r.variant, "seed": r.seed,
                      "notes": r.notes(), "measured": [i.measured for i in r.iterations],
                      "predicted": [i.predicted for i in r.iterations]} for r in report.runs]}


def csv_files(report: SoftArmReport) -> dict[str, str]:
    text = io.StringIO()
    rows = csv.writer(text, lineterminator="\n")  # a task such as "reach (120, 150)" holds a comma
    rows.writerow(["run", "task", "strategy", "variant", "seed", "trial", "measured_error_mm2", "predicted_error_mm2"])
    rows.writerows([r.path, r.task, r.strategy, r.variant, r.seed, i.trial, f"{i.measured:.6g}",
                    "" if i.predicted is None else f"{i.predicted:.6g}"] for r in report.runs for i in r.iterations)
    return {"soft_arm_errors.csv": text.getvalue()}


def figures(report: SoftArmReport, out: Path) -> list[Path]:
    return draw(report, out)
