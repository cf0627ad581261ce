"""Wall time of one simulated millirobot trial (10 steps filmed at 60 fps), over the frequency
grid: the low frequencies have the longest waveforms (2,400 samples per period at 0.5 Hz).
    python benchmarks/bench_millirobot.py [--rounds 20]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from gaitctl.core.recipe import load_recipe
from gaitctl.systems.millirobot.robot import Millirobot, MillirobotConfig

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=20)
    args = parser.parse_args()
    space = load_recipe(ROOT / "recipes" / "millirobot_space.yaml").space
    robot = Millirobot(MillirobotConfig(profile=str(ROOT / "hardware_profiles" / "millirobot_sim.yaml")), space=space)
    robot.connect()
    rng = np.random.default_rng(0)
    per_f = {}
    for f in space.dimensions["f"].values():
        params = {"B_max": 10, "f": f, "alpha1": 30, "alpha2": 60}
        times = []
        for _ in range(args.rounds):
            start = time.perf_counter()
            robot.execute(params, rng)
            times.append(time.perf_counter() - start)
        per_f[f] = statistics.median(times)
    print(f"median trial wall time over {args.rounds} trials per frequency")
    slowest = max(per_f, key=per_f.get)
    print(f"  slowest: f = {slowest:g} Hz, {per_f[slowest] * 1000:.2f} ms")
    print(f"  median over the grid: {statistics.median(per_f.values()) * 1000:.2f} ms")


if __name__ == "__main__":
    main()
