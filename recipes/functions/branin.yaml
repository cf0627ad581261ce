# Branin on its usual box: three global minima of 0.397887, at (-pi, 12.275), (pi, 2.275) and
# (9.42478, 2.475). The function robot scores -f, so the best score is -0.397887.
# The dimensions are x1 and x2 by name (in any order); `validate` refuses others.
#   python -m gaitctl run recipes/functions/branin.yaml
name: branin
description: Branin (2-D) with fitted Bayesian optimisation
seed: 1
robot: {kind: function, target: "gaitctl.systems.functions.objectives:branin"}
space:
  dimensions:
    x1: {low: -5, high: 10}
    x2: {low: 0, high: 15}
optimiser: {kind: bayesian}
budget: {trials: 30}
output: "results/functions/branin/seed-{seed}"
