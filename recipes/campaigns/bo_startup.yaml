# The kernel and the start-up of the fitted mode of `bayesian` (docs/bayesian.md), on thirty
# seeds: the recommended configuration (Matern 5/2, 10 uniform points), 10 Sobol points, D + 1
# Sobol points, and the configuration before the recommended one (squared exponential, D + 1
# Sobol points); D + 1 is 3 on Branin and 7 on Hartmann-6. 360 runs of 50 evaluations,
# compared after 20 and after 50.
#   python -m gaitctl campaign run recipes/campaigns/bo_startup.yaml
#   python -m gaitctl campaign report results/campaigns/bo_startup --at 20,50
name: bo_startup
description: the fitted mode of bayesian, its kernel and start-up design on thirty seeds
problems:
  - recipe: recipes/functions/branin.yaml
    set: {confirm.repeats: 0}
    optimisers: [recommended, sobol-10, sobol-3, rbf-sobol-3]
  - recipe: recipes/functions/hartmann6.yaml
    set: {confirm.repeats: 0}
    optimisers: [recommended, sobol-10, sobol-7, rbf-sobol-7]
  - recipe: recipes/functions/hartmann6_noisy.yaml
    set: {confirm.repeats: 0, measure.repeats: 1}
    optimisers: [recommended, sobol-10, sobol-7, rbf-sobol-7]
optimisers:
  - {kind: bayesian, name: recommended}
  - {kind: bayesian, name: sobol-10, design: sobol}
  - {kind: bayesian, name: sobol-3, design: sobol, initial_design: 3}                 # D + 1 in 2-D
  - {kind: bayesian, name: sobol-7, design: sobol, initial_design: 7}                 # D + 1 in 6-D
  - {kind: bayesian, name: rbf-sobol-3, kernel: rbf, design: sobol, initial_design: 3}
  - {kind: bayesian, name: rbf-sobol-7, kernel: rbf, design: sobol, initial_design: 7}
seeds: {start: 1, count: 30}
evaluations: 50
