# The biped learns its ankle-roll policy from w = 0 on the real robot, one step on the return
# map per trial, as recipes/biped/flat.yaml does in the simulator. The score is the cost of the
# crossing the robot's own IMU saw. A fall, a halt or a reset (10 s of walking) parks
# the ankles and asks the operator to stand the robot up. `gaitctl rig check
# hardware_profiles/biped_rig.yaml` first.
name: biped-rig
seed: 1
robot: {kind: biped, profile: hardware_profiles/biped_rig.yaml}
space:
  dimensions:
    policy: {structured: true, description: "the ankle-roll law run this step: 5 roll x 7 roll-velocity tiles, rad"}
    noise: {structured: true, description: "the exploration z(n) added to each weight this step, rad"}
optimiser: {kind: actor_critic}
budget: {trials: 200}
output: "results/biped/rig/seed-{seed}"
