# Random search on a simulated robot whose stride is a smooth Gaussian bump of its gait
# parameters, with trial-to-trial variation and tracker noise, as QuadraTot tested its
# strategies before going to the robot. Runs in a few seconds:
#   python -m gaitctl run recipes/quickstart.yaml
name: quickstart
description: random search over a 3-D gait space on a noisy simulated bump
seed: 1
robot: {kind: function, target: "gaitctl.systems.functions.objectives:gaussian_bump", noise_std: 0.02}
tracker: {kind: sim, noise_std: 0.01}
space:
  dimensions:
    amplitude: {low: 0, high: 1, unit: rad}
    period: {low: 0.5, high: 1, step: 0.05, unit: s}
    phase: {low: 0, high: 1, unit: cycle}
  constraints:
    - "amplitude + phase <= 1.8"
optimiser: {kind: random}
budget: {trials: 40}
measure: {repeats: 2, aggregate: mean}
confirm: {repeats: 5}
