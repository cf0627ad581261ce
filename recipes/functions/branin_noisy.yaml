# Branin with Gaussian noise of standard deviation 1 on every measurement, drawn from the run's
# seeded robot stream (the function robot's noise_std), and each point measured twice.
name: branin-noisy
description: noisy Branin (2-D, noise std 1) with fitted Bayesian optimisation
seed: 1
robot: {kind: function, target: "gaitctl.systems.functions.objectives:branin", noise_std: 1.0}
space:
  dimensions:
    x1: {low: -5, high: 10}
    x2: {low: 0, high: 15}
optimiser: {kind: bayesian}
budget: {trials: 40}
measure: {repeats: 2, aggregate: mean}
confirm: {repeats: 5}
output: "results/functions/branin-noisy/seed-{seed}"
