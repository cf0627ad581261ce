"""The learner's sigma and eta_w by its own objective: the average cost per step (eq. 5-6) over
each run of `recipes/campaigns/biped_rates.yaml` (seeds 11-20), mean and 95 % t interval over the
seeds, lowest first. The paper gives neither rate; its acceptance seeds (1-10) are not used here.
    python recipes/biped/rates.py results/campaigns/biped_rates
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from gaitctl.optimisers.priors import read_run
from gaitctl.report.intervals import format_interval, mean_ci


def average_costs(root: Path) -> dict[str, list[float]]:
    """For each optimiser label, each seed's average cost per step (the score is -g)."""
    out: dict[str, list[float]] = {}
    for run_dir in sorted(root.glob("flat/*/seed-*")):
        scores = [r["score"] for r in read_run(run_dir).completed]
        out.setdefault(run_dir.parent.name, []).append(-float(np.mean(scores)))
    return out


def table(costs: dict[str, list[float]]) -> str:
    rows = sorted(costs.items(), key=lambda item: np.mean(item[1]))
    lines = ["| sigma, eta_w | seeds | average cost per step [95 %] |", "|---|---|---|"]
    for label, values in rows:
        sigma, eta = label.removeprefix("s").split("-e")
        lines.append(f"| {sigma}, {eta} | {len(values)} | {format_interval(*mean_ci(values), form='{:.4f}')} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(table(average_costs(Path(sys.argv[1] if len(sys.argv) > 1 else "results/campaigns/biped_rates"))))
