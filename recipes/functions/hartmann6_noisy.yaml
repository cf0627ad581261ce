# Hartmann-6 on the unit cube: one global minimum of -3.32237 at
# (0.20169, 0.150011, 0.476874, 0.275332, 0.311652, 0.6573); the best score is 3.32237.
# Each measurement carries Gaussian noise of std 0.1 from the seeded robot stream (noise_std).
name: hartmann6-noisy
description: noisy Hartmann-6 (noise std 0.1) with fitted Bayesian optimisation
seed: 1
robot: {kind: function, target: "gaitctl.systems.functions.objectives:hartmann6", noise_std: 0.1}
space:
  dimensions:
    x1: {low: 0, high: 1}
    x2: {low: 0, high: 1}
    x3: {low: 0, high: 1}
    x4: {low: 0, high: 1}
    x5: {low: 0, high: 1}
    x6: {low: 0, high: 1}
optimiser: {kind: bayesian}
budget: {trials: 60}
measure: {repeats: 2, aggregate: mean}
confirm: {repeats: 5}
output: "results/functions/hartmann6-noisy/seed-{seed}"
