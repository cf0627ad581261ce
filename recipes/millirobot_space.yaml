# The millirobot's gait parameter space (millirobot BO paper, section III), for
# `gaitctl validate`: 8 field magnitudes x 16 frequencies x 1,590 angle pairs = 203,520 sets.
#
# The paper states alpha2 > alpha1 "to generate the walking gait"; with 1-degree steps that
# alone would give 206,720 sets. The published count of 203,520 is reached exactly when the
# rotation spans at least 3 degrees, alpha2 - alpha1 >= 3 (2 degrees gives 205,184 and
# 4 degrees 201,728), so that is the constraint used here.
name: millirobot-space
description: GP-BO search space of the magnetic soft millirobot
seed: 0
robot: {kind: millirobot, replica: 1}
space:
  dimensions:
    B_max: {low: 5, high: 12, step: 1, unit: mT, description: maximum field magnitude}
    f:
      unit: Hz
      description: actuation frequency; 0.25 Hz steps below 2 Hz, 2 Hz steps from 2 to 20 Hz
      segments:
        - {low: 0.5, high: 2, step: 0.25}
        - {low: 2, high: 20, step: 2}
    alpha1: {low: 10, high: 50, step: 1, unit: deg, description: field angle at the start of the rotation}
    alpha2: {low: 40, high: 80, step: 1, unit: deg, description: field angle at the end of the rotation}
  constraints:
    - "alpha2 - alpha1 >= 3"
optimiser: {kind: bayesian, mode: paper, initial: [{B_max: 10, f: 12, alpha1: 30, alpha2: 60}]}
budget: {trials: 20}
