# Three optimisers on the quick-start bump, five seeds each, at two budgets: 30 short runs.
#   python -m gaitctl campaign run recipes/campaigns/quick.yaml
#   python -m gaitctl campaign report results/campaigns/quick
name: quick
description: random search, Nelder-Mead and Bayesian optimisation on the simulated bump
problems:
  - recipe: recipes/quickstart.yaml
    name: bump
    optimum: 1.0                      # the bump's height; the tracker's noise can read above it
    set: {measure.repeats: 1, confirm.repeats: 0}
optimisers:
  - {kind: random}
  - {kind: nelder_mead, initial_step: 0.2}
  - {name: bayesian, kind: bayesian, initial_design: 5}
seeds: {start: 1, count: 5}
evaluations: [10, 20]
