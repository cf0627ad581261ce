# Both tips follow loops (radii 20 and 35 mm, the distal a quarter cycle behind) centred half way
# from their rest positions to static reach point 1's: the double loop moved off the arm's axis,
# where bending is far from its rest linearisation (systems/soft_arm/tasks.py). Not in the paper.
# Ten bootstrapping iterations from beta = 0 with select-last-three; six runs: --seed 1..6.
name: soft-arm-off-centre-loop
seed: 1
robot: {kind: soft_arm, task: off_centre_loop, babbling_cycles: 80, babbling_kpa: 15}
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
output: "results/soft_arm/off_centre_loop/seed-{seed}"
