# Section IV-B1: the prior of robot 1. Nine hand-tuned sets measured 10 times each, then
# staged BO (alpha1=30, alpha2=60; B=10 mT, f=2 Hz; B=10 mT, f=8 Hz; the full space), every
# stage ending early once the same point is proposed three times in a row; one shared GP.
name: millirobot-prior-generation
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
  initial:
    - {B_max: 10, f: 2, alpha1: 30, alpha2: 60}
    - {B_max: 10, f: 4, alpha1: 30, alpha2: 60}
    - {B_max: 10, f: 6, alpha1: 30, alpha2: 60}
    - {B_max: 10, f: 8, alpha1: 30, alpha2: 60}
    - {B_max: 10, f: 10, alpha1: 30, alpha2: 60}
    - {B_max: 10, f: 11, alpha1: 30, alpha2: 60}
    - {B_max: 10, f: 12, alpha1: 30, alpha2: 60}
    - {B_max: 10, f: 14, alpha1: 30, alpha2: 60}
    - {B_max: 10, f: 16, alpha1: 30, alpha2: 60}
  initial_repeats: 10
  stages:
    - {fix: {alpha1: 30, alpha2: 60}, trials: 18}
    - {fix: {B_max: 10, f: 2}, trials: 38}
    - {fix: {B_max: 10, f: 8}, trials: 17}
    - {trials: 50}
budget: {trials: 213}
output: results/millirobot/prior-generation/robot1
