"""The learner's sigma and eta_w by its own objective: the average cost per step (eq. 5-6) over
each run of `recipes/campaigns/biped_rates.yaml` (seeds 11-20), mean and 95 % t interval over the
seeds, lowest first. The paper gives neither rate; its acceptance seeds (1-10) are not used here.
Beside it, for information and not for the choice, how many of the seeds meet each of the
acceptance's two learning criteria (docs/biped.md): what the rates can and cannot buy.
    python recipes/biped/rates.py results/campaigns/biped_rates
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from gaitctl.report.intervals import format_interval, mean_ci
from gaitctl.runs.sources import read_run
from gaitctl.systems.biped.analysis import CLEARANCE_BY, VELOCITY_BY, Learning
from gaitctl.systems.biped.report import learning_of


def learnings(root: Path) -> dict[str, list[Learning]]:
    """For each optimiser label, each seed's learning statistics."""
    out: dict[str, list[Learning]] = {}
    for run_dir in sorted(root.glob("flat/*/seed-*")):
        out.setdefault(run_dir.parent.name, []).append(learning_of(read_run(run_dir)))
    return out


def table(runs: dict[str, list[Learning]]) -> str:
    costs = {label: [float(np.mean(run.costs)) for run in group] for label, group in runs.items()}
    lines = ["| sigma, eta_w | seeds | average cost per step [95 %] | walking within "
             f"{CLEARANCE_BY} steps | within 10 % of 1.0 rad/s by step {VELOCITY_BY:,} |", "|---|---|---|---|---|"]
    for label in sorted(costs, key=lambda label: np.mean(costs[label])):
        sigma, eta = label.removeprefix("s").split("-e")
        group = runs[label]
        lines.append(f"| {sigma}, {eta} | {len(group)} | {format_interval(*mean_ci(costs[label]), form='{:.4f}')} | "
                     f"{sum(bool(run.clears_by()) for run in group)} | {sum(bool(run.on_target_by()) for run in group)} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(table(learnings(Path(sys.argv[1] if len(sys.argv) > 1 else "results/campaigns/biped_rates"))))
