"""The biped's two simulators side by side: wall time of one return-map step, the 3-D MuJoCo
model (walker3d.py) beside the frontal-plane ODE (walker.py), target <= 20 ms for the 3-D one.

    python benchmarks/bench_biped_step.py [--steps 1000] [--rounds 5]

Both walk the hand-designed feedback law (the learner's setting: flat ground, the default
disturbances and estimation noise) from a crossing at 1.0 rad/s, starting again there after a
step that halted or fell; the steps are taken in alternating rounds so both see the same load.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np


def main() -> None:
    from gaitctl.systems.biped.analysis import fine_axes
    from gaitctl.systems.biped.body3d import calibrated
    from gaitctl.systems.biped.feedback import BipedFeedbackConfig, law
    from gaitctl.systems.biped.model import FLAT, Body
    from gaitctl.systems.biped.tiles import TilePolicy
    from gaitctl.systems.biped.walker import State, Walker
    from gaitctl.systems.biped.walker3d import Walker3D

    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    policy = TilePolicy.of(law(BipedFeedbackConfig()), *fine_axes())
    walkers = {"frontal": Walker(Body()), "3-D": Walker3D(calibrated())}
    walkers["3-D"].step(State.crossing(1.0), policy, FLAT, np.random.default_rng(99))  # compile the model first
    times = {name: [] for name in walkers}
    simulated = {name: [] for name in walkers}
    crossed = {name: 0 for name in walkers}
    states = {name: State.crossing(1.0) for name in walkers}
    rngs = {name: np.random.default_rng(0) for name in walkers}
    loads = [os.getloadavg()[0]]
    for _ in range(args.rounds):
        for name, walker in walkers.items():
            for _ in range(args.steps // args.rounds):
                start = time.perf_counter()
                step, states[name] = walker.step(states[name], policy, FLAT, rngs[name])
                times[name].append(time.perf_counter() - start)
                simulated[name].append(step.duration)
                if step.outcome == "crossed":
                    crossed[name] += 1
                else:
                    states[name] = State.crossing(1.0)
        loads.append(os.getloadavg()[0])
    for name in walkers:
        median = statistics.median(times[name])
        print(f"{name:8s} {len(times[name])} steps: median {1000 * median:.2f} ms wall, p90 "
              f"{1000 * np.percentile(times[name], 90):.2f} ms, {statistics.fmean(simulated[name]):.2f} s simulated a "
              f"step ({statistics.fmean(simulated[name]) / median:.0f}x real time), {crossed[name]} crossed")
    ratio = statistics.median(times["3-D"]) / statistics.median(times["frontal"])
    print(f"3-D / frontal {ratio:.1f}x; target 3-D <= 20 ms; load average {min(loads):.1f} - {max(loads):.1f} on "
          f"{os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
