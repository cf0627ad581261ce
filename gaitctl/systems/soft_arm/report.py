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
    test = s["mann_whitney"]
    below = s["below_static"]
    return " | ".join([
        f"| {variant}", str(s["runs"]), _quartiles(s["second"]), _quartiles(s["last"]), _quartiles(s["best"]),
        f"{s['improved_from_2']} of {s['runs']}", f"{s['improved_from_1']} of {s['runs']}",
        f"{below['last']} / {below['best']} of {s['runs']} (static {s['reference_error']:.0f})" if below else "",
        f"U = {test['U']:g}, p = {test['p']:.3g}" if test else "",
        format_plus_minus(*corr) if corr else ""]) + " |"


def _against_paper(name: str, variants: dict[str, dict[str, Any]]) -> list[str]:
    """The acceptance sentences, each beside the paper's number or the criterion."""
    lines = []
    for variant, s in variants.items():
        n, last = s["runs"], s["last_iteration"]
        if s["below_static"] is not None:  # reach: Section V-D, "reached the vicinity of the target point"
            below = s["below_static"]
            lines.append(f"- {name}, {variant}: below the static reach error ({s['reference_error']:.0f} mm²) at "
                         f"iteration {last} in {below['last']} of {n} runs, at its best in {below['best']} of {n} "
                         "(criterion: 4 of 6 by iteration 22).")
        elif name.endswith("(select-competent-three)"):  # reuse: Section V-E, "approached the target point"
            lines.append(f"- {name}, {variant}: better than beta = 0 at iteration {last} in "
                         f"{s['improved_from_1']} of {n} runs (criterion: 5 of 6).")
        else:
            lines.append(f"- {name}, {variant}: improves from iteration 2 to {last} in {s['improved_from_2']} of {n} "
                         f"runs, from iteration 1 (beta = 0) in {s['improved_from_1']} of {n} (the paper: every run "
                         "improved; criterion: 5 of 6 from iteration 2).")
        if s["correlation"] is not None and name.startswith("double_loop") and variant == BASELINE:
            mean, half = s["correlation"]
            low, high = PAPER_CORRELATION[0] - CORRELATION_BAND, PAPER_CORRELATION[0] + CORRELATION_BAND
            interval = "one run, no interval" if half is None else f"95 % interval {mean - half:.2f}-{mean + half:.2f}"
            lines.append(f"- {name}: error-context r {mean:.2f} ({interval}), "
                         f"{'within' if low <= mean <= high else 'not within'} {PAPER_CORRELATION[0]:.2f} ± "
                         f"{CORRELATION_BAND:.2f} (the paper's {PAPER_CORRELATION[0]:.2f} ± {PAPER_CORRELATION[1]:.2f}).")
        test = s["mann_whitney"]
        if test is not None:
            worse = s["last"][0] > test["baseline_median"]
            lines.append(f"- {name}, {variant}: median {s['last'][0]:.0f} mm² at iteration {last} against the "
                         f"ensemble's {test['baseline_median']:.0f}, {'worse' if worse else 'not worse'} (two-sided "
                         f"Mann-Whitney U = {test['U']:g}, p = {test['p']:.3g}; {n} and "
                         f"{variants[BASELINE]['runs']} runs).")
    return lines


def markdown(report: SoftArmReport) -> str:
    lines = ["## Soft arm: bootstrapping the CPG-phase forward-model ensemble", ""]
    paper = []
    for name, variants in summary(report).items():
        last = min(s["last_iteration"] for s in variants.values())
        lines += [f"### {name}", "",
                  f"| variant | runs | error at iteration 2 (mm²) | at iteration {last} | best | improved 2 -> last | "
                  "improved 1 -> last | below the static reach (last / best) | Mann-Whitney U against "
                  f"{BASELINE} (last) | error-context r |", "|---|---|---|---|---|---|---|---|---|---|"]
        lines += [_row(variant, s) for variant, s in variants.items()] + [""]
        paper += _against_paper(name, variants)
    lines += ["Medians with the interquartile range [25th-75th percentile] over the runs (seeds); errors "
              "are K⁻¹ Σ_k ‖y(Φ_k) − y*(Φ_k)‖², measured on the noise-free tips of the base gait's measured "
              "cycles. Iteration 1 plays beta = 0, iteration 2 the first synthesised gait. r is the mean "
              "over runs with its 95 % t-interval; a reuse run's r is over its whole ensemble (the reused "
              "run's models and datasets and its own).", ""]
    if paper:
        lines += ["Against the paper:", "", *paper, ""]
    return "\n".join(lines)


def as_json(report: SoftArmReport) -> dict[str, Any]:
    return {"tasks": summary(report),
            "runs": [{"run": r.path, "task": r.task, "strategy": r.strategy, "variant": r.variant, "seed": r.seed,
                      "measured": [i.measured for i in r.iterations],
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
