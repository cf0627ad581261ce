# The hand-designed ankle-roll feedback (docs/biped.md) walking on flat ground under the same
# robot and resets as recipes/biped/flat.yaml, step for step as long: the baseline, and what the
# resets alone allow a controller that needs no learning. reproduce.sh runs seeds 1-10.
name: biped-feedback
seed: 1
robot: {kind: biped, model: mujoco}   # the 3-D model (docs/biped.md); model: frontal is the fast one
space:
  dimensions:
    policy: {structured: true, description: "the ankle-roll law run this step, sampled on 41 x 41 tiles, rad"}
    noise: {structured: true, description: "always zero: the law does not explore"}
optimiser: {kind: biped_feedback}
budget: {trials: 1000}
output: "results/biped/feedback/seed-{seed}"
