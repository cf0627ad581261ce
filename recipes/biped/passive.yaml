# w = 0 frozen: the ankles hold still (the passive walker on flat ground) under the same robot,
# resets and seeds as recipes/biped/flat.yaml: what the resets alone give the acceptance
# statistics. reproduce.sh runs seeds 1-10.
name: biped-passive
seed: 1
robot: {kind: biped, model: mujoco}   # the 3-D model (docs/biped.md); model: frontal is the fast one
space:
  dimensions:
    policy: {structured: true, description: "the ankle-roll law run this step: 5 roll x 7 roll-velocity tiles, rad"}
    noise: {structured: true, description: "always zero: nothing is learned"}
optimiser: {kind: actor_critic, learn: false}
budget: {trials: 1000}
output: "results/biped/passive/seed-{seed}"
