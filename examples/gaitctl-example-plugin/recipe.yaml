# The plugin's optimiser on the plugin's robot:  gaitctl run recipe.yaml
name: hopper-coordinate
seed: 1
robot: {kind: spring_hopper, mass: 2.0}
space:
  dimensions:
    stiffness: {low: 100, high: 2000, unit: N/m}
    angle: {low: 5, high: 35, step: 0.5, unit: deg}
optimiser: {kind: coordinate, step: 0.25}
budget: {trials: 30}
confirm: {repeats: 3}
output: "results/{name}/seed-{seed}"
