# Fig. 2b: stride of robot 2 against frequency at the hand-tuned field (10 mT, 30 deg, 60 deg),
# each point measured 10 times. Its largest repeat variance is the GP noise variance.
name: millirobot-freq-sweep-robot2
seed: 2
robot: {kind: millirobot, replica: 2}
space:
  dimensions:
    B_max: {value: 10, unit: mT}
    f: {choices: [2, 4, 6, 8, 10, 11, 12, 14, 16, 18, 20], unit: Hz}
    alpha1: {value: 30, unit: deg}
    alpha2: {value: 60, unit: deg}
optimiser: {kind: grid, order: ascending}
budget: {trials: 11}
measure: {repeats: 10}
output: results/millirobot/freq-sweep/robot2
