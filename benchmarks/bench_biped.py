"""The biped: wall time of one simulated return-map step, and runner overhead over a long run.

    python benchmarks/bench_biped.py step [--steps 1000]       # median ms per step, target <= 5
    python benchmarks/bench_biped.py step --against /tmp/old   # beside another checkout, same load
    python benchmarks/bench_biped.py overhead [--steps 20000]  # per-step cost at step 1,000 vs 20,000

`step` walks the hand-designed feedback at ~1 rad/s (1.25 s steps, the paper's gait) with the
default disturbances and estimation noise. `overhead` runs actor_critic through the runner
with a stand-in robot that returns a biped step's observations at no cost, so what is timed
is the runner, the log and the optimiser's bookkeeping (the log's own timestamps, medians
over 200 steps around each point).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

RECIPE = """name: biped-overhead
seed: 3
robot: {kind: function, target: "bench_biped:StandIn"}
space:
  dimensions:
    policy: {structured: true}
    noise: {structured: true}
optimiser: {kind: actor_critic}
budget: {trials: STEPS}
"""


class StandIn:
    """Returns what the biped robot returns for a step, without simulating it."""

    def __init__(self):
        self.rng, self.n = np.random.default_rng(0), 0

    def __call__(self, params):
        self.n += 1
        v = float(self.rng.uniform(0.2, 1.4))
        observations = {"roll": 0.001, "roll_velocity": v, "true_roll_velocity": v, "start_roll": 0.0,
                        "start_roll_velocity": v, "cost": 0.5 * (v - 1) ** 2, "tiles": [9, 10, 16, 17, 23, 24],
                        "outcome": "crossed", "clearance_mm": 3.0, "duration_s": 1.25, "touchdowns": 2,
                        "target_roll_velocity": 1.0, "state": [1.0, 0.0, v, 0, 0, 0, 0, 0, 0.004],
                        "next_start": [0.0, v], "since_reset_s": 1.25 * (self.n % 8)}
        events = [{"event": "reset", "reason": "10 s of walking", "roll_velocity": v}] if self.n % 8 == 0 else []
        return {"score": -observations["cost"], "observations": observations, "events": events}


def step_times(steps: int, seed: int = 0) -> tuple[list[float], list[float], list[float]]:
    """Wall and CPU seconds of each of `steps` steps, and the simulated seconds each covered."""
    from gaitctl.systems.biped.analysis import fine_axes
    from gaitctl.systems.biped.feedback import BipedFeedbackConfig, law
    from gaitctl.systems.biped.model import FLAT, Body
    from gaitctl.systems.biped.tiles import TilePolicy
    from gaitctl.systems.biped.walker import State, Walker

    walker, policy = Walker(Body()), TilePolicy.of(law(BipedFeedbackConfig()), *fine_axes())
    state, rng, times, cpu, durations = State.crossing(1.0), np.random.default_rng(seed), [], [], []
    for _ in range(steps):
        start, start_cpu = time.perf_counter(), time.process_time()
        result, state = walker.step(state, policy, FLAT, rng)
        times.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
        durations.append(result.duration)
        if result.outcome != "crossed":
            state = State.crossing(1.0)
    return times, cpu, durations


def summary(times: list[float], cpu: list[float], durations: list[float]) -> str:
    median = statistics.median(times)
    return (f"{len(times)} steps: median {1000 * median:.2f} ms wall ({1000 * statistics.median(cpu):.2f} ms of this "
            f"process's CPU), p90 {1000 * np.percentile(times, 90):.2f} ms, simulated "
            f"{statistics.fmean(durations):.2f} s a step: {statistics.fmean(durations) / median:.0f}x real time")


def step(steps: int) -> None:
    print(summary(*step_times(steps)) + f"; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")


def against(steps: int, checkout: str, rounds: int = 5) -> None:
    """This tree's step time beside another checkout's (e.g. `git worktree add /tmp/old COMMIT`),
    in alternating rounds of steps/rounds steps, so that both see the same machine load."""
    import json
    import subprocess
    import sys

    here = str(Path(__file__).resolve().parent.parent)
    got: dict[str, list[list[float]]] = {here: [[], [], []], checkout: [[], [], []]}
    loads = [os.getloadavg()[0]]
    for r in range(rounds):
        for tree in (checkout, here):
            out = subprocess.run([sys.executable, __file__, "step", "--steps", str(steps // rounds), "--seed", str(r),
                                  "--json"], env={**os.environ, "PYTHONPATH": tree}, check=True,
                                 capture_output=True, text=True).stdout
            for column, values in zip(got[tree], json.loads(out)):
                column.extend(values)
        loads.append(os.getloadavg()[0])
    for name, tree in (("other", checkout), ("this", here)):
        print(f"{name:5s} {tree}: {summary(*got[tree])}")
    print(f"ratio {statistics.median(got[checkout][0]) / statistics.median(got[here][0]):.2f}x; load average "
          f"{min(loads):.1f} - {max(loads):.1f} on {os.cpu_count()} CPUs")


def overhead(steps: int) -> None:
    import sys

    from gaitctl.core.recipe import load_recipe
    from gaitctl.runs.log import LOG_NAME, read_log
    from gaitctl.runs.runner import run

    sys.path.insert(0, str(Path(__file__).parent))
    with tempfile.TemporaryDirectory() as folder:
        recipe = Path(folder) / "recipe.yaml"
        recipe.write_text(RECIPE.replace("STEPS", str(steps)))
        start = time.perf_counter()
        run(load_recipe(recipe), Path(folder) / "run")
        total = time.perf_counter() - start
        stamps = [r["t"] for r in read_log(Path(folder) / "run" / LOG_NAME).records if r["type"] == "trial"]
    gaps = np.diff(stamps)
    at = {n: 1000 * float(np.median(gaps[max(0, n - 100):n + 100])) for n in (1000, steps - 100)}
    print(f"{steps} steps in {total:.1f} s; per step at 1,000: {at[1000]:.2f} ms, at {steps:,}: "
          f"{at[steps - 100]:.2f} ms, ratio {at[steps - 100] / at[1000]:.2f} (target <= 1.5)")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("what", choices=["step", "overhead"])
    parser.add_argument("--steps", type=int)
    parser.add_argument("--seed", type=int, default=0, help="step: the disturbances' seed")
    parser.add_argument("--json", action="store_true", help="step: print the raw times as JSON")
    parser.add_argument("--against", metavar="CHECKOUT", help="step: time another checkout alongside this one")
    args = parser.parse_args()
    if args.what == "step" and args.against:
        against(args.steps or 1000, args.against)
    elif args.what == "step" and args.json:
        import json

        print(json.dumps(step_times(args.steps or 1000, args.seed)))
    elif args.what == "step":
        step(args.steps or 1000)
    else:
        overhead(args.steps or 20000)


if __name__ == "__main__":
    main()
