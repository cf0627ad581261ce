# The distal tip traverses a figure-eight around its rest position once per gait cycle, 50 mm
# along x and 30 mm along y (x = 50 sin theta, y = 30 sin 2 theta): y runs at twice the cycle
# frequency, so both lobes fall in one cycle; the proximal tip is free (systems/soft_arm/tasks.py).
# Not in the paper. Ten bootstrapping iterations with select-last-three; six runs: --seed 1..6.
name: soft-arm-figure-eight
seed: 1
robot: {kind: soft_arm, task: figure_eight, babbling_cycles: 80, babbling_kpa: 15}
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
optimiser: {kind: cpg_bootstrap, strategy: select-last-three, hidden: 100, epochs: 1000, l2: 1.0, particles: 50, iterations: 500}
budget: {trials: 10}
output: "results/soft_arm/figure_eight/seed-{seed}"
