# Rosenbrock in 4 dimensions (any number from 2 works: add dimensions): a minimum of 0 at
# (1, 1, 1, 1) at the bottom of a long curved valley; the best score is 0.
# Each measurement carries Gaussian noise of std 1 from the seeded robot stream (noise_std).
name: rosenbrock-noisy
description: noisy Rosenbrock (4-D, noise std 1) with Nelder-Mead
seed: 1
robot: {kind: function, target: "gaitctl.systems.functions.objectives:rosenbrock", noise_std: 1.0}
space:
  dimensions:
    x1: {low: -2, high: 2}
    x2: {low: -2, high: 2}
    x3: {low: -2, high: 2}
    x4: {low: -2, high: 2}
optimiser: {kind: nelder_mead}
budget: {trials: 200}
confirm: {repeats: 5}
output: "results/functions/rosenbrock-noisy/seed-{seed}"
