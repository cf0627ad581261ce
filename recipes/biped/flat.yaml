# The biped learns its ankle-roll policy from w = 0 on flat ground, one step on the return map
# per trial (about 0.8 steps a second, so 1,000 steps are ~20 minutes of walking). The paper's
# learning run: recipes/biped/reproduce.sh runs it with 10 seeds.
name: biped-flat
seed: 1
robot: {kind: biped, model: mujoco}   # the 3-D model (docs/biped.md); model: frontal is the fast one
space:
  dimensions:
    policy: {structured: true, description: "the ankle-roll law run this step: 5 roll x 7 roll-velocity tiles, rad"}
    noise: {structured: true, description: "the exploration z(n) added to each weight this step, rad"}
optimiser: {kind: actor_critic}
budget: {trials: 1000}
output: "results/biped/flat/seed-{seed}"
