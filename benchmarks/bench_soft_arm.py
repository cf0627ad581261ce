"""The soft arm: one simulated 1.4 s gait cycle of each plant (the linear arm from rest, the
nonlinear session plant running on), and one full-size bootstrapping iteration by
its parts (gait synthesis: PSO, 50 particles x 500 iterations over three models; recording:
3 + 2 clean and 80 babbling cycles; training: 8 MLPs 144-100-4, 1,000 Adam epochs).

    python benchmarks/bench_soft_arm.py [rounds]

Prints medians, the CPU time beside the wall time, and the machine's load average: other
work on the machine stretches the wall time, not the CPU time."""

from __future__ import annotations

import os
import statistics
import sys
import time

import numpy as np

from gaitctl.core.space import Continuous, ParameterSpace
from gaitctl.systems.soft_arm import arm, cpg, forward_model, plant, tasks
from gaitctl.systems.soft_arm.cpg_bootstrap import CPGBootstrap, CPGBootstrapConfig, Member
from gaitctl.systems.soft_arm.robot import SoftArm, SoftArmConfig


def timed(work):
    wall, cpu = time.perf_counter(), time.process_time()
    result = work()
    return time.perf_counter() - wall, time.process_time() - cpu, result


def main(rounds: int) -> None:
    print(f"load average at start: {os.getloadavg()}")
    rng = np.random.default_rng(0)
    one = np.clip(45 + rng.normal(0, 15, (1, 6, cpg.K)), 0, 90)
    t = np.arange(int(cpg.period() / 0.01)) * 0.01
    session = plant.Session(plant.Plant())
    plays = {"linear": lambda: arm.tips(arm.Arm(), cpg.commands(one, cpg.phase(t)), 0.01),
             "nonlinear": lambda: session.run(cpg.commands(one, cpg.phase(t)), 0.01, rng)}
    cycle = {name: [] for name in plays}
    for _ in range(50 * rounds):  # interleaved, so both see the same load
        for name, play in plays.items():
            cycle[name].append(timed(play)[:2])
    for name, values in cycle.items():
        print(f"one 1.4 s gait cycle, {name:>9} plant (commands + plant, 140 samples): median {statistics.median(c[0] for c in values) * 1e3:.2f} ms "
              f"wall, {statistics.median(c[1] for c in values) * 1e3:.2f} ms CPU (target <= 20 ms)")

    space = ParameterSpace({n: Continuous(low=0, high=90, unit="kPa") for n in tasks.dimension_names()})
    robot = SoftArm(SoftArmConfig(), space=space)
    robot.connect()
    optimiser = CPGBootstrap(CPGBootstrapConfig(), space=space, seed=1)
    optimiser.target = robot.target
    parts = {"synthesis": [], "recording": [], "training": []}
    gait = np.zeros((6, cpg.K))
    for r in range(rounds):
        wall, cpu, execution = timed(lambda: robot.execute(tasks.params_from_gait(gait), np.random.default_rng(r)))
        parts["recording"].append((wall, cpu))
        data = forward_model.dataset(*(execution.artifacts[n] for n in ("gaits", "commands", "tips")))
        wall, cpu, (model, _) = timed(lambda: forward_model.train(data, seed=r))
        parts["training"].append((wall, cpu))
        optimiser.members = [Member(model, gait, f"round {r}")] * 3  # a full selection of three models
        wall, cpu, params = timed(lambda: optimiser.ask(np.random.default_rng(r)))
        parts["synthesis"].append((wall, cpu))
        gait = tasks.gait_from_params(params)
    total_wall = total_cpu = 0.0
    for name, values in parts.items():
        wall, cpu = statistics.median(v[0] for v in values), statistics.median(v[1] for v in values)
        total_wall, total_cpu = total_wall + wall, total_cpu + cpu
        print(f"{name:>10}: median {wall:7.2f} s wall, {cpu:7.2f} s CPU over {rounds} rounds")
    print(f"one iteration: {total_wall:.1f} s wall, {total_cpu:.1f} s CPU (target <= 60 s); "
          f"load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
