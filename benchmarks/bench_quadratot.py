"""Wall time of one simulated 12 s QuadraTot run (MuJoCo, 2 ms steps, 50 Hz servo commands,
safety layer and tracker included), over gaits from the three starting vectors and random ones.
    python benchmarks/bench_quadratot.py [--runs 20]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from gaitctl.core.space import ParameterSpace, SpaceSpec
from gaitctl.systems.quadratot.robot import Quadratot, QuadratotConfig
from gaitctl.systems.quadratot.space import SINE5_DIMENSIONS, STARTING_VECTORS

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=20)
    args = parser.parse_args()
    space = ParameterSpace.from_spec(SpaceSpec.model_validate({"dimensions": SINE5_DIMENSIONS}))
    robot = Quadratot(QuadratotConfig(profile=str(ROOT / "hardware_profiles" / "quadratot_sim.yaml")), space=space)
    robot.connect()
    rng = np.random.default_rng(0)
    gaits = list(STARTING_VECTORS.values()) + [space.sample(rng) for _ in range(args.runs - 3)]
    robot.execute(gaits[0], rng)  # build the model once, as a run does
    times = []
    for params in gaits:
        start = time.perf_counter()
        robot.execute(params, rng)
        times.append(time.perf_counter() - start)
    print(f"{len(times)} simulated 12 s runs: median {statistics.median(times) * 1000:.0f} ms, "
          f"max {max(times) * 1000:.0f} ms of wall time")


if __name__ == "__main__":
    main()
