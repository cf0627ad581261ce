"""The soft arm paper's figures from bootstrapping runs (robot `soft_arm`, optimiser `cpg_bootstrap`):

  Fig. 3  measured and predicted performance error per iteration, mean and 95 % t-interval
          over the runs (seeds) of each task
  Fig. 4  estimation error of model c on dataset c' (one run), and across all runs the
          correlation of that error with the base-gait difference |beta^c - beta^c'|^2
  Fig. 2  commands and tip trajectories against the targets, early (first synthesised), best
          and last iteration of one run
  Fig. 6  the response F^1 predicts to a change of one command, by phases later, beside the
          measured lag correlation of |u| and |y| in the first recording
Everything is computed from the logs and their artifacts (recordings and trained models).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from gaitctl.report.intervals import format_plus_minus

from .figures import draw
from .results import SoftArmReport, extract, summary

__all__ = ["as_json", "csv_files", "extract", "figures", "markdown"]  # the paper-report interface


def markdown(report: SoftArmReport) -> str:
    lines = ["## Soft arm: bootstrapping the CPG-phase forward-model ensemble", "",
             "| task | runs | iterations | error at iteration 1 (mm²) | at the last | best | improved | "
             "error-context correlation |", "|---|---|---|---|---|---|---|---|"]
    for name, s in summary(report).items():
        corr = s["correlation"]
        corr_text = f"{format_plus_minus(*corr)}, {s['positive_correlations']} positive" if corr else ""
        fewest, most = min(s["iterations"]), max(s["iterations"])
        errors = [format_plus_minus(*s[key], "{:.0f}") for key in ("first", "last", "best")]
        lines.append(f"| {name} | {s['runs']} | {fewest if fewest == most else f'{fewest}-{most}'} | "
                     f"{' | '.join(errors)} | {s['improved']} of {s['runs']} | {corr_text} |")
    lines += ["", "Means with 95 % t-intervals over the runs (none for a single run); errors are "
              "K⁻¹ Σ_k ‖y(Φ_k) − y*(Φ_k)‖², "
              "measured on the noise-free tips of the base gait's measured cycles.", ""]
    return "\n".join(lines)


def as_json(report: SoftArmReport) -> dict[str, Any]:
    return {"tasks": summary(report),
            "runs": [{"run": r.path, "task": r.task, "measured": [i.measured for i in r.iterations],
                      "predicted": [i.predicted for i in r.iterations]} for r in report.runs]}


def csv_files(report: SoftArmReport) -> dict[str, str]:
    rows = ["run,task,trial,measured_error_mm2,predicted_error_mm2"]
    rows += [f"{r.path},{r.task},{i.trial},{i.measured:.6g},{'' if i.predicted is None else f'{i.predicted:.6g}'}"
             for r in report.runs for i in r.iterations]
    return {"soft_arm_errors.csv": "\n".join(rows) + "\n"}


def figures(report: SoftArmReport, out: Path) -> list[Path]:
    return draw(report, out)
