# The policy learned by recipes/biped/flat.yaml (seed 1), frozen: no exploration, no updates.
name: biped-evaluate
seed: 101
robot: {kind: biped, model: mujoco}   # the 3-D model (docs/biped.md); model: frontal is the fast one
space:
  dimensions:
    policy: {structured: true, description: "the ankle-roll law run this step: 5 roll x 7 roll-velocity tiles, rad"}
    noise: {structured: true, description: "the exploration z(n) added to each weight this step, rad"}
optimiser:
  kind: actor_critic
  learn: false
  start_from: {run: results/biped/flat/seed-1, recipe: recipes/biped/flat.yaml}
budget: {trials: 200}
output: "results/biped/evaluate/seed-{seed}"
