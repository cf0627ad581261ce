# Section V-D, dynamic reaching: the distal tip is to reach, at sampling phase 2, a point 25 mm
# beyond static reach point 1 (two proximal chambers and one distal chamber at 90 kPa, settled),
# so that only a dynamic gait can reach it. 22 bootstrapping iterations, as in the paper.
# reach_point: 2 or 3 turns the static pattern by 120 or 240 deg (the paper's three points;
# recipes/campaigns/soft_arm_reach.yaml runs all three). This run's ensemble is the one the
# reuse set-ups read (reuse.yaml, reuse_2.yaml, reuse_3.yaml); it lands outside results/soft_arm
# so that the report's reach-1 runs are the campaign's six seeds. The trust-region term is not in
# the paper: eq. 9 with one targeted point has a manifold of exact zeros, and the term puts the
# swarm's optimum where the models have data (docs/soft_arm.md, "Baselines and a data-support term").
name: soft-arm-reach
seed: 1
robot: {kind: soft_arm, task: reach, reach_point: 1, beyond_mm: 25, reach_phase: 2, babbling_cycles: 80, babbling_kpa: 15}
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
optimiser: {kind: cpg_bootstrap, strategy: select-last-three, hidden: 100, epochs: 1000, l2: 1.0, particles: 50, iterations: 500,
           support: trust_region, support_weight: 1.0}
budget: {trials: 22}
output: "results/soft_arm_reach/seed-{seed}"
