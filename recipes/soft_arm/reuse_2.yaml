# Section V-E, reuse, set-up 2 of 3 (Fig. 7; reuse.yaml is set-up 1): the
# ensemble bootstrapped by the dynamic-reaching run (reach.yaml, seed 1) synthesises gaits for a
# manually set point with select-competent-three (the three models whose own sensory expectation
# lies closest to the target). Iteration 1 plays beta = 0 (the robot reports the new target with
# it); iterations 2 and 3 are gaits synthesised from the reused ensemble and the models added.
# For other points, change reach_point_mm (mm, the distal tip at sampling phase 2).
name: soft-arm-reuse-2
seed: 1
robot: {kind: soft_arm, task: reach, reach_point_mm: [-140, 60], reach_phase: 2, babbling_cycles: 80, babbling_kpa: 15}
space:
  dimensions:   # beta[m, k]: chamber m = 1..6 (1-3 proximal, 4-6 distal) at sampling phase k = 1..8
    u1_1: {low: 0, high: 90, unit: kPa}
    u1_2: {low: 0, high: 90, unit: kPa}
    u1_3: {low: 0, high: 90, unit: kPa}
    u1_4: {low: 0, high: 90, unit: kPa}
    u1_5: {low: 0, high: 90, unit: kPa}
    u1_6: {low: 0, high: 90, unit: kPa}
    u1_7: {low: 0, high: 90, unit: kPa}
    u1_8: {low: 0, high: 90, unit: kPa}
    u2_1: {low: 0, high: 90, unit: kPa}
    u2_2: {low: 0, high: 90, unit: kPa}
    u2_3: {low: 0, high: 90, unit: kPa}
    u2_4: {low: 0, high: 90, unit: kPa}
    u2_5: {low: 0, high: 90, unit: kPa}
    u2_6: {low: 0, high: 90, unit: kPa}
    u2_7: {low: 0, high: 90, unit: kPa}
    u2_8: {low: 0, high: 90, unit: kPa}
    u3_1: {low: 0, high: 90, unit: kPa}
    u3_2: {low: 0, high: 90, unit: kPa}
    u3_3: {low: 0, high: 90, unit: kPa}
    u3_4: {low: 0, high: 90, unit: kPa}
    u3_5: {low: 0, high: 90, unit: kPa}
    u3_6: {low: 0, high: 90, unit: kPa}
    u3_7: {low: 0, high: 90, unit: kPa}
    u3_8: {low: 0, high: 90, unit: kPa}
    u4_1: {low: 0, high: 90, unit: kPa}
    u4_2: {low: 0, high: 90, unit: kPa}
    u4_3: {low: 0, high: 90, unit: kPa}
    u4_4: {low: 0, high: 90, unit: kPa}
    u4_5: {low: 0, high: 90, unit: kPa}
    u4_6: {low: 0, high: 90, unit: kPa}
    u4_7: {low: 0, high: 90, unit: kPa}
    u4_8: {low: 0, high: 90, unit: kPa}
    u5_1: {low: 0, high: 90, unit: kPa}
    u5_2: {low: 0, high: 90, unit: kPa}
    u5_3: {low: 0, high: 90, unit: kPa}
    u5_4: {low: 0, high: 90, unit: kPa}
    u5_5: {low: 0, high: 90, unit: kPa}
    u5_6: {low: 0, high: 90, unit: kPa}
    u5_7: {low: 0, high: 90, unit: kPa}
    u5_8: {low: 0, high: 90, unit: kPa}
    u6_1: {low: 0, high: 90, unit: kPa}
    u6_2: {low: 0, high: 90, unit: kPa}
    u6_3: {low: 0, high: 90, unit: kPa}
    u6_4: {low: 0, high: 90, unit: kPa}
    u6_5: {low: 0, high: 90, unit: kPa}
    u6_6: {low: 0, high: 90, unit: kPa}
    u6_7: {low: 0, high: 90, unit: kPa}
    u6_8: {low: 0, high: 90, unit: kPa}
optimiser:
  kind: cpg_bootstrap
  strategy: select-competent-three
  hidden: 100
  epochs: 1000
  l2: 1.0
  particles: 50
  iterations: 500
  ensemble: {run: results/soft_arm_reach/seed-1, recipe: recipes/soft_arm/reach.yaml}
  support: trust_region   # as reach.yaml: a one-point target (not in the paper; soft_arm_reuse.yaml also runs eq. 9 alone)
  support_weight: 1.0
budget: {trials: 3}
output: "results/soft_arm/reuse_2/seed-{seed}"
