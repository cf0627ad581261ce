# Section IV-A: robot 1 learning without prior information (prior mean 0);
# 20 experiments from the hand-tuned set, then the best parameters confirmed with 5 repeats.
# Three learning runs: --seed 1, 2 and 3.
name: millirobot-no-prior-robot1
seed: 1
robot: {kind: millirobot, replica: 1}
space:
  dimensions:
    B_max: {low: 5, high: 12, step: 1, unit: mT}
    f:
      unit: Hz
      segments: [{low: 0.5, high: 2, step: 0.25}, {low: 2, high: 20, step: 2}]
      extra_values: [11]   # the hand-tuned 11 Hz is evaluated but is not a grid point
    alpha1: {low: 10, high: 50, step: 1, unit: deg}
    alpha2: {low: 40, high: 80, step: 1, unit: deg}
  constraints: ["alpha2 - alpha1 >= 3"]
optimiser:
  kind: bayesian
  mode: paper   # the millirobot paper's fixed hyperparameter rules (docs/bayesian.md)
  noise_variance:
    from_repeats: {run: results/millirobot/freq-sweep/robot1, recipe: recipes/millirobot/freq_sweep_robot1.yaml}
  initial: [{B_max: 10, f: 11, alpha1: 30, alpha2: 60}]
budget: {trials: 20}
confirm: {repeats: 5}
output: "results/millirobot/no-prior/robot1/seed-{seed}"
