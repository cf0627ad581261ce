# Hartmann-6 after 20 evaluations, the one target of docs/bayesian.md that no configuration
# meets: other design sizes and choices around the best of bo_design_size.yaml (seven points),
# on the same seeds 11-30.
#   python -m gaitctl campaign run recipes/campaigns/bo_hartmann6_at_20.yaml
#   python -m gaitctl campaign report results/campaigns/bo_hartmann6_at_20
name: bo_hartmann6_at_20
description: Hartmann-6 after 20 evaluations, design sizes and choices, seeds 11-30
problems:
  - {recipe: recipes/functions/hartmann6.yaml, set: {confirm.repeats: 0}}
optimisers:
  - {kind: bayesian, name: d3, initial_design: 3}
  - {kind: bayesian, name: d6, initial_design: 6}
  - {kind: bayesian, name: d8, initial_design: 8}
  - {kind: bayesian, name: d7-sobol, initial_design: 7, design: sobol}
  - {kind: bayesian, name: d7-rbf, initial_design: 7, kernel: rbf}
  - {kind: bayesian, name: d7-xi, initial_design: 7, xi: 0.01}
seeds: {start: 11, count: 20}
evaluations: 20
