"""Iteration times of a soft arm reproduction, read from its runs' logs (benchmarks/README.md,
"Soft arm"): per variant and task, each iteration from one trial_start to the next (synthesis,
execution, training) and the training seconds its learnt record logged.

    python benchmarks/soft_arm_iteration_times.py results/soft_arm
"""

from __future__ import annotations

import collections
import glob
import json
import statistics
import sys


def main(roots: list[str]) -> None:
    wall, train, train10 = (collections.defaultdict(list) for _ in range(3))
    for root in roots:
        for log in glob.glob(f"{root}/*/*/seed-*/log.jsonl"):
            key = "/".join(log.split("/")[-4:-2])  # problem/optimiser
            started = {}
            for line in open(log):
                record = json.loads(line)
                if record["type"] == "trial_start":
                    if record["trial"] - 1 in started:
                        wall[key].append(record["t"] - started[record["trial"] - 1])
                    started[record["trial"]] = record["t"]
                elif record["type"] == "learnt" and "training_seconds" in record:
                    train[key].append(record["training_seconds"])
                    if record["trial"] == 9:
                        train10[key].append(record["training_seconds"])
    for key in sorted(wall):
        at10 = f"{statistics.median(train10[key]):.1f} s" if train10[key] else "-"
        trained = f"{statistics.median(train[key]):.1f} s" if train[key] else "-"
        print(f"{key}: {len(wall[key])} iterations, wall median {statistics.median(wall[key]):.1f} s, "
              f"max {max(wall[key]):.1f} s; training median {trained}, at iteration 10 {at10}")


if __name__ == "__main__":
    main(sys.argv[1:] or ["results/soft_arm"])
