# Learning on flat ground, then at step 1,500 the floor changes to a 0.02 rad sideways tilt with
# carpet (more rolling resistance) and 2 mm foothold bumps; the learner goes on adapting.
name: biped-terrain
seed: 1
robot:
  kind: biped
  model: mujoco   # the 3-D model (docs/biped.md); model: frontal is the fast one
  terrain_changes:
    - {from_step: 1500, lateral_slope: 0.02, rolling_damping: 0.02, bumps_mm: 2}
space:
  dimensions:
    policy: {structured: true, description: "the ankle-roll law run this step: 5 roll x 7 roll-velocity tiles, rad"}
    noise: {structured: true, description: "the exploration z(n) added to each weight this step, rad"}
optimiser: {kind: actor_critic}
budget: {trials: 3000}
output: "results/biped/terrain/seed-{seed}"
