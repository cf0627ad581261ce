# The soft arm's double-loop experiment (recipes/soft_arm/trajectory.yaml): the paper's
# bootstrapped MLP ensemble and its baselines, six seeded runs of ten bootstrapping iterations
# each, on the same seeds: 36 runs, 360 iterations, two at a time
# (an iteration's time: benchmarks/README.md, "Soft arm").
#   python -m gaitctl campaign run recipes/campaigns/soft_arm_trajectory.yaml --workers 2
# The runs land beside the reaching runs, so `gaitctl report results/soft_arm` reads them all
# and puts the variants side by side (Mann-Whitney U of each against the ensemble).
name: soft-arm-trajectory
description: six seeds of CPG-phase bootstrapping on the simulated soft arm's double loop, the ensemble and its baselines
root: results/soft_arm
problems:
  - {recipe: recipes/soft_arm/trajectory.yaml, name: trajectory}
optimisers:
  - {kind: cpg_bootstrap, strategy: select-last-three}   # the paper's ensemble of MLPs, the recipe's full-size defaults
  - {kind: cpg_bootstrap, name: pooled-mlp, pooling: pooled}                  # one MLP per phase on all data so far
  - {kind: cpg_bootstrap, name: ridge-ensemble, model: ridge}                 # per-phase ridge models, bootstrapped
  - {kind: cpg_bootstrap, name: pooled-ridge, model: ridge, pooling: pooled}  # one ridge model per phase on all data
  - {kind: cpg_bootstrap, name: one-shot-mlp, bootstrap: false}               # the first model only, never refined
  - {kind: cpg_bootstrap, name: rnn-ensemble, model: rnn}                     # a recurrent forward model, the paper's foil
seeds: {start: 1, count: 6}
