# Section IV-C: robot 1 on 60-grit sandpaper. The best smooth-surface parameters of the prior
# learning runs are measured first (5 times), then 20 BO experiments with robot 1's prior.
name: millirobot-rough-robot1
seed: 1
robot: {kind: millirobot, replica: 1, surface: rough}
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
  prior_mean:
    from_runs:
      - {run: results/millirobot/prior-generation/robot1, recipe: recipes/millirobot/prior_generation.yaml}
  initial_best_of:
    - {run: results/millirobot/prior/robot1/seed-1, recipe: recipes/millirobot/prior_robot1.yaml}
    - {run: results/millirobot/prior/robot1/seed-2, recipe: recipes/millirobot/prior_robot1.yaml}
    - {run: results/millirobot/prior/robot1/seed-3, recipe: recipes/millirobot/prior_robot1.yaml}
  initial_repeats: 5
budget: {trials: 25}
confirm: {repeats: 5}
output: results/millirobot/rough/robot1
