# Rosenbrock in 4 dimensions (any number from 2 works: add dimensions): a minimum of 0 at
# (1, 1, 1, 1) at the bottom of a long curved valley; the best score is 0.
name: rosenbrock
description: Rosenbrock (4-D) with Nelder-Mead
seed: 1
robot: {kind: function, target: "gaitctl.systems.functions.objectives:rosenbrock"}
space:
  dimensions:
    x1: {low: -2, high: 2}
    x2: {low: -2, high: 2}
    x3: {low: -2, high: 2}
    x4: {low: -2, high: 2}
optimiser: {kind: nelder_mead}
budget: {trials: 200}
output: "results/functions/rosenbrock/seed-{seed}"
