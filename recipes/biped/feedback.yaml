# The hand-designed ankle-roll feedback (docs/biped.md) walking on flat ground: the baseline.
name: biped-feedback
seed: 201
robot: {kind: biped}
space:
  dimensions:
    policy: {structured: true, description: "the ankle-roll law run this step, sampled on 41 x 41 tiles, rad"}
    noise: {structured: true, description: "always zero: the law does not explore"}
optimiser: {kind: biped_feedback}
budget: {trials: 200}
output: "results/biped/feedback/seed-{seed}"
